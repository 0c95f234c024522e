//! Offscreen frames of a MuJoCo model (feature `render`): MuJoCo's own renderer through
//! mujoco-rs, headless over EGL, with a camera that follows one body.
//!
//! Without a GPU, Mesa's software rasteriser serves EGL (Debian's `libegl1`, `libegl-mesa0` and
//! `libgl1-mesa-dri`); libEGL is opened at run time, so a program built with this feature still
//! runs where it is missing and only [`Renderer::new`] fails, saying what to install.
//!
//! [`MocapScene`] draws shapes at poses given from outside, one mocap body per moving part: the
//! way to picture a robot simulated by another engine with MuJoCo's renderer.

use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;

use crate::MujocoPhysics;

/// What went wrong while rendering.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No OpenGL context could be opened (no EGL library or driver).
    #[error(
        "no offscreen OpenGL context ({0}); on Debian install libegl1, libegl-mesa0 and \
         libgl1-mesa-dri (`bash scripts/setup-video.sh`)"
    )]
    Context(String),
    /// The tracked body is not in the model.
    #[error("the camera's body `{0}` is not in the model")]
    UnknownBody(String),
    /// The frame size is zero or beyond the model's offscreen buffer.
    #[error("frame size {width}×{height}: {reason}")]
    Size {
        /// Requested width in pixels.
        width: usize,
        /// Requested height in pixels.
        height: usize,
        /// Why it was refused.
        reason: String,
    },
    /// A scene document did not compile.
    #[error("scene did not compile: {0}")]
    Scene(String),
    /// Drawing or reading a frame failed.
    #[error("rendering a frame failed: {0}")]
    Frame(String),
}

/// Where the camera looks from: it tracks `body` (its subtree's centre of mass) from `distance`
/// metres, turned `azimuth` degrees about the vertical and tilted `elevation` degrees (negative:
/// from above), MuJoCo's free-camera angles.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraView {
    /// Body the camera follows.
    pub body: String,
    /// Distance from the tracked point, metres.
    pub distance: f64,
    /// Azimuth, degrees (90: looking along +y, from the robot's right side).
    pub azimuth: f64,
    /// Elevation, degrees.
    pub elevation: f64,
    /// Height of a flat floor to draw distance marks on (a thin dark line across it every
    /// metre, so that forward motion shows under a camera that follows the robot), with a
    /// plain floor beneath that follows the robot beyond the model's own; `None`: neither (a
    /// textured, unbounded floor shows motion by itself).
    pub floor_marks: Option<f64>,
}

impl CameraView {
    /// A side view of `body` from `distance` metres, slightly from above.
    pub fn side(body: impl Into<String>, distance: f64) -> Self {
        Self {
            body: body.into(),
            distance,
            azimuth: 90.0,
            elevation: -15.0,
            floor_marks: None,
        }
    }
}

/// An offscreen renderer of one model's frames, RGB, top row first.
pub struct Renderer {
    inner: MjRenderer,
    view: CameraView,
    width: usize,
    height: usize,
    /// Whether a frame was drawn.
    warm: bool,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("view", &self.view)
            .field("width", &self.width)
            .field("height", &self.height)
            .finish_non_exhaustive()
    }
}

impl Renderer {
    /// A renderer of `width` × `height` frames of `physics`'s model seen from `view`.
    pub fn new(
        physics: &MujocoPhysics,
        width: usize,
        height: usize,
        view: CameraView,
    ) -> Result<Self, RenderError> {
        physics.with_data(|d| Self::for_model(d.model(), width, height, view))
    }

    fn for_model(
        model: &MjModel,
        width: usize,
        height: usize,
        view: CameraView,
    ) -> Result<Self, RenderError> {
        let (w, h) = (model.vis().global.offwidth, model.vis().global.offheight);
        let size_err = |reason: String| RenderError::Size {
            width,
            height,
            reason,
        };
        if width == 0 || height == 0 {
            return Err(size_err("both must be positive".into()));
        }
        if width > w as usize || height > h as usize {
            return Err(size_err(format!(
                "beyond the model's offscreen buffer {w}×{h} (<visual><global offwidth offheight>)"
            )));
        }
        body_id(model, &view.body)?;
        let inner = MjRenderer::new(model, width, height, USER_GEOMS).map_err(|e| match e {
            mujoco_rs::renderer::RendererError::GlutinError(g) => {
                RenderError::Context(g.to_string())
            }
            other => RenderError::Frame(other.to_string()),
        })?;
        Ok(Self {
            inner,
            view,
            width,
            height,
            warm: false,
        })
    }

    /// Frame size in pixels, `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Draws `physics`'s current state: `width × height × 3` bytes, RGB, top row first. The
    /// simulation state is not changed (only derived quantities, as after any body query).
    pub fn render(&mut self, physics: &MujocoPhysics) -> Result<&[u8], RenderError> {
        physics.refresh_kinematics();
        physics.with_data_mut(|d| self.draw(d))?;
        self.rgb()
    }

    /// The last frame drawn.
    fn rgb(&self) -> Result<&[u8], RenderError> {
        self.inner
            .rgb_flat()
            .ok_or_else(|| RenderError::Frame("no RGB buffer".into()))
    }

    fn draw(&mut self, data: &mut MjData<Box<MjModel>>) -> Result<(), RenderError> {
        let id = body_id(data.model(), &self.view.body)?;
        let mut cam = MjvCamera::new_tracking(id);
        cam.distance = self.view.distance;
        cam.azimuth = self.view.azimuth;
        cam.elevation = self.view.elevation;
        self.inner.set_camera(cam);
        let frame_err = |e: mujoco_rs::renderer::RendererError| RenderError::Frame(e.to_string());
        self.inner.sync_data(data).map_err(frame_err)?;
        let marks = self.inner.user_scene_mut();
        marks.clear_geom();
        if let Some(z) = self.view.floor_marks {
            let x0 = data.xpos()[id][0].round();
            // A floor under the robot wherever it runs: the model's own plane is drawn only
            // within its size; this one, a millimetre lower, shows where that one ends.
            // SAFETY: as the marks below.
            unsafe {
                marks.create_geom(
                    MjtGeom::mjGEOM_PLANE,
                    Some([60.0, 60.0, 1.0]),
                    Some([x0, 0.0, z - 0.001]),
                    None,
                    Some([0.8, 0.9, 0.8, 1.0]),
                );
            }
            let half = (MARKS / 2) as f64;
            for k in 0..MARKS {
                let x = x0 + k as f64 - half;
                // SAFETY: a plain box with no material, texture or object id, within the
                // `MARKS` user geoms the renderer was built with.
                unsafe {
                    marks.create_geom(
                        MjtGeom::mjGEOM_BOX,
                        Some([0.015, 1.5, 0.0005]),
                        Some([x, 0.0, z + 0.0005]),
                        None,
                        Some([0.2, 0.25, 0.2, 1.0]),
                    );
                }
            }
        }
        if !self.warm {
            // Mesa's first frame can carry stale buffer contents; draw it twice.
            self.inner.render().map_err(frame_err)?;
            self.warm = true;
        }
        self.inner.render().map_err(frame_err)
    }
}

/// Distance marks drawn on the floor (one per metre around the tracked body).
const MARKS: usize = 21;

/// User geoms: the marks and the floor beneath them.
const USER_GEOMS: usize = MARKS + 1;

fn body_id(model: &MjModel, name: &str) -> Result<usize, RenderError> {
    model
        .name_to_id(MjtObjBase::mjOBJ_BODY, name)
        .ok_or_else(|| RenderError::UnknownBody(name.to_string()))
}

/// A model of mocap bodies only, posed from outside and then drawn: MuJoCo's renderer for a
/// robot another engine simulates. The document is ordinary MJCF whose moving bodies carry
/// `mocap="true"`; [`MocapScene::set_pose`] places them by name.
pub struct MocapScene {
    data: MjData<Box<MjModel>>,
}

impl std::fmt::Debug for MocapScene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MocapScene")
            .field("mocap_bodies", &self.data.model().ffi().nmocap)
            .finish_non_exhaustive()
    }
}

impl MocapScene {
    /// Compiles the MJCF document `xml`.
    pub fn from_xml(xml: &str) -> Result<Self, RenderError> {
        let model = MjModel::from_xml_string(xml).map_err(|e| RenderError::Scene(e.to_string()))?;
        Ok(Self {
            data: MjData::new(Box::new(model)),
        })
    }

    /// Places mocap body `body` at `pos` with orientation `quat` (`[w, x, y, z]`).
    pub fn set_pose(
        &mut self,
        body: &str,
        pos: [f64; 3],
        quat: [f64; 4],
    ) -> Result<(), RenderError> {
        let model = self.data.model();
        let id = body_id(model, body)?;
        let mocap = model.ffi().body_mocapid;
        // SAFETY: `id` is a body index of this model, so within `body_mocapid`'s `nbody` entries.
        let slot = unsafe { *mocap.add(id) };
        let slot = usize::try_from(slot)
            .map_err(|_| RenderError::Scene(format!("body `{body}` is not a mocap body")))?;
        self.data.mocap_pos_mut()[slot] = pos;
        self.data.mocap_quat_mut()[slot] = quat;
        Ok(())
    }

    /// A renderer of this scene's frames.
    pub fn renderer(
        &self,
        width: usize,
        height: usize,
        view: CameraView,
    ) -> Result<Renderer, RenderError> {
        Renderer::for_model(self.data.model(), width, height, view)
    }

    /// Draws the scene at the poses set: RGB bytes, top row first.
    pub fn render<'r>(&mut self, renderer: &'r mut Renderer) -> Result<&'r [u8], RenderError> {
        self.data.forward();
        renderer.draw(&mut self.data)?;
        renderer.rgb()
    }
}
