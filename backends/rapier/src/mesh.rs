//! Collision meshes: resolving `package://` and `file://` references the way ROS tools do,
//! reading STL, OBJ and Collada files and turning them into Rapier
//! shapes (convex hull, convex decomposition or triangle mesh).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use rapier3d::prelude::*;

use crate::options::MeshShapes;

/// Mesh file extensions read (lower case).
pub(crate) const MESH_FORMATS: &[&str] = &["stl", "obj", "dae"];

/// How deep below a search-path folder a package folder is looked for (a ROS workspace keeps
/// packages in `src/<group>/<package>`).
const PACKAGE_SEARCH_DEPTH: usize = 3;

/// Where `package://` URIs are looked up, in order.
#[derive(Debug, Clone, Default)]
pub(crate) struct PackageSearch {
    /// Folders from the options and the environment.
    pub roots: Vec<PathBuf>,
    /// The URDF file's folder (its ancestors are searched last).
    pub urdf_dir: Option<PathBuf>,
}

impl PackageSearch {
    /// The option folders, then `ROS_PACKAGE_PATH`, then `AMENT_PREFIX_PATH/*/share`.
    pub fn new(option_paths: &[PathBuf], urdf_dir: Option<PathBuf>) -> Self {
        let mut roots = option_paths.to_vec();
        if let Some(v) = std::env::var_os("ROS_PACKAGE_PATH") {
            roots.extend(std::env::split_paths(&v).filter(|p| !p.as_os_str().is_empty()));
        }
        if let Some(v) = std::env::var_os("AMENT_PREFIX_PATH") {
            roots.extend(
                std::env::split_paths(&v)
                    .filter(|p| !p.as_os_str().is_empty())
                    .map(|p| p.join("share")),
            );
        }
        Self { roots, urdf_dir }
    }

    /// The folder of package `name`, or the list of places searched.
    fn find(&self, name: &str) -> Result<PathBuf, Vec<PathBuf>> {
        let mut searched = Vec::new();
        for root in &self.roots {
            searched.push(root.clone());
            if root.file_name().is_some_and(|n| n == name) && root.is_dir() {
                return Ok(root.clone());
            }
            if let Some(p) = find_below(root, name, PACKAGE_SEARCH_DEPTH) {
                return Ok(p);
            }
        }
        if let Some(dir) = &self.urdf_dir {
            // Description packages keep the URDF in `<package>/urdf/`: a folder above the file
            // named like the package, or one beside a folder above it.
            for a in dir.ancestors().filter(|a| !a.as_os_str().is_empty()) {
                searched.push(a.to_path_buf());
                if a.file_name().is_some_and(|n| n == name) {
                    return Ok(a.to_path_buf());
                }
                let beside = a.join(name);
                if beside.is_dir() {
                    return Ok(beside);
                }
            }
        }
        Err(searched)
    }
}

/// A folder called `name` at most `depth` levels below `root` (breadth first, sorted, hidden
/// folders skipped).
fn find_below(root: &Path, name: &str, depth: usize) -> Option<PathBuf> {
    let mut level = vec![root.to_path_buf()];
    for _ in 0..depth {
        let mut next = Vec::new();
        for dir in &level {
            let Ok(entries) = std::fs::read_dir(dir) else {
                continue;
            };
            let mut subdirs: Vec<PathBuf> = entries
                .filter_map(Result::ok)
                .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
                .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                .map(|e| e.path())
                .collect();
            subdirs.sort();
            if let Some(hit) = subdirs
                .iter()
                .find(|p| p.file_name().is_some_and(|n| n == name))
            {
                return Some(hit.clone());
            }
            next.extend(subdirs);
        }
        level = next;
    }
    None
}

/// Resolves a mesh reference: `package://pkg/rel`, `file://abs`, an absolute path, or a path
/// relative to `mesh_dir`. The error says what was looked for and where.
pub(crate) fn resolve(
    filename: &str,
    mesh_dir: &Path,
    packages: &PackageSearch,
) -> Result<PathBuf, String> {
    if let Some(rest) = filename.strip_prefix("package://") {
        // `package:///pkg/path` (an empty host, as some exporters write) means `package://pkg/path`.
        let rest = rest.trim_start_matches('/');
        let (pkg, rel) = rest.split_once('/').unwrap_or((rest, ""));
        if pkg.is_empty() || rel.is_empty() {
            return Err(format!(
                "`{filename}` is not a `package://<package>/<path>` URI"
            ));
        }
        return match packages.find(pkg) {
            Ok(dir) => {
                let p = dir.join(rel);
                if p.is_file() {
                    Ok(p)
                } else {
                    Err(format!(
                        "package `{pkg}` was found at {}, but it has no file `{rel}`",
                        dir.display()
                    ))
                }
            }
            Err(searched) => Err(format!(
                "package `{pkg}` was not found; searched {} (add its parent folder to \
                 ROS_PACKAGE_PATH or to RapierOptions::package_paths)",
                if searched.is_empty() {
                    "nothing".to_string()
                } else {
                    searched
                        .iter()
                        .map(|p| p.display().to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                }
            )),
        };
    }
    let path = if let Some(rest) = filename.strip_prefix("file://") {
        PathBuf::from(rest)
    } else if let Some((scheme, _)) = filename.split_once("://") {
        return Err(format!(
            "`{filename}`: `{scheme}://` URIs are not supported (use package://, file:// or a \
             path)"
        ));
    } else {
        let p = Path::new(filename);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            mesh_dir.join(p)
        }
    };
    if path.is_file() {
        Ok(path)
    } else {
        Err(format!(
            "mesh `{filename}` does not exist at {}",
            path.display()
        ))
    }
}

/// The lower-case extension of a mesh path, checked against [`MESH_FORMATS`].
pub(crate) fn mesh_format(path: &Path) -> Result<String, String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    if MESH_FORMATS.contains(&ext.as_str()) {
        Ok(ext)
    } else {
        Err(format!(
            "mesh format `.{ext}` of {} is not supported; supported: {}",
            path.display(),
            MESH_FORMATS
                .iter()
                .map(|e| format!(".{e}"))
                .collect::<Vec<_>>()
                .join(", ")
        ))
    }
}

/// A mesh as read from its file (all parts merged).
#[derive(Debug, Clone)]
struct RawMesh {
    vertices: Vec<[f32; 3]>,
    faces: Vec<[u32; 3]>,
}

fn read_mesh(path: &Path) -> Result<RawMesh, String> {
    let ext = mesh_format(path)?;
    let loader = mesh_loader::Loader::default().merge_meshes(true);
    let scene = match ext.as_str() {
        "stl" => loader.load_stl(path).or_else(|e| binary_stl(path).ok_or(e)),
        "obj" => loader.load_obj(path),
        _ => loader.load(path),
    }
    .map_err(|e| format!("cannot read mesh {}: {e}", path.display()))?;
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for m in scene.meshes {
        let base = vertices.len() as u32;
        vertices.extend(m.vertices);
        faces.extend(m.faces.iter().map(|f| f.map(|i| i + base)));
    }
    if vertices.iter().flatten().any(|v| !v.is_finite()) {
        return Err(format!("mesh {} has non-finite vertices", path.display()));
    }
    if faces
        .iter()
        .flatten()
        .any(|i| *i as usize >= vertices.len())
    {
        return Err(format!(
            "mesh {} has faces naming missing vertices",
            path.display()
        ));
    }
    if vertices.len() < 3 || faces.is_empty() {
        return Err(format!("mesh {} has no triangle", path.display()));
    }
    Ok(RawMesh { vertices, faces })
}

/// A binary STL read directly, for files whose 80-byte header starts with `solid` (which
/// makes them look like ASCII STL to the loader); `None` unless the file's size is exactly
/// that of a binary STL with the triangle count it declares.
fn binary_stl(path: &Path) -> Option<mesh_loader::Scene> {
    let bytes = std::fs::read(path).ok()?;
    let n = u32::from_le_bytes(bytes.get(80..84)?.try_into().ok()?) as usize;
    if bytes.len() != 84 + 50 * n {
        return None;
    }
    let float =
        |at: usize| f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    let mut mesh = mesh_loader::Mesh::default();
    for t in 0..n {
        // Each record: the normal (ignored), three vertices, a 2-byte attribute.
        let at = 84 + 50 * t + 12;
        for v in 0..3 {
            let p = at + 12 * v;
            mesh.vertices.push([float(p), float(p + 4), float(p + 8)]);
        }
        let i = 3 * t as u32;
        mesh.faces.push([i, i + 1, i + 2]);
    }
    let mut scene = mesh_loader::Scene::default();
    scene.meshes.push(mesh);
    Some(scene)
}

/// The shape of a mesh on a link that moves (`moving`) or never does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Conversion {
    Hull,
    Decomposition,
    TriMesh,
}

fn conversion(mode: MeshShapes, moving: bool) -> Conversion {
    match (mode, moving) {
        (MeshShapes::ConvexHull, _) => Conversion::Hull,
        (MeshShapes::TriMesh, _) | (_, false) => Conversion::TriMesh,
        (MeshShapes::Auto, true) => Conversion::Hull,
        (MeshShapes::ConvexDecomposition, true) => Conversion::Decomposition,
    }
}

type CacheKey = (PathBuf, [u32; 3], Conversion, Option<usize>);

/// A convex hull cut down to `RapierOptions::max_hull_vertices`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HullReduction {
    /// Vertices of the mesh's full hull.
    pub full: usize,
    /// Vertices kept.
    pub kept: usize,
    /// How far (m) the farthest vertex of the full hull lies outside the kept one.
    pub deviation: f32,
}

/// Meshes already read and converted, shared by every build of one URDF (limb scaling rebuilds
/// the robot; a convex decomposition is slow).
#[derive(Debug, Default)]
pub(crate) struct MeshCache {
    raw: Mutex<HashMap<PathBuf, RawMesh>>,
    shapes: Mutex<HashMap<CacheKey, Converted>>,
}

/// A mesh's shape, its pose in the mesh's frame, and how its hull was cut down, if it was.
type Converted = (SharedShape, Pose, Option<HullReduction>);

impl MeshCache {
    /// The collision shape of the mesh at `path`, scaled by `scale`, for a link that moves or
    /// not, with the pose of the shape in the mesh's frame; a convex hull keeps at most
    /// `max_hull` vertices.
    pub fn shape(
        &self,
        path: &Path,
        scale: [f64; 3],
        mode: MeshShapes,
        moving: bool,
        max_hull: Option<usize>,
    ) -> Result<(SharedShape, Pose), String> {
        let s = scale.map(|v| v as f32);
        if s.iter()
            .any(|v| !v.is_finite() || *v == 0.0 || v.abs() > 1e6)
        {
            return Err(format!(
                "mesh {} has scale {scale:?}: every factor must be finite and non-zero",
                path.display()
            ));
        }
        let conv = conversion(mode, moving);
        let key = (path.to_path_buf(), s.map(f32::to_bits), conv, max_hull);
        if let Some((shape, pose, _)) = lock(&self.shapes).get(&key) {
            return Ok((shape.clone(), *pose));
        }
        let raw = {
            let mut raw = lock(&self.raw);
            match raw.get(path) {
                Some(m) => m.clone(),
                None => {
                    let m = read_mesh(path)?;
                    raw.insert(path.to_path_buf(), m.clone());
                    m
                }
            }
        };
        let converted = convert(&raw, s, conv, max_hull)
            .map_err(|e| format!("mesh {}: {e}", path.display()))?;
        let (shape, pose) = (converted.0.clone(), converted.1);
        lock(&self.shapes).insert(key, converted);
        Ok((shape, pose))
    }

    /// Every hull cut down so far, with its mesh file.
    pub fn hull_reductions(&self) -> Vec<(PathBuf, HullReduction)> {
        let mut out: Vec<(PathBuf, HullReduction)> = lock(&self.shapes)
            .iter()
            .filter_map(|(key, (_, _, r))| r.map(|r| (key.0.clone(), r)))
            .collect();
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // A panic elsewhere cannot leave a half-written cache entry: entries are inserted whole.
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn convert(
    raw: &RawMesh,
    scale: [f32; 3],
    conv: Conversion,
    max_hull: Option<usize>,
) -> Result<Converted, String> {
    let sv = Vector::new(scale[0], scale[1], scale[2]);
    let vertices: Vec<Vector> = raw
        .vertices
        .iter()
        .map(|v| Vector::new(v[0], v[1], v[2]) * sv)
        .collect();
    // A mirroring scale turns the faces inside out: restore their winding.
    let mirrored = scale.iter().filter(|v| **v < 0.0).count() % 2 == 1;
    let faces: Vec<[u32; 3]> = if mirrored {
        raw.faces.iter().map(|f| [f[0], f[2], f[1]]).collect()
    } else {
        raw.faces.clone()
    };
    let trimesh = |vertices: Vec<Vector>, faces: Vec<[u32; 3]>| {
        // Full clean-up first; a mesh that is not a closed manifold still loads as plain
        // triangles.
        MeshConverter::TriMeshWithFlags(TriMeshFlags::all())
            .convert(vertices.clone(), faces.clone())
            .or_else(|_| MeshConverter::TriMesh.convert(vertices, faces))
            .map_err(|e| e.to_string())
    };
    let plain = |r: Result<(SharedShape, Pose), String>| r.map(|(s, p)| (s, p, None));
    match conv {
        Conversion::TriMesh => plain(trimesh(vertices, faces)),
        Conversion::Hull => {
            // The full hull's vertices cut down when there are more than `max_hull`; the
            // shape is then the hull of those kept (the original vertices otherwise).
            let reduced = max_hull.and_then(|cap| {
                let (hull, _) = rapier3d::parry::transformation::try_convex_hull(&vertices).ok()?;
                reduce_hull(&hull, cap)
            });
            let (points, reduction) = match reduced {
                Some((kept, r)) => (kept, Some(r)),
                None => (vertices.clone(), None),
            };
            match SharedShape::convex_hull(&points) {
                Some(shape) => Ok((shape, Pose::IDENTITY, reduction)),
                // A flat mesh has no hull: keep its triangles.
                None => plain(trimesh(vertices, faces)),
            }
        }
        Conversion::Decomposition => {
            // A flat mesh has no hull: keep its triangles.
            plain(
                MeshConverter::ConvexDecomposition
                    .convert(vertices.clone(), faces.clone())
                    .or_else(|_| trimesh(vertices, faces)),
            )
        }
    }
}

/// One loader note for the hulls cut down (`max_hull_vertices`), naming the one that lost the
/// most, or `None` when none was.
pub(crate) fn hull_note(reductions: &[(PathBuf, HullReduction)]) -> Option<String> {
    let (path, worst) = reductions
        .iter()
        .max_by(|a, b| a.1.deviation.total_cmp(&b.1.deviation))?;
    let name = path
        .file_name()
        .unwrap_or(path.as_os_str())
        .to_string_lossy();
    Some(format!(
        "{} collision hull(s) cut down to at most {} vertices (`max_hull_vertices`): the \
         farthest dropped vertex lies {:.1} mm outside what is kept (mesh `{name}`, {} of {} \
         vertices kept)",
        reductions.len(),
        reductions.iter().map(|(_, r)| r.kept).max().unwrap_or(0),
        worst.deviation * 1000.0,
        worst.kept,
        worst.full
    ))
}

/// The outward planes `(normal, offset)` of the hull of `points`, or `None` when they span no
/// volume.
fn hull_planes(points: &[Vector]) -> Option<Vec<(Vector, f32)>> {
    let (v, faces) = rapier3d::parry::transformation::try_convex_hull(points).ok()?;
    if faces.len() < 4 {
        return None;
    }
    let centre = v.iter().copied().sum::<Vector>() / v.len() as f32;
    let planes = faces
        .iter()
        .filter_map(|f| {
            let (a, b, c) = (v[f[0] as usize], v[f[1] as usize], v[f[2] as usize]);
            let mut n = (b - a).cross(c - a).try_normalize()?;
            if n.dot(centre - a) > 0.0 {
                n = -n;
            }
            Some((n, n.dot(a)))
        })
        .collect();
    Some(planes)
}

/// The vertices of a convex hull (`hull`, all of them extreme points) cut down to at most `cap`,
/// or `None` when it has no more than `cap` or no volume. Greedy, as qhull's vertex limit that
/// MuJoCo's `maxhullvert` uses: start from the extreme points along the three axes, then add
/// the vertex farthest outside the hull of those kept until `cap` are kept, so the kept hull
/// lies inside the full one and misses its farthest-out parts last.
fn reduce_hull(hull: &[Vector], cap: usize) -> Option<(Vec<Vector>, HullReduction)> {
    if hull.len() <= cap {
        return None;
    }
    let mut kept: Vec<usize> = Vec::with_capacity(cap);
    for axis in [Vector::X, Vector::Y, Vector::Z] {
        for d in [axis, -axis] {
            let k = (0..hull.len()).max_by(|&i, &j| hull[i].dot(d).total_cmp(&hull[j].dot(d)))?;
            if !kept.contains(&k) {
                kept.push(k);
            }
        }
    }
    // A limit below the six extreme points keeps the first of them (a flat set then falls
    // back to the whole hull).
    kept.truncate(cap);
    // How far each vertex lies outside the hull of the kept ones, and the farthest.
    let farthest = |kept: &[usize]| -> Option<(usize, f32)> {
        let points: Vec<Vector> = kept.iter().map(|&k| hull[k]).collect();
        let planes = hull_planes(&points)?;
        (0..hull.len())
            .map(|i| {
                let out = planes
                    .iter()
                    .map(|(n, d)| n.dot(hull[i]) - d)
                    .fold(f32::NEG_INFINITY, f32::max);
                (i, out)
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
    };
    let mut worst = farthest(&kept)?;
    while kept.len() < cap && worst.1 > 0.0 {
        kept.push(worst.0);
        worst = farthest(&kept)?;
    }
    let reduction = HullReduction {
        full: hull.len(),
        kept: kept.len(),
        deviation: worst.1.max(0.0),
    };
    Some((kept.into_iter().map(|k| hull[k]).collect(), reduction))
}

/// Writes a binary STL file of `triangles` (for tests and examples that build their own
/// robots).
pub fn write_stl(path: &Path, triangles: &[[[f32; 3]; 3]]) -> std::io::Result<()> {
    let mut bytes = vec![0u8; 80];
    bytes.extend((triangles.len() as u32).to_le_bytes());
    for t in triangles {
        let (a, b, c) = (Vector::from(t[0]), Vector::from(t[1]), Vector::from(t[2]));
        let n = (b - a).cross(c - a).normalize_or_zero();
        for v in [n.to_array(), t[0], t[1], t[2]] {
            for x in v {
                bytes.extend(x.to_le_bytes());
            }
        }
        bytes.extend([0u8; 2]);
    }
    std::fs::write(path, bytes)
}

/// Writes a Wavefront OBJ file of `vertices` and triangles `faces` (0-based indices).
pub fn write_obj(path: &Path, vertices: &[[f32; 3]], faces: &[[u32; 3]]) -> std::io::Result<()> {
    use std::fmt::Write as _;
    let mut text = String::new();
    for v in vertices {
        let _ = writeln!(text, "v {} {} {}", v[0], v[1], v[2]);
    }
    for f in faces {
        let _ = writeln!(text, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    std::fs::write(path, text)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` points spread evenly over a sphere of radius `r` (a Fibonacci lattice).
    fn sphere(n: usize, r: f32) -> Vec<Vector> {
        let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
        (0..n)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
                let rho = (1.0 - z * z).sqrt();
                let a = golden * i as f32;
                Vector::new(rho * a.cos(), rho * a.sin(), z) * r
            })
            .collect()
    }

    /// How far the farthest of `points` lies outside the hull of `kept`.
    fn outside(points: &[Vector], kept: &[Vector]) -> f32 {
        let planes = hull_planes(kept).unwrap();
        points
            .iter()
            .map(|p| {
                planes
                    .iter()
                    .map(|(n, d)| n.dot(*p) - d)
                    .fold(f32::NEG_INFINITY, f32::max)
            })
            .fold(0.0, f32::max)
    }

    #[test]
    fn a_hull_is_cut_down_to_the_limit_inside_the_full_one() {
        let points = sphere(400, 0.1);
        let (kept, r) = reduce_hull(&points, 32).unwrap();
        assert_eq!((r.full, r.kept, kept.len()), (400, 32, 32));
        // Every kept vertex is one of the hull's, so the kept hull lies inside it.
        assert!(kept.iter().all(|k| points.contains(k)));
        // The reported deviation is how far out the dropped vertices are, and it is small
        // against the radius: 32 well-spread vertices of a 0.1 m sphere miss 1.2 cm of it.
        let measured = outside(&points, &kept);
        assert!((measured - r.deviation).abs() < 1e-6, "{measured} {r:?}");
        assert!(r.deviation > 0.005 && r.deviation < 0.02, "{r:?}");
        // More vertices, closer.
        let (_, r64) = reduce_hull(&points, 64).unwrap();
        assert!(r64.deviation < r.deviation, "{r64:?} {r:?}");
    }

    #[test]
    fn a_hull_within_the_limit_or_without_volume_is_left_alone() {
        let points = sphere(40, 1.0);
        assert!(reduce_hull(&points, 40).is_none());
        assert!(reduce_hull(&points, 64).is_none());
        let flat: Vec<Vector> = (0..100)
            .map(|i| Vector::new((i % 10) as f32, (i / 10) as f32, 0.0))
            .collect();
        assert!(reduce_hull(&flat, 8).is_none());
    }
}
