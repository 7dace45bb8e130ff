//! Contour Prompt Sampling (paper section IV-A, DESIGN.md "PSP"): from a first mask M_f, prompt
//! points along its contour for a second segmentation M_s, and a depth mask M_d that CPS unions
//! with it: M_r = M_s union M_d.
//!
//! 1. The Sobel edges of M_f ([`Mask::edges`]).
//! 2. Their farthest pair (p_m, p_m'), exactly, by the convex hull and rotating calipers
//!    (O(n log n) instead of all pairs).
//! 3. The perpendicular bisector of that pair intersected with the edges; of those
//!    intersections the farthest pair (p_mp, p_mp').
//! 4. Prompts: the centre and the four points, or the centre and (p_m, p_m') when the bisector
//!    meets the edges fewer than twice (the reference's 5 or 3 positive points).
//! 5. M_d: depth region growing from the centre pixel within 8 mm of its depth, dilated 3x3.

use super::mask::{grow_depth, Mask};
use super::Pixel;
use imageproc::point::Point;

/// CPS parameters; defaults are the reference implementation's.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CpsSpec {
    /// Depth tolerance of the region grown from the centre, metres. Default 0.008.
    pub depth_tolerance: f32,
}

impl Default for CpsSpec {
    fn default() -> Self {
        CpsSpec { depth_tolerance: 0.008 }
    }
}

fn dist2(a: Point<i64>, b: Point<i64>) -> i64 {
    (a.x - b.x).pow(2) + (a.y - b.y).pow(2)
}

/// Twice the signed area of the triangle (a, b, c).
fn cross(a: Point<i64>, b: Point<i64>, c: Point<i64>) -> i64 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

/// The farthest pair of `points` (a diameter), or `None` for fewer than two distinct points.
pub fn farthest_pair(points: &[Pixel]) -> Option<(Pixel, Pixel)> {
    let pts: Vec<Point<i64>> = points.iter().map(|&(x, y)| Point::new(x as i64, y as i64)).collect();
    let hull = imageproc::geometry::convex_hull(pts);
    let n = hull.len();
    let px = |p: Point<i64>| (p.x as u32, p.y as u32);
    match n {
        0 | 1 => return None,
        2 => return Some((px(hull[0]), px(hull[1]))),
        _ => {}
    }
    // Rotating calipers: for each hull edge, the vertex farthest from its line is antipodal to
    // both of its ends; the diameter is among those antipodal pairs.
    let (mut best, mut pair) = (-1, (hull[0], hull[1]));
    let mut j = 1;
    for i in 0..n {
        let (a, b) = (hull[i], hull[(i + 1) % n]);
        while cross(a, b, hull[(j + 1) % n]).abs() > cross(a, b, hull[j]).abs() {
            j = (j + 1) % n;
        }
        for (p, q) in [(a, hull[j]), (b, hull[j])] {
            let d = dist2(p, q);
            if d > best {
                best = d;
                pair = (p, q);
            }
        }
    }
    Some((px(pair.0), px(pair.1)))
}

/// The edge pixels the perpendicular bisector of (p, q) passes through (pixel centres within
/// half a pixel's extent along the line's normal), and of those the two farthest apart along it.
pub fn bisector_pair(edges: &[Pixel], p: Pixel, q: Pixel) -> Option<(Pixel, Pixel)> {
    let (px, py) = (p.0 as f32, p.1 as f32);
    let (dx, dy) = (q.0 as f32 - px, q.1 as f32 - py);
    let len = dx.hypot(dy);
    if len == 0.0 {
        return None;
    }
    let (mx, my) = (px + dx / 2.0, py + dy / 2.0);
    // The bisector's normal is (dx, dy) / len; a unit pixel reaches (|dx| + |dy|) / 2 / len along it.
    let half = (dx.abs() + dy.abs()) / 2.0 / len;
    let along = |e: &Pixel| (e.0 as f32 - mx) * -dy / len + (e.1 as f32 - my) * dx / len;
    let on: Vec<&Pixel> = edges
        .iter()
        .filter(|e| ((e.0 as f32 - mx) * dx / len + (e.1 as f32 - my) * dy / len).abs() <= half)
        .collect();
    let lo = on.iter().min_by(|a, b| along(a).total_cmp(&along(b)))?;
    let hi = on.iter().max_by(|a, b| along(a).total_cmp(&along(b)))?;
    (along(lo) < along(hi)).then_some((**lo, **hi))
}

/// The prompts for the second segmentation: the centre and up to four contour points.
pub fn prompts(first: &Mask, centre: Pixel) -> Vec<Pixel> {
    let edges = first.edges();
    let mut out = vec![centre];
    if let Some((pm, pm2)) = farthest_pair(&edges) {
        out.extend([pm, pm2]);
        if let Some((pp, pp2)) = bisector_pair(&edges, pm, pm2) {
            out.extend([pp, pp2]);
        }
    }
    out
}

/// M_r = M_s union dilate3(M_d), M_d grown over `depth` (the view's, `width` wide) from the centre.
pub fn refine(second: &Mask, depth: &[f32], centre: Pixel, spec: &CpsSpec) -> Mask {
    let grown = grow_depth(depth, second.width, centre, spec.depth_tolerance).dilate3();
    second.union(&grown)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn brute_force(points: &[Pixel]) -> i64 {
        let mut best = 0;
        for a in points {
            for b in points {
                let d = (a.0 as i64 - b.0 as i64).pow(2) + (a.1 as i64 - b.1 as i64).pow(2);
                best = best.max(d);
            }
        }
        best
    }

    fn d2(p: (Pixel, Pixel)) -> i64 {
        (p.0 .0 as i64 - p.1 .0 as i64).pow(2) + (p.0 .1 as i64 - p.1 .1 as i64).pow(2)
    }

    #[test]
    fn the_farthest_pair_is_exact_against_all_pairs() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for n in [2, 3, 5, 17, 200] {
            for _ in 0..20 {
                let pts: Vec<Pixel> = (0..n)
                    .map(|_| (rng.random_range(0..60), rng.random_range(0..40)))
                    .collect();
                match farthest_pair(&pts) {
                    Some(pair) => assert_eq!(d2(pair), brute_force(&pts), "{pts:?}"),
                    None => assert_eq!(brute_force(&pts), 0),
                }
            }
        }
        assert_eq!(farthest_pair(&[(3, 3)]), None);
    }

    #[test]
    fn a_rectangle_gives_its_diagonal_and_points_on_its_long_sides() {
        let m = Mask::from_fn(40, 30, |x, y| (5..35).contains(&x) && (10..20).contains(&y));
        let edges = m.edges();
        let (p, q) = farthest_pair(&edges).unwrap();
        assert_eq!(d2((p, q)), 29 * 29 + 9 * 9, "{p:?} {q:?}");
        let (a, b) = bisector_pair(&edges, p, q).unwrap();
        // The bisector of a diagonal crosses the two long sides, near the middle.
        let mut ys = [a.1, b.1];
        ys.sort();
        assert_eq!(ys, [10, 19], "{a:?} {b:?}");
        assert!((10..30).contains(&a.0) && (10..30).contains(&b.0));
        let ps = prompts(&m, (20, 15));
        assert_eq!(ps.len(), 5);
        assert!(ps.iter().all(|&(x, y)| m.get(x as i64, y as i64)));
    }

    #[test]
    fn a_one_pixel_line_gives_three_prompts() {
        // The bisector of a horizontal line's ends meets it once: the centre and the two ends.
        let m = Mask::from_fn(30, 5, |x, y| y == 2 && (3..27).contains(&x));
        let ps = prompts(&m, (15, 2));
        assert_eq!(ps.len(), 3, "{ps:?}");
        assert!(ps.contains(&(3, 2)) && ps.contains(&(26, 2)));
    }

    #[test]
    fn refinement_adds_the_depth_region_to_a_partial_mask() {
        // A 20 x 20 view: an object top at 0.30 m in the 10 x 10 block at (5, 5), table at 0.40.
        let w = 20;
        let depth: Vec<f32> = (0..w * w)
            .map(|k| {
                if (5..15).contains(&(k % w)) && (5..15).contains(&(k / w)) {
                    0.30
                } else {
                    0.40
                }
            })
            .collect();
        // A segmenter that found only the left half.
        let half = Mask::from_fn(w as u32, w as u32, |x, y| (5..10).contains(&x) && (5..15).contains(&y));
        let r = refine(&half, &depth, (12, 10), &CpsSpec::default());
        // The whole block, grown by the 3x3 dilation: 12 x 12.
        assert_eq!(r.count(), 144);
        assert!(r.get(4, 4) && r.get(15, 15) && !r.get(16, 10));
    }
}
