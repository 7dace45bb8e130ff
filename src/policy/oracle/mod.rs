//! `oracle`: the upper bound of what the simulated gripper allows. It is allowed ground truth
//! (the true instance masks) and plans in world coordinates from the depth it sees.
//!
//! Objects are tried topmost first (by the nearest depth pixel of each true visible mask), each
//! from a camera moved straight above it: seen from 12 cm off the optical axis, a lying
//! bottle's silhouette centre is ~1 cm off its axis (measured). In the aligned view every pixel
//! is deprojected to the point it sees, and a height map of the scene is made of them.
//!
//! A candidate is a closing direction (5-degree steps) through a centre point: the object's
//! visible centroid first, then rings of points 1 to 8 cm around it (a lying mug's handle
//! makes every line through its centroid too wide; a doll's arms make every line through its
//! torso too wide, and its head and legs are 6-9 cm from its centre). Its width is the mask's metric extent along
//! the closing direction within a pad-wide band, and the grasp centre the middle of that extent.
//! The height map says where the fingers and the palm (a finger length above the tips) would
//! stop; the candidate's shortfall is how far above the executor's aim that is. A candidate
//! whose jaws would first touch the object off the middle of their pads (the end of a long
//! object, a face slanted to the pads) pushes it out sideways, and is taken only when nothing
//! else is found. The aim is the
//! executor's own: 3.5 cm below the surface the grasp centre's depth pixel shows (eq. 1-3), or
//! just above the table, with the centre put on the object's highest pixel within 3 mm; one
//! convention for plan and execution (ARCHITECTURE.md, "Descents"). Stopping short pinches the object by its top edge:
//! most slips in clutter came from descents stopped 15-30 mm short (measured). The first ring
//! with a candidate short by at most `max_shortfall` gives the narrowest such grasp; failing
//! every object tried, the grasp with the smallest shortfall.

use super::{Observation, Policy, View};
use crate::camera::Region;
use crate::error::Result;
use crate::grasp::ImageGrasp;
use crate::scene::GripperSpec;
use geometry::{Band, Extent, HeightMap};
use nalgebra::{Point2, Point3, Vector2, Vector3};

mod geometry;

#[derive(Debug, Clone, serde::Serialize)]
pub struct OraclePolicy {
    pub angle_step_deg: f32,
    /// Smallest visible mask, in pixels, worth a grasp.
    pub min_pixels: usize,
    /// How far above the executor's aim the fingers may stop, metres.
    pub max_shortfall: f32,
    /// Objects tried, topmost first, before settling for the best grasp found.
    pub max_objects: usize,
    /// Side of the centre block rendered once the camera is above an object, pixels.
    pub aligned_view_px: u32,
    /// Radii of the rings of candidate centres around the centroid, metres, and points per ring.
    pub rings: Vec<(f32, u32)>,
    /// Height map cell, metres.
    pub cell: f32,
    /// Margin around the fingers' and palm's footprints that must be free too, metres: the
    /// execution misses its aim by the trial's calibration error (2 mm per axis by default), and
    /// a pad corner landing on an edge stops the descent (measured on lone toys: fingers stopped
    /// 20-25 mm short on their own target's edge, 5 mm beyond the planned opening).
    pub clearance: f32,
    /// Least gap between an object and each jaw at full stroke, metres: an object up to the
    /// stroke less twice this is grasped with the jaws opened fully.
    pub min_gap: f32,
    /// Least extent of the mask between the jaws, metres: less is a sliver of an object hidden
    /// by others, not a side to close on (measured, extreme-clutter-household seed 31: seven
    /// descents stopped 35-85 mm short on grasps planned at extents under 1 mm).
    pub min_width: f32,
    /// Standard deviations of the robot's hand-eye calibration error (`sensor.calibration_translation`,
    /// per axis) that each jaw is opened beyond the executor's own margin, as far as the stroke
    /// allows, as the paper's OGR widens by the calibration error e_c: the trial's error shifts
    /// every grasp of a trial alike, and at 2 mm per axis a trial 6 mm off along the closing axis
    /// (measured, seed 23) put a pad on the edge of every object that filled the opening.
    pub calibration_sigmas: f32,
    /// Share of the pad's width, about its middle, within which each jaw must first touch the
    /// object (the mask's extent within that narrower band no more than `edge_tolerance` short
    /// of the full band's). A pad that meets its object with a side edge presses on a face
    /// slanted to it, and past the friction cone's 45 degrees (the pads' friction of 1) it
    /// pushes the object out sideways instead of squeezing it: measured in
    /// high-clutter-household at seed 0, every loss but one had its pads touch the target 14-16
    /// mm from their middle (the 15 mm edge), at the end of a box, mug, tube or sponge, with
    /// contact normals 37-58 degrees off the closing axis, and no success had one past 40. With
    /// the defaults a flat face passes within about 15 degrees of square to the pads
    /// (atan(2 / 7.5)), which one of the 5-degree directions always is.
    pub pad_middle: f32,
    /// See `pad_middle`, metres.
    pub edge_tolerance: f32,
}

impl Default for OraclePolicy {
    fn default() -> Self {
        OraclePolicy {
            angle_step_deg: 5.0,
            min_pixels: 30,
            max_shortfall: 0.005,
            max_objects: 10,
            aligned_view_px: 448,
            rings: vec![
                (0.0, 1),
                (0.01, 8),
                (0.02, 12),
                (0.03, 16),
                (0.045, 20),
                (0.06, 24),
                (0.08, 32),
            ],
            cell: 0.002,
            clearance: 0.003,
            min_gap: 0.002,
            min_width: 0.005,
            calibration_sigmas: 3.0,
            pad_middle: 0.5,
            edge_tolerance: 0.002,
        }
    }
}

/// A candidate grasp: how far above the executor's aim its fingers would stop, and how much of
/// the calibration allowance each jaw lacks (an object nearly as wide as the stroke), metres;
/// whether a jaw would first touch it with its pad's side edge (see `pad_middle`).
struct Candidate {
    grasp: ImageGrasp,
    shortfall: f32,
    deficit: f32,
    width: f32,
    edge: bool,
}

impl Candidate {
    /// What ranks it: both are millimetres a pad may land on something.
    fn risk(&self) -> f32 {
        self.shortfall + self.deficit
    }

    /// A grasp that squeezes beats one that pushes, whatever their risks.
    fn better_than(&self, other: &Candidate) -> bool {
        if self.edge != other.edge {
            return !self.edge;
        }
        self.risk() < other.risk() - 1e-4 || ((self.risk() - other.risk()).abs() <= 1e-4 && self.width < other.width)
    }

    /// Good enough to take without looking further.
    fn clean(&self, max_shortfall: f32) -> bool {
        !self.edge && self.shortfall <= max_shortfall && self.deficit <= 0.001
    }
}

impl OraclePolicy {
    /// Whether a jaw of a pad `half` wide centred `across` first touches the object (whose extent
    /// in that band is `full`) outside the middle `pad_middle` of its pad.
    fn touches_with_edge(&self, band: &Band, full: Extent, across: f32, half: f32) -> bool {
        band.extent(across, self.pad_middle * half)
            .is_none_or(|m| m.hi < full.hi - self.edge_tolerance || m.lo > full.lo + self.edge_tolerance)
    }

    /// The best candidate on object `id` in `view` (see the module documentation).
    /// `spare` is the calibration allowance per jaw, metres.
    fn best_on(&self, view: &View, ids: &[u32], id: u32, g: &GripperSpec, spare: f32) -> Option<Candidate> {
        let w = view.width();
        let cam = &view.camera;
        let points: Vec<Option<Point3<f32>>> = (0..ids.len())
            .map(|k| {
                let d = view.depth[k];
                (d > 0.0).then(|| {
                    let uv = Point2::new(
                        (k % w) as f32 + 0.5 + view.region.x as f32,
                        (k / w) as f32 + 0.5 + view.region.y as f32,
                    );
                    cam.deproject_world(&uv, d)
                })
            })
            .collect();
        let mask: Vec<Vector2<f32>> = (0..ids.len())
            .filter(|&k| ids[k] == id)
            .filter_map(|k| points[k].map(|p| p.xy().coords))
            .collect();
        if mask.len() < self.min_pixels {
            return None;
        }
        let seen: Vec<Point3<f32>> = points.iter().flatten().copied().collect();
        let map = HeightMap::of(&seen, self.cell);
        let n = mask.len() as f32;
        let centroid = mask.iter().fold(Vector2::zeros(), |a, p| a + p / n);
        let [palm_a, palm_b] = g.palm_half_extents();
        let to_image = cam.world_from_camera.rotation.inverse();
        let table_z = 0.0;
        let steps = (180.0 / self.angle_step_deg) as u32;
        let bands: Vec<Band> = (0..steps)
            .map(|s| {
                let yaw = (s as f32 * self.angle_step_deg).to_radians();
                Band::of(&mask, Vector2::new(yaw.cos(), yaw.sin()))
            })
            .collect();
        let mut fallback: Option<Candidate> = None;
        for &(radius, count) in &self.rings {
            let mut best: Option<Candidate> = None;
            for j in 0..count {
                let phi = std::f32::consts::TAU * j as f32 / count as f32;
                let through = centroid + Vector2::new(phi.cos(), phi.sin()) * radius;
                for (s, band) in bands.iter().enumerate() {
                    let yaw = (s as f32 * self.angle_step_deg).to_radians();
                    let u = Vector2::new(yaw.cos(), yaw.sin());
                    let v = Vector2::new(-u.y, u.x);
                    // The mask's extent along u within the pad-wide band through `through`.
                    let Some(extent) = band.extent(through.dot(&v), g.pad_width / 2.0) else {
                        continue;
                    };
                    let (lo, hi) = (extent.lo, extent.hi);
                    let width = hi - lo;
                    if !width.is_finite() || width < self.min_width || width > g.stroke - 2.0 * self.min_gap {
                        continue;
                    }
                    // Commanded wider by the calibration allowance where the stroke allows; the
                    // executor opens to that plus its margin, at most the stroke.
                    let commanded = width.max((width + 2.0 * spare).min(g.stroke - g.opening_margin));
                    let deficit = (spare - (commanded - width) / 2.0).max(0.0);
                    let edge = self.touches_with_edge(band, extent, through.dot(&v), g.pad_width / 2.0);
                    // The shortfall is never negative, so the deficit bounds the risk from
                    // below: a candidate that cannot beat the best so far is not looked at.
                    if best.as_ref().is_some_and(|b| {
                        (edge && !b.edge)
                            || (edge == b.edge
                                && (deficit > b.risk() + 1e-4 || (deficit >= b.risk() - 1e-4 && width >= b.width)))
                    }) {
                        continue;
                    }
                    let mid = through + u * ((lo + hi) / 2.0 - through.dot(&u));
                    let centre_z = map.max_in(mid, u, [-0.003, 0.003], 0.003);
                    if !centre_z.is_finite() {
                        continue;
                    }
                    // The grasp centre as a pixel: the surface above `mid`, on the object.
                    let Some((uv, depth)) = cam.project_world(&Point3::new(mid.x, mid.y, centre_z)) else {
                        continue;
                    };
                    // The executor aims at the surface its own depth pixel shows (eq. 1-3 on
                    // the grasp centre's pixel), and beside a bottle's neck the pixel under
                    // `mid` can show the shoulder 5 cm below the neck's top: the centre goes to
                    // the nearest pixel on the object within the box's 3 mm, so that the
                    // surface the plan assumes is the one the arm aims from.
                    let Some((uv, depth)) = highest_pixel(view, ids, id, uv, 0.003 * cam.intrinsics.fx / depth) else {
                        continue;
                    };
                    let surface_z = cam.deproject_world(&uv, depth).z;
                    let half_open = (commanded + g.opening_margin).min(g.stroke) / 2.0;
                    let c = self.clearance;
                    // Where a finger lands, and what it sweeps on its way in to the object: the
                    // jaws are one linkage, so a neighbour in either stops both.
                    let finger = [width / 2.0 + c, half_open + g.finger_thickness + c];
                    let across = g.pad_width / 2.0 + c;
                    let fingers = map
                        .max_in(mid, u, finger, across)
                        .max(map.max_in(mid, -u, finger, across));
                    // The executor aims the tips at the insertion depth, never lower than
                    // min_tip_height; they stop on whatever is highest under a finger, or a
                    // finger length below whatever is highest under the palm.
                    let aim = (surface_z - g.insertion).max(table_z + g.min_tip_height);
                    let (a, b) = (palm_a + c, palm_b + c);
                    // The palm's box in the world's axes bounds what the palm can meet: where
                    // that cannot stop it, its own (turned) rectangle need not be read.
                    let reach =
                        Vector2::new(u.x.abs() * a + v.x.abs() * b, u.y.abs() * a + v.y.abs() * b).add_scalar(1e-4);
                    let palm = if map.max_in_box(mid - reach, mid + reach) - g.finger_length <= fingers.max(aim) {
                        f32::NEG_INFINITY
                    } else {
                        map.max_in(mid, u, [-a, a], b)
                    };
                    let stop = fingers.max(palm - g.finger_length).max(aim);
                    let dir = to_image * Vector3::new(u.x, u.y, 0.0);
                    let c = Candidate {
                        // Full-image pixels; eq. 2 turns w back into `width` at the centre's depth.
                        grasp: ImageGrasp {
                            x: uv.x,
                            y: uv.y,
                            w: commanded * cam.intrinsics.fx / depth,
                            h: g.pad_width * cam.intrinsics.fx / depth,
                            theta: dir.y.atan2(dir.x),
                            quality: 1.0,
                        },
                        shortfall: stop - aim,
                        deficit,
                        width,
                        edge,
                    };
                    if best.as_ref().is_none_or(|b| c.better_than(b)) {
                        best = Some(c);
                    }
                }
            }
            match best {
                Some(b) if b.clean(self.max_shortfall) => return Some(b),
                Some(b) if fallback.as_ref().is_none_or(|f| b.better_than(f)) => fallback = Some(b),
                _ => {}
            }
        }
        fallback
    }
}

impl Policy for OraclePolicy {
    fn name(&self) -> &'static str {
        "oracle"
    }

    fn is_oracle(&self) -> bool {
        true
    }

    fn parameters(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or_default()
    }

    fn plan(&mut self, obs: &mut Observation) -> Result<Option<ImageGrasp>> {
        let home = *obs.camera();
        obs.render_full()?;
        let order = topmost_first(obs)?;
        // Topmost first; the first object with a grasp that reaches deep enough wins; failing
        // that, the grasp with the smallest shortfall of those tried.
        let mut fallback: Option<(u32, [f32; 2], bool, f32)> = None;
        for &(id, above) in order.iter().take(self.max_objects) {
            let Some(c) = self.aligned(obs, id, above)? else {
                continue;
            };
            if c.clean(self.max_shortfall) {
                return Ok(Some(c.grasp));
            }
            if fallback.is_none_or(|f| (c.edge, c.risk()) < (f.2, f.3)) {
                fallback = Some((id, above, c.edge, c.risk()));
            }
        }
        let Some((id, above, _, _)) = fallback else {
            obs.move_camera_to(home.position().x, home.position().y);
            return Ok(None);
        };
        Ok(self.aligned(obs, id, above)?.map(|c| c.grasp))
    }
}

impl OraclePolicy {
    /// Moves the camera above object `id` (at world x/y `above`), renders the centre block, and
    /// plans on the object there.
    fn aligned(&self, obs: &mut Observation, id: u32, above: [f32; 2]) -> Result<Option<Candidate>> {
        obs.move_camera_to(above[0], above[1]);
        let region = Region::centred(&obs.camera().intrinsics, self.aligned_view_px);
        obs.render(region)?;
        let ids = obs.ground_truth_ids()?.to_vec();
        let Some(view) = obs.last_view() else { return Ok(None) };
        let spare = self.calibration_sigmas * obs.sensor().calibration_translation;
        Ok(self.best_on(view, &ids, id, obs.gripper(), spare))
    }
}

/// The pixel of object `id` nearest the camera within `radius` pixels of `uv` (full-image
/// pixels), as its centre and depth: the grasp centre the executor reads its depth at.
fn highest_pixel(view: &View, ids: &[u32], id: u32, uv: Point2<f32>, radius: f32) -> Option<(Point2<f32>, f32)> {
    let (w, h) = (view.width() as i64, view.region.height as i64);
    let (lx, ly) = (
        (uv.x - view.region.x as f32).floor() as i64,
        (uv.y - view.region.y as f32).floor() as i64,
    );
    let r = radius.ceil() as i64;
    let mut best: Option<(i64, i64, f32)> = None;
    for y in (ly - r).max(0)..=(ly + r).min(h - 1) {
        for x in (lx - r).max(0)..=(lx + r).min(w - 1) {
            let (dx, dy) = ((x - lx) as f32, (y - ly) as f32);
            let k = (y * w + x) as usize;
            let d = view.depth[k];
            if dx * dx + dy * dy > radius * radius || ids[k] != id || d <= 0.0 {
                continue;
            }
            if best.is_none_or(|b| d < b.2) {
                best = Some((x, y, d));
            }
        }
    }
    best.map(|(x, y, d)| {
        (
            Point2::new(
                (x + view.region.x as i64) as f32 + 0.5,
                (y + view.region.y as i64) as f32 + 0.5,
            ),
            d,
        )
    })
}

/// The objects of the current (full) view, nearest depth first, each with the world x/y of its
/// visible centroid.
fn topmost_first(obs: &Observation) -> Result<Vec<(u32, [f32; 2])>> {
    let ids = obs.ground_truth_ids()?;
    let Some(view) = obs.last_view() else { return Ok(vec![]) };
    let w = view.width();
    // id -> (nearest depth, sum x, sum y, sum depth, count)
    let mut stats: std::collections::BTreeMap<u32, (f32, f64, f64, f64, usize)> = Default::default();
    for (k, &id) in ids.iter().enumerate() {
        let d = view.depth[k];
        if id != 0 && d > 0.0 {
            let e = stats.entry(id).or_insert((f32::INFINITY, 0.0, 0.0, 0.0, 0));
            e.0 = e.0.min(d);
            e.1 += (k % w) as f64 + 0.5;
            e.2 += (k / w) as f64 + 0.5;
            e.3 += d as f64;
            e.4 += 1;
        }
    }
    let mut order: Vec<(u32, f32, [f32; 2])> = stats
        .into_iter()
        .map(|(id, (near, sx, sy, sd, n))| {
            let n = n as f64;
            let uv = Point2::new(
                (sx / n) as f32 + view.region.x as f32,
                (sy / n) as f32 + view.region.y as f32,
            );
            let p = view.camera.deproject_world(&uv, (sd / n) as f32);
            (id, near, [p.x, p.y])
        })
        .collect();
    order.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    Ok(order.into_iter().map(|(id, _, xy)| (id, xy)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Camera;
    use crate::scene::CameraSpec;

    #[test]
    fn the_grasp_centre_moves_to_the_objects_nearest_pixel_within_the_radius() {
        // A 20 x 20 block at (100, 50) of the image: object 1 everywhere, its nearest pixel
        // (a bottle's neck seen from above) 3 px right of the start, a nearer pixel of object 2
        // beside it and a nearer one of object 1 beyond the radius.
        let cam = Camera::home(&CameraSpec::default());
        let region = Region {
            x: 100,
            y: 50,
            width: 20,
            height: 20,
        };
        let mut depth = vec![0.35_f32; 400];
        let mut ids = vec![1_u32; 400];
        let at = |x: usize, y: usize| y * 20 + x;
        depth[at(13, 10)] = 0.30;
        depth[at(11, 10)] = 0.25;
        ids[at(11, 10)] = 2;
        depth[at(19, 10)] = 0.20;
        let view = View::new(cam, region, vec![[0, 0, 0]; 400], depth);
        let (uv, d) = highest_pixel(&view, &ids, 1, Point2::new(110.5, 60.5), 4.0).unwrap();
        assert_eq!((uv, d), (Point2::new(113.5, 60.5), 0.30));
        // No pixel of the object within the radius: no centre.
        assert!(highest_pixel(&view, &ids, 3, Point2::new(110.5, 60.5), 4.0).is_none());
    }

    #[test]
    fn a_pad_that_meets_an_object_with_its_side_edge_is_told_from_one_that_meets_it_square() {
        // A 40 x 120 mm box of 0.5 mm pixels, its long side across the closing direction (x),
        // turned by `turn`; the pads are 30 mm wide.
        let edge_at = |turn_deg: f32, across: f32| {
            let (c, s) = (turn_deg.to_radians().cos(), turn_deg.to_radians().sin());
            let mut mask = vec![];
            for i in 0..80 {
                for j in 0..240 {
                    let (x, y) = (-0.02 + (i as f32 + 0.5) * 0.0005, -0.06 + (j as f32 + 0.5) * 0.0005);
                    mask.push(Vector2::new(c * x - s * y, s * x + c * y));
                }
            }
            let band = Band::of(&mask, Vector2::x());
            let full = band.extent(across, 0.015).unwrap();
            OraclePolicy::default().touches_with_edge(&band, full, across, 0.015)
        };
        // Nearly square to the jaws: across its middle, and with half the pad over its end.
        assert!(!edge_at(5.0, 0.0));
        assert!(!edge_at(5.0, 0.06));
        // The end's last 3 mm under one side of the pads only.
        assert!(edge_at(5.0, 0.072));
        assert!(edge_at(5.0, -0.072));
        // Its faces 30 degrees off the pads: the pads' corners meet them first.
        assert!(edge_at(30.0, 0.0));
    }
}
