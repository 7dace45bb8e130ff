//! `pmsgp render`: settle a pile and write what the camera sees at its home pose.

use crate::camera::{sensor, Camera, Region};
use crate::error::{Error, Result};
use crate::output::{encode_png, ensure_dir, write_atomic};
use crate::pile::build_from_scene;
use crate::pile::PileRequest;
use crate::render::{choose, Frame, RendererChoice, SceneGeometry};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Debug, Clone)]
pub struct RenderRequest {
    pub pile: PileRequest,
    pub renderer: RendererChoice,
    /// Exact depth: no sensor model.
    pub no_noise: bool,
    /// Keep holes as 0 in depth.npy (no hole filling).
    pub raw: bool,
}

#[derive(Debug, Clone)]
pub struct RenderOutcome {
    pub renderer: &'static str,
    pub device: String,
    /// A line to print when the GPU was asked for implicitly and could not be had.
    pub fallback: Option<String>,
    pub objects: usize,
    pub out: PathBuf,
}

/// `camera.json`.
#[derive(Serialize)]
struct CameraJson {
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    width: u32,
    height: u32,
    /// Row-major 4x4.
    world_from_camera: [[f32; 4]; 4],
    renderer: String,
}

pub fn run(req: &RenderRequest) -> Result<RenderOutcome> {
    let mut scene = req.pile.resolve()?;
    if req.no_noise {
        scene.spec.sensor.enabled = false;
    }
    if req.raw {
        scene.spec.sensor.fill_holes = false;
    }
    let (mut renderer, fallback) = choose(req.renderer)?;
    let resolved = scene.resolved_toml()?;
    let (pile, _) = build_from_scene(&scene)?;
    let geometry = SceneGeometry::of_pile(&pile, &scene.spec.table);
    renderer.prepare(&geometry)?;
    let camera = Camera::home(&scene.spec.camera);
    let k = camera.intrinsics;
    let mut frame = renderer.render(&camera, &SceneGeometry::poses(&pile), Region::full(&k))?;
    let w = k.width as usize;
    sensor::apply(&scene.spec.sensor, &mut frame.depth, w, scene.spec.seed, 0);
    let mut policy_depth = frame.depth.clone();
    if scene.spec.sensor.fill_holes {
        sensor::fill_holes(&mut policy_depth, w);
    }

    let out = &req.pile.out;
    ensure_dir(out)?;
    write_atomic(&out.join("scene.toml"), resolved.as_bytes())?;
    write_images(out, &frame, &policy_depth)?;
    let m = camera.world_from_camera_matrix();
    let cam = CameraJson {
        fx: k.fx,
        fy: k.fy,
        cx: k.cx,
        cy: k.cy,
        width: k.width,
        height: k.height,
        world_from_camera: std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])),
        renderer: renderer.name().to_string(),
    };
    let json = serde_json::to_string_pretty(&cam).map_err(|e| Error::Internal(format!("camera.json: {e}")))?;
    write_atomic(&out.join("camera.json"), format!("{json}\n").as_bytes())?;
    Ok(RenderOutcome {
        renderer: renderer.name(),
        device: renderer.device(),
        fallback,
        objects: pile.objects.len(),
        out: out.clone(),
    })
}

/// rgb.png, depth.png (sensor depth, 16-bit mm, holes 0), instances.png, depth.npy (what the
/// policy sees).
fn write_images(out: &std::path::Path, frame: &Frame, policy_depth: &[f32]) -> Result<()> {
    let (w, h) = (frame.region.width, frame.region.height);
    let rgb = image::RgbImage::from_raw(w, h, frame.rgb.iter().flatten().copied().collect())
        .ok_or_else(|| Error::Internal("rgb buffer size".into()))?;
    encode_png(&out.join("rgb.png"), rgb)?;
    let mm: Vec<u16> = frame
        .depth
        .iter()
        .map(|&d| (d * 1000.0).round().clamp(0.0, 65535.0) as u16)
        .collect();
    let depth = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(w, h, mm)
        .ok_or_else(|| Error::Internal("depth buffer size".into()))?;
    encode_png(&out.join("depth.png"), depth)?;
    let ids: Vec<u16> = frame.ids.iter().map(|&i| i.min(u16::MAX as u32) as u16).collect();
    let ids = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(w, h, ids)
        .ok_or_else(|| Error::Internal("instance buffer size".into()))?;
    encode_png(&out.join("instances.png"), ids)?;
    let arr = ndarray::Array2::from_shape_vec((h as usize, w as usize), policy_depth.to_vec())
        .map_err(|e| Error::Internal(format!("depth array: {e}")))?;
    let mut npy = Vec::new();
    ndarray_npy::WriteNpyExt::write_npy(&arr, &mut npy).map_err(|e| Error::Internal(format!("depth.npy: {e}")))?;
    write_atomic(&out.join("depth.npy"), &npy)
}
