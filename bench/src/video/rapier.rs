//! Rapier episodes drawn by MuJoCo's renderer: every solid part Rapier simulates becomes a mocap
//! body of an MJCF scene (its exact shape: boxes, spheres, capsules, cylinders, meshes), posed
//! from Rapier's state before each frame. The floor (a half-space, or a large fixed box) becomes
//! a checkered plane at its top face.
//!
//! Why this and not a second renderer: MuJoCo's is already linked and drawn headless, and the
//! scene needs no mapping of joint coordinates between engines (URDFs with ball, mimic or
//! merged fixed joints map poorly); a part's world pose is all it takes, so any robot the Rapier
//! backend loads is pictured as it collides.

use std::fmt::Write as _;

use mac_mujoco::render::{CameraView, MocapScene, Renderer};
use mac_rapier::RapierPhysics;
use mac_rapier::view::{Part, PartShape};

use super::{VideoOptions, render_err};
use crate::{RunnerError, RunnerResult};

/// A fixed box at least this wide (half extent, metres) in x and y is a floor.
const FLOOR_HALF_EXTENT: f64 = 50.0;

/// The MJCF scene of a Rapier robot and the renderer that draws it.
pub struct RapierDrawing {
    scene: MocapScene,
    renderer: Renderer,
    /// Mocap body name of each moving part, in `parts()` order (`None`: fixed, drawn static).
    bodies: Vec<Option<String>>,
}

impl std::fmt::Debug for RapierDrawing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RapierDrawing")
            .field("parts", &self.bodies.len())
            .finish_non_exhaustive()
    }
}

impl RapierDrawing {
    /// The scene of `physics`'s parts, with a camera following the first part of link
    /// `view.body` (or of the first moving part when no part belongs to that link), from
    /// `view.distance` (0 or less: a distance that fits the robot).
    pub fn new(
        physics: &RapierPhysics,
        opts: &VideoOptions,
        mut view: CameraView,
    ) -> RunnerResult<Self> {
        let parts = physics.parts();
        let poses = physics.part_poses();
        let (xml, bodies) = scene_xml(&parts, &poses, opts.width, opts.height);
        let tracked = parts
            .iter()
            .position(|p| p.link.as_deref() == Some(view.body.as_str()))
            .or_else(|| parts.iter().position(|p| !p.fixed))
            .ok_or_else(|| RunnerError::Config("video: the robot has no moving part".into()))?;
        view.body = part_name(tracked);
        if view.distance <= 0.0 {
            view.distance = fitting_distance(&parts, &poses, poses[tracked].0);
        }
        let scene = MocapScene::from_xml(&xml).map_err(render_err)?;
        let renderer = scene
            .renderer(opts.width, opts.height, view)
            .map_err(render_err)?;
        Ok(Self {
            scene,
            renderer,
            bodies,
        })
    }

    /// Draws `physics`'s current state: RGB bytes, top row first.
    pub fn frame(&mut self, physics: &RapierPhysics) -> RunnerResult<Vec<u8>> {
        let poses = physics.part_poses();
        for (name, (pos, quat)) in self.bodies.iter().zip(poses) {
            if let Some(name) = name {
                self.scene.set_pose(name, pos, quat).map_err(render_err)?;
            }
        }
        self.scene
            .render(&mut self.renderer)
            .map(<[u8]>::to_vec)
            .map_err(render_err)
    }
}

/// A camera distance that keeps every moving part in view: three times the farthest part
/// origin from the tracked one, at least a metre.
fn fitting_distance(parts: &[Part], poses: &[([f64; 3], [f64; 4])], centre: [f64; 3]) -> f64 {
    let reach = parts
        .iter()
        .zip(poses)
        .filter(|(p, _)| !p.fixed)
        .map(|(_, (pos, _))| {
            let d: f64 = (0..3).map(|k| (pos[k] - centre[k]).powi(2)).sum();
            d.sqrt()
        })
        .fold(0.0, f64::max);
    (3.0 * reach).max(1.0)
}

fn part_name(i: usize) -> String {
    format!("part{i}")
}

/// The MJCF document of `parts` at `poses`, and the mocap body name of each moving part.
pub fn scene_xml(
    parts: &[Part],
    poses: &[([f64; 3], [f64; 4])],
    width: usize,
    height: usize,
) -> (String, Vec<Option<String>>) {
    let mut assets = String::new();
    let mut world = String::new();
    let mut bodies = Vec::with_capacity(parts.len());
    let fmt3 = |v: [f64; 3]| format!("{} {} {}", v[0], v[1], v[2]);
    let fmt4 = |q: [f64; 4]| format!("{} {} {} {}", q[0], q[1], q[2], q[3]);
    for (i, (part, &(pos, quat))) in parts.iter().zip(poses).enumerate() {
        // The floor: a half-space, or a wide fixed box (a backend's own scene), drawn as a
        // checkered plane at its top.
        let floor = match &part.shape {
            PartShape::Plane if part.fixed => Some(pos),
            PartShape::Box { half_extents: h }
                if part.fixed && h[0] >= FLOOR_HALF_EXTENT && h[1] >= FLOOR_HALF_EXTENT =>
            {
                Some([pos[0], pos[1], pos[2] + h[2]])
            }
            _ => None,
        };
        if let Some(top) = floor {
            let _ = writeln!(
                world,
                r#"    <geom name="floor{i}" type="plane" size="0 0 1" pos="{}" material="grid"/>"#,
                fmt3(top)
            );
            bodies.push(None);
            continue;
        }
        let rgba = if part.fixed {
            ".5 .5 .55 1"
        } else {
            ".8 .6 .4 1"
        };
        let geom = match &part.shape {
            PartShape::Box { half_extents } => {
                format!(r#"type="box" size="{}""#, fmt3(*half_extents))
            }
            PartShape::Sphere { radius } => format!(r#"type="sphere" size="{radius}""#),
            PartShape::Capsule { a, b, radius } => format!(
                r#"type="capsule" size="{radius}" fromto="{} {}""#,
                fmt3(*a),
                fmt3(*b)
            ),
            PartShape::Cylinder {
                half_height,
                radius,
            } => format!(
                r#"type="cylinder" size="{radius}" fromto="0 {} 0 0 {half_height} 0""#,
                -half_height
            ),
            // A half-space carried by a body (the fixed one is the floor, above).
            PartShape::Plane => r#"type="plane" size="0 0 1""#.to_string(),
            PartShape::Mesh {
                vertices,
                triangles,
            } => {
                let mut v = String::new();
                for p in vertices {
                    let _ = write!(v, "{} {} {} ", p[0], p[1], p[2]);
                }
                let mut f = String::new();
                for t in triangles {
                    let _ = write!(f, "{} {} {} ", t[0], t[1], t[2]);
                }
                let _ = writeln!(
                    assets,
                    r#"    <mesh name="mesh{i}" vertex="{}" face="{}" inertia="shell"/>"#,
                    v.trim_end(),
                    f.trim_end()
                );
                format!(r#"type="mesh" mesh="mesh{i}""#)
            }
        };
        let name = part_name(i);
        let _ = writeln!(
            world,
            r#"    <body name="{name}" mocap="{}" pos="{}" quat="{}">
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <geom {geom} rgba="{rgba}" contype="0" conaffinity="0"/>
    </body>"#,
            !part.fixed,
            fmt3(pos),
            fmt4(quat)
        );
        bodies.push((!part.fixed).then_some(name));
    }
    let xml = format!(
        r#"<mujoco model="rapier scene">
  <compiler inertiafromgeom="false"/>
  <visual>
    <global offwidth="{width}" offheight="{height}"/>
    <quality shadowsize="2048"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1=".4 .6 .8" rgb2="0 0 0" width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1=".25 .3 .35" rgb2=".15 .2 .25" width="256" height="256" mark="edge" markrgb=".4 .45 .5"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>
{assets}  </asset>
  <worldbody>
    <light pos="0 0 6" dir="0 0 -1" directional="true" diffuse=".8 .8 .8"/>
{world}  </worldbody>
</mujoco>
"#
    );
    (xml, bodies)
}
