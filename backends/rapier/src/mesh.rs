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

type CacheKey = (PathBuf, [u32; 3], Conversion);

/// Meshes already read and converted, shared by every build of one URDF (limb scaling rebuilds
/// the robot; a convex decomposition is slow).
#[derive(Debug, Default)]
pub(crate) struct MeshCache {
    raw: Mutex<HashMap<PathBuf, RawMesh>>,
    shapes: Mutex<HashMap<CacheKey, (SharedShape, Pose)>>,
}

impl MeshCache {
    /// The collision shape of the mesh at `path`, scaled by `scale`, for a link that moves or
    /// not, with the pose of the shape in the mesh's frame.
    pub fn shape(
        &self,
        path: &Path,
        scale: [f64; 3],
        mode: MeshShapes,
        moving: bool,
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
        let key = (path.to_path_buf(), s.map(f32::to_bits), conv);
        if let Some(hit) = lock(&self.shapes).get(&key) {
            return Ok(hit.clone());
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
        let shape = convert(&raw, s, conv).map_err(|e| format!("mesh {}: {e}", path.display()))?;
        lock(&self.shapes).insert(key, shape.clone());
        Ok(shape)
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
) -> Result<(SharedShape, Pose), String> {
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
    match conv {
        Conversion::TriMesh => trimesh(vertices, faces),
        Conversion::Hull | Conversion::Decomposition => {
            let converter = if conv == Conversion::Hull {
                MeshConverter::ConvexHull
            } else {
                MeshConverter::ConvexDecomposition
            };
            // A flat mesh has no hull: keep its triangles.
            converter
                .convert(vertices.clone(), faces.clone())
                .or_else(|_| trimesh(vertices, faces))
        }
    }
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
