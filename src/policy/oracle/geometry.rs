//! The oracle's geometry of one object in its aligned view: the mask's extent within a
//! pad-wide band ([`Band`]) and the scene's height map ([`HeightMap`]). World x/y, metres.

use nalgebra::{Point3, Vector2};

/// A mask's points for one closing direction u, sorted by their coordinate across it (v), with
/// the least and greatest coordinate along u of each block of [`Band::BLOCK`] of them: the
/// extent of the mask within any band across u costs a binary search and a few blocks, not a
/// pass over the mask (113 centres x 36 directions per object).
pub(super) struct Band {
    across: Vec<f32>,
    along: Vec<f32>,
    blocks: Vec<(f32, f32)>,
}

/// The mask's extent along u within a band: the least and greatest coordinate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Extent {
    pub lo: f32,
    pub hi: f32,
}

impl Band {
    const BLOCK: usize = 32;

    pub fn of(mask: &[Vector2<f32>], u: Vector2<f32>) -> Band {
        let v = Vector2::new(-u.y, u.x);
        let mut points: Vec<(f32, f32)> = mask.iter().map(|p| (p.dot(&v), p.dot(&u))).collect();
        // Unstable: the order among equal coordinates across changes no extent, and pdqsort
        // is 2-3x faster here than the stable merge sort (36 sorts of every mask).
        points.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let (across, along): (Vec<f32>, Vec<f32>) = points.into_iter().unzip();
        let blocks = along
            .chunks(Self::BLOCK)
            .map(|c| {
                c.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &x| {
                    (lo.min(x), hi.max(x))
                })
            })
            .collect();
        Band { across, along, blocks }
    }

    /// The extent along u of the points within `half` of `centre` across.
    pub fn extent(&self, centre: f32, half: f32) -> Option<Extent> {
        let start = self.across.partition_point(|&a| a < centre - half);
        let end = self.across.partition_point(|&a| a <= centre + half);
        if start >= end {
            return None;
        }
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        let mut k = start;
        while k < end {
            if k % Self::BLOCK == 0 && k + Self::BLOCK <= end {
                let (a, b) = self.blocks[k / Self::BLOCK];
                (lo, hi) = (lo.min(a), hi.max(b));
                k += Self::BLOCK;
            } else {
                (lo, hi) = (lo.min(self.along[k]), hi.max(self.along[k]));
                k += 1;
            }
        }
        Some(Extent { lo, hi })
    }
}

/// Highest point seen in each cell of a world-aligned grid; `-inf` where nothing was seen.
pub(super) struct HeightMap {
    origin: Vector2<f32>,
    cell: f32,
    nx: usize,
    ny: usize,
    z: Vec<f32>,
}

impl HeightMap {
    pub fn of(points: &[Point3<f32>], cell: f32) -> HeightMap {
        let (mut lo, mut hi) = (Vector2::repeat(f32::INFINITY), Vector2::repeat(f32::NEG_INFINITY));
        for p in points {
            lo = lo.inf(&p.xy().coords);
            hi = hi.sup(&p.xy().coords);
        }
        if !lo.x.is_finite() {
            return HeightMap {
                origin: Vector2::zeros(),
                cell,
                nx: 0,
                ny: 0,
                z: vec![],
            };
        }
        let nx = ((hi.x - lo.x) / cell) as usize + 1;
        let ny = ((hi.y - lo.y) / cell) as usize + 1;
        let mut z = vec![f32::NEG_INFINITY; nx * ny];
        for p in points {
            let i = ((p.x - lo.x) / cell) as usize;
            let j = ((p.y - lo.y) / cell) as usize;
            let k = j.min(ny - 1) * nx + i.min(nx - 1);
            z[k] = z[k].max(p.z);
        }
        HeightMap {
            origin: lo,
            cell,
            nx,
            ny,
            z,
        }
    }

    fn at(&self, p: Vector2<f32>) -> f32 {
        let q = (p - self.origin) / self.cell;
        if q.x < 0.0 || q.y < 0.0 || q.x as usize >= self.nx || q.y as usize >= self.ny {
            return f32::NEG_INFINITY;
        }
        self.z[q.y as usize * self.nx + q.x as usize]
    }

    /// Highest point in the rectangle `a0..a1` along `u`, `-b..b` across it, around `centre`.
    pub fn max_in(&self, centre: Vector2<f32>, u: Vector2<f32>, a: [f32; 2], b: f32) -> f32 {
        let v = Vector2::new(-u.y, u.x);
        let step = self.cell * 0.75;
        let mut top = f32::NEG_INFINITY;
        let mut s = a[0];
        while s <= a[1] + 1e-6 {
            let mut t = -b;
            while t <= b + 1e-6 {
                top = top.max(self.at(centre + u * s + v * t));
                t += step;
            }
            s += step;
        }
        top
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_band_gives_the_extent_a_pass_over_the_mask_gives() {
        // 500 points of a ring-and-bar shape, every direction and band position tried.
        let mask: Vec<Vector2<f32>> = (0..500)
            .map(|k| {
                let a = k as f32 * 0.137;
                let r = 0.02 + 0.01 * (k % 7) as f32 / 7.0;
                Vector2::new(r * a.cos() + 0.003 * (k % 3) as f32, 0.6 * r * a.sin())
            })
            .collect();
        for s in 0..36 {
            let yaw = (s as f32 * 5.0).to_radians();
            let u = Vector2::new(yaw.cos(), yaw.sin());
            let v = Vector2::new(-u.y, u.x);
            let band = Band::of(&mask, u);
            for c in -40..=40 {
                let centre = c as f32 * 0.001;
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                for p in &mask {
                    if (p.dot(&v) - centre).abs() <= 0.015 {
                        lo = lo.min(p.dot(&u));
                        hi = hi.max(p.dot(&u));
                    }
                }
                let expected = lo.is_finite().then_some(Extent { lo, hi });
                assert_eq!(band.extent(centre, 0.015), expected, "direction {s}, band at {centre}");
            }
        }
    }
}
