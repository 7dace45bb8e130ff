//! Rendering: RGB, depth and instance ids of the pile from the camera.
//!
//! A [`Renderer`] is prepared once per pile with its [`SceneGeometry`] (meshes, appearances,
//! the table) and then renders any number of views from part poses read off the world, so
//! meshes are built or uploaded once and each frame costs only the view. Implementations:
//! `gpu` (wgpu, offscreen; [`gpu::GpuRenderer`]) and `cpu` (parry ray casting with rayon;
//! [`cpu::CpuRenderer`]), chosen by name through [`renderer_by_name`].

pub mod cpu;
pub mod gpu;
pub mod texture;

use crate::camera::{Camera, Region};
use crate::catalog::{Appearance, VisualMesh};
use crate::error::{Error, Result};
use crate::pile::Pile;
use crate::scene::TableSpec;
use nalgebra::Isometry3;
use std::sync::Arc;

/// Which renderer the user asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RendererChoice {
    /// The GPU, or the CPU reference (saying so on stderr) when no adapter exists.
    #[default]
    Auto,
    /// The GPU or an error.
    Gpu,
    Cpu,
}

/// The renderer for a choice, with the fallback line when Auto fell back.
pub fn choose(choice: RendererChoice) -> Result<(Box<dyn Renderer>, Option<String>)> {
    match choice {
        RendererChoice::Cpu => Ok((Box::new(cpu::CpuRenderer::new()), None)),
        RendererChoice::Gpu => Ok((Box::new(gpu::GpuRenderer::new()?), None)),
        RendererChoice::Auto => match gpu::GpuRenderer::new() {
            Ok(r) => Ok((Box::new(r), None)),
            Err(Error::NoAdapter(detail)) => Ok((
                Box::new(cpu::CpuRenderer::new()),
                Some(format!(
                    "{detail}: rendering on the CPU reference renderer (scripts/setup.sh installs the Vulkan driver)"
                )),
            )),
            Err(e) => Err(e),
        },
    }
}

/// Gives Mesa's Vulkan driver the runtime folder it looks for. Headless machines often run
/// without `XDG_RUNTIME_DIR`, and llvmpipe then prints "XDG_RUNTIME_DIR is invalid or not set"
/// for every device it opens (a hundred times in one quick reproduction). When the variable is
/// unset or names no folder, this points it at a private folder of the user's under the system
/// temporary folder, made with mode 0700 as the XDG spec requires. Call it at the start of
/// `main`, before any thread starts: it sets a process environment variable.
pub fn prepare_environment() {
    #[cfg(unix)]
    {
        use std::os::unix::fs::{DirBuilderExt as _, MetadataExt as _};
        if std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir()) {
            return;
        }
        let uid = std::fs::metadata("/proc/self").map(|m| m.uid()).unwrap_or(0);
        let dir = std::env::temp_dir().join(format!("pmsgp-runtime-{uid}"));
        let made = std::fs::DirBuilder::new().mode(0o700).create(&dir);
        if made.is_ok() || dir.is_dir() {
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
}

/// One rigid part to draw.
#[derive(Debug, Clone)]
pub struct RenderPart {
    /// Instance id (the object's id, >= 1).
    pub object: u32,
    pub mesh: Arc<VisualMesh>,
    pub appearance: Appearance,
}

/// What a renderer is prepared with: everything but the poses.
#[derive(Debug, Clone)]
pub struct SceneGeometry {
    /// Table-top size [x, y]; the top is at z = 0, id 0.
    pub table: [f32; 2],
    pub parts: Vec<RenderPart>,
}

impl SceneGeometry {
    /// The parts of every object of a pile, in id order.
    pub fn of_pile(pile: &Pile, table: &TableSpec) -> Self {
        let parts = pile
            .objects
            .iter()
            .flat_map(|o| {
                o.model.parts.iter().map(move |p| RenderPart {
                    object: o.id,
                    mesh: p.visual.clone(),
                    appearance: o.model.appearance.clone(),
                })
            })
            .collect();
        SceneGeometry {
            table: table.size,
            parts,
        }
    }

    /// Current world poses of the parts, in the same order as `parts`. A part whose body has
    /// left the world (an object removed) gets `None` and is not drawn.
    pub fn poses(pile: &Pile) -> Vec<Option<Isometry3<f32>>> {
        pile.objects
            .iter()
            .flat_map(|o| {
                o.bodies
                    .iter()
                    .map(|b| pile.world.body(b.handle).map(|rb| *rb.position()))
            })
            .collect()
    }
}

/// A rendered view (or a region of one): row-major buffers of `region.width x region.height`.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub region: Region,
    pub rgb: Vec<[u8; 3]>,
    /// Metres along the optical axis; 0 where nothing was hit.
    pub depth: Vec<f32>,
    /// Instance ids; 0 for the table and the background. Ground truth: for tests, oracles and
    /// bookkeeping, never for a policy under test.
    pub ids: Vec<u32>,
}

impl Frame {
    pub fn empty(region: Region) -> Frame {
        let n = region.pixels();
        Frame {
            region,
            rgb: vec![[0; 3]; n],
            depth: vec![0.0; n],
            ids: vec![0; n],
        }
    }
}

/// A way of rendering views of a pile.
pub trait Renderer {
    /// The registry name, recorded in result files.
    fn name(&self) -> &'static str;
    /// A one-line description of the device (adapter name for the GPU).
    fn device(&self) -> String;
    /// Takes the pile's geometry (once per pile).
    fn prepare(&mut self, geometry: &SceneGeometry) -> Result<()>;
    /// Renders `region` of the view from `camera` with parts at `poses`.
    fn render(&mut self, camera: &Camera, poses: &[Option<Isometry3<f32>>], region: Region) -> Result<Frame>;
}

/// Names of the renderers.
pub const RENDERERS: [&str; 2] = ["gpu", "cpu"];
