//! The CPU reference renderer: one ray per pixel, cast with parry against each part's triangle
//! mesh, rows in parallel with rayon.
//!
//! It is the fallback where no GPU adapter exists and the reference the GPU renderer is tested
//! against. Per pile it builds one parry `TriMesh` (with its BVH) per distinct visual mesh, in
//! the part's own frame; per frame it only bins the parts' projected bounding boxes into 16 x 16
//! pixel tiles, so a ray is tested against the few parts that can cover its pixel, transformed
//! into each part's frame. Every pixel is a pure function of the scene and the view, so the
//! image does not depend on the thread count.

use super::texture::{albedo, shade, TABLE_COLOUR};
use super::{Frame, Renderer, SceneGeometry};
use crate::camera::{Camera, Intrinsics, Region};
use crate::error::{Error, Result};
use nalgebra::{Isometry3, Point3};
use parry3d::bounding_volume::Aabb;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::Arc;

const TILE: u32 = 16;

struct PreparedPart {
    object: u32,
    mesh: Arc<TriMesh>,
    local_aabb: Aabb,
    appearance: crate::catalog::Appearance,
}

/// Ray-casting renderer.
#[derive(Default)]
pub struct CpuRenderer {
    table: [f32; 2],
    parts: Vec<PreparedPart>,
}

impl CpuRenderer {
    pub fn new() -> Self {
        Self::default()
    }
}

/// Image rectangle (inclusive-exclusive, clamped to `region`) that a world box can cover.
fn screen_rect(camera: &Camera, aabb: &Aabb, region: &Region) -> Option<[u32; 4]> {
    let mut lo = [f32::INFINITY; 2];
    let mut hi = [f32::NEG_INFINITY; 2];
    for v in aabb.vertices() {
        match camera.project_world(&v) {
            Some((uv, _)) => {
                lo = [lo[0].min(uv.x), lo[1].min(uv.y)];
                hi = [hi[0].max(uv.x), hi[1].max(uv.y)];
            }
            // A corner behind the camera: the box may cover anything.
            None => return Some([region.x, region.y, region.x + region.width, region.y + region.height]),
        }
    }
    let x0 = (lo[0].floor().max(region.x as f32)) as u32;
    let y0 = (lo[1].floor().max(region.y as f32)) as u32;
    let x1 = (hi[0].ceil().min((region.x + region.width) as f32)).max(0.0) as u32;
    let y1 = (hi[1].ceil().min((region.y + region.height) as f32)).max(0.0) as u32;
    (x0 < x1 && y0 < y1).then_some([x0, y0, x1, y1])
}

impl Renderer for CpuRenderer {
    fn name(&self) -> &'static str {
        "cpu"
    }

    fn device(&self) -> String {
        format!("CPU ray casting on {} threads", rayon::current_num_threads())
    }

    fn prepare(&mut self, geometry: &SceneGeometry) -> Result<()> {
        let mut built: HashMap<*const crate::catalog::VisualMesh, Arc<TriMesh>> = HashMap::new();
        self.table = geometry.table;
        self.parts = geometry
            .parts
            .iter()
            .map(|p| {
                let key = Arc::as_ptr(&p.mesh);
                let mesh = match built.get(&key) {
                    Some(m) => m.clone(),
                    None => {
                        let m = TriMesh::new(p.mesh.vertices.clone(), p.mesh.indices.clone())
                            .map_err(|e| Error::Internal(format!("mesh of object {}: {e}", p.object)))?;
                        let m = Arc::new(m);
                        built.insert(key, m.clone());
                        m
                    }
                };
                let local_aabb = mesh.local_aabb();
                Ok(PreparedPart {
                    object: p.object,
                    mesh,
                    local_aabb,
                    appearance: p.appearance.clone(),
                })
            })
            .collect::<Result<_>>()?;
        Ok(())
    }

    fn render(&mut self, camera: &Camera, poses: &[Option<Isometry3<f32>>], region: Region) -> Result<Frame> {
        if poses.len() != self.parts.len() {
            return Err(Error::Internal(format!(
                "{} poses for {} parts",
                poses.len(),
                self.parts.len()
            )));
        }
        // Bin parts into tiles of the region.
        let tiles_x = region.width.div_ceil(TILE);
        let tiles_y = region.height.div_ceil(TILE);
        let mut tiles: Vec<Vec<usize>> = vec![Vec::new(); (tiles_x * tiles_y) as usize];
        // Nearest depth each part can have: tiles test parts nearest first and stop at the first
        // part that starts behind the best hit so far.
        let mut near = vec![f32::INFINITY; self.parts.len()];
        let axis = camera.axis();
        let eye = camera.position();
        for (k, (part, pose)) in self.parts.iter().zip(poses).enumerate() {
            let Some(pose) = pose else { continue };
            let world = part.local_aabb.transform_by(pose);
            near[k] = world
                .vertices()
                .iter()
                .map(|v| (v - eye).dot(&axis))
                .fold(f32::INFINITY, f32::min);
            let Some([x0, y0, x1, y1]) = screen_rect(camera, &world, &region) else {
                continue;
            };
            for ty in (y0 - region.y) / TILE..(y1 - region.y).div_ceil(TILE) {
                for tx in (x0 - region.x) / TILE..(x1 - region.x).div_ceil(TILE) {
                    tiles[(ty * tiles_x + tx) as usize].push(k);
                }
            }
        }
        for tile in tiles.iter_mut() {
            tile.sort_by(|&a, &b| near[a].total_cmp(&near[b]));
        }
        let inverse: Vec<Option<Isometry3<f32>>> = poses.iter().map(|p| p.map(|p| p.inverse())).collect();
        let mut frame = Frame::empty(region);
        let w = region.width as usize;
        let origin = eye;
        let (tx, ty) = (self.table[0] / 2.0, self.table[1] / 2.0);
        frame
            .rgb
            .par_chunks_mut(w)
            .zip(frame.depth.par_chunks_mut(w))
            .zip(frame.ids.par_chunks_mut(w))
            .enumerate()
            .for_each(|(row, ((rgb, depth), ids))| {
                let j = region.y + row as u32;
                for (col, ((c, d), id)) in rgb.iter_mut().zip(depth.iter_mut()).zip(ids.iter_mut()).enumerate() {
                    let i = region.x + col as u32;
                    let dir = camera.ray_direction(&Intrinsics::pixel_centre(i, j));
                    // The table top: the plane z = 0 within the table's extent.
                    let mut best: Option<(f32, [u8; 3], u32)> = None;
                    if dir.z < 0.0 {
                        let t = -origin.z / dir.z;
                        let p = origin + dir * t;
                        if t > 0.0 && p.x.abs() <= tx && p.y.abs() <= ty {
                            best = Some((t, shade(TABLE_COLOUR, -dir.z), 0));
                        }
                    }
                    let tile = &tiles[((row as u32 / TILE) * tiles_x + col as u32 / TILE) as usize];
                    let along = dir.dot(&axis);
                    for &k in tile {
                        if best.is_some_and(|b| near[k] >= b.0 * along) {
                            break;
                        }
                        let Some(inv) = &inverse[k] else { continue };
                        let part = &self.parts[k];
                        let local = Ray::new(inv * origin, inv * dir);
                        let max_t = best.map_or(f32::MAX, |b| b.0);
                        if let Some(hit) = part.mesh.cast_local_ray_and_get_normal(&local, max_t, false) {
                            let p: Point3<f32> = local.point_at(hit.time_of_impact);
                            let cos = hit.normal.dot(&local.dir).abs();
                            best = Some((
                                hit.time_of_impact,
                                shade(albedo(&part.appearance, &p), cos),
                                part.object,
                            ));
                        }
                    }
                    if let Some((t, colour, object)) = best {
                        *d = t * dir.dot(&axis);
                        *c = colour;
                        *id = object;
                    }
                }
            });
        Ok(frame)
    }
}
