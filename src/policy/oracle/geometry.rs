//! The oracle's geometry of one object in its aligned view: the mask's extent within a
//! pad-wide band ([`Band`]) and the scene's height map ([`HeightMap`]). World x/y, metres.

use nalgebra::{Point3, Vector2};

/// A mask's points for one closing direction u, binned by their coordinate across it (v) in
/// [`Band::BIN`] steps (a counting sort: no comparison sort of the mask, 36 times per object),
/// with the least and greatest coordinate along u of each bin and of each group of
/// [`Band::GROUP`] bins: the extent of the mask within any band across u costs the groups and
/// bins it spans and the points of the two bins at its ends, not a pass over the mask (113
/// centres x 36 directions per object).
pub(super) struct Band {
    /// Least coordinate across.
    origin: f32,
    /// Bin k holds points `starts[k]..starts[k + 1]`.
    starts: Vec<u32>,
    across: Vec<f32>,
    along: Vec<f32>,
    bounds: Vec<(f32, f32)>,
    groups: Vec<(f32, f32)>,
}

/// The mask's extent along u within a band: the least and greatest coordinate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Extent {
    pub lo: f32,
    pub hi: f32,
}

impl Band {
    /// A fifth of the aligned view's pixel: the points of the two end bins, looked at one by
    /// one, are a fifth of a row of the mask each.
    const BIN: f32 = 0.0001;
    const GROUP: usize = 16;

    fn bin_of(&self, a: f32) -> i64 {
        ((a - self.origin) / Self::BIN).floor() as i64
    }

    pub fn of(mask: &[Vector2<f32>], u: Vector2<f32>) -> Band {
        let v = Vector2::new(-u.y, u.x);
        // Each point's coordinate across, once: the origin, the bins and the placement use it.
        let coords: Vec<f32> = mask.iter().map(|p| p.dot(&v)).collect();
        let origin = coords.iter().copied().fold(f32::INFINITY, f32::min);
        let mut band = Band {
            origin,
            starts: vec![],
            across: vec![],
            along: vec![],
            bounds: vec![],
            groups: vec![],
        };
        if mask.is_empty() {
            return band;
        }
        let bins: Vec<usize> = coords.iter().map(|&a| band.bin_of(a).max(0) as usize).collect();
        let n = bins.iter().max().map_or(0, |&b| b + 1);
        let mut starts = vec![0u32; n + 1];
        for &b in &bins {
            starts[b + 1] += 1;
        }
        for k in 0..n {
            starts[k + 1] += starts[k];
        }
        let mut next = starts.clone();
        let (mut across, mut along) = (vec![0.0; mask.len()], vec![0.0; mask.len()]);
        let mut bounds = vec![(f32::INFINITY, f32::NEG_INFINITY); n];
        for ((p, &a), &b) in mask.iter().zip(&coords).zip(&bins) {
            let k = next[b] as usize;
            next[b] += 1;
            (across[k], along[k]) = (a, p.dot(&u));
            bounds[b] = (bounds[b].0.min(along[k]), bounds[b].1.max(along[k]));
        }
        band.groups = bounds
            .chunks(Self::GROUP)
            .map(|c| {
                c.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), b| {
                    (lo.min(b.0), hi.max(b.1))
                })
            })
            .collect();
        band.starts = starts;
        band.across = across;
        band.along = along;
        band.bounds = bounds;
        band
    }

    /// The extent along u of the points within `half` of `centre` across.
    pub fn extent(&self, centre: f32, half: f32) -> Option<Extent> {
        let (from, to) = (centre - half, centre + half);
        let n = self.bounds.len() as i64;
        let (b0, b1) = (self.bin_of(from), self.bin_of(to));
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        // The bins at the band's ends: their points one by one. Every point of a bin between
        // them lies inside the band (the bin of a coordinate is monotonic in it).
        for b in [b0, b1] {
            if b < 0 || b >= n || (b == b1 && b0 == b1) {
                continue;
            }
            let k = b as usize;
            for j in self.starts[k] as usize..self.starts[k + 1] as usize {
                if self.across[j] >= from && self.across[j] <= to {
                    (lo, hi) = (lo.min(self.along[j]), hi.max(self.along[j]));
                }
            }
        }
        // The bins between, whole groups where they can.
        let (mut k, end) = ((b0 + 1).max(0) as usize, b1.clamp(0, n) as usize);
        while k < end {
            let bound = if k % Self::GROUP == 0 && k + Self::GROUP <= end {
                k += Self::GROUP;
                self.groups[k / Self::GROUP - 1]
            } else {
                k += 1;
                self.bounds[k - 1]
            };
            (lo, hi) = (lo.min(bound.0), hi.max(bound.1));
        }
        lo.is_finite().then_some(Extent { lo, hi })
    }
}

/// Highest point seen in each cell of a world-aligned grid; `-inf` where nothing was seen.
pub(super) struct HeightMap {
    origin: Vector2<f32>,
    cell: f32,
    nx: usize,
    ny: usize,
    z: Vec<f32>,
    /// `runs[j - 1][k]`: the highest of the 2^j cells of k's row from k on (a sparse table per
    /// row), so the highest cell of any box costs two looks per row.
    runs: Vec<Vec<f32>>,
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
                runs: vec![],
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
        let mut runs: Vec<Vec<f32>> = vec![];
        let mut half = 1;
        while 2 * half <= nx {
            let prev = runs.last().unwrap_or(&z);
            let next: Vec<f32> = (0..nx * ny)
                .map(|k| {
                    if k % nx + half < nx {
                        prev[k].max(prev[k + half])
                    } else {
                        prev[k]
                    }
                })
                .collect();
            runs.push(next);
            half *= 2;
        }
        HeightMap {
            origin: lo,
            cell,
            nx,
            ny,
            z,
            runs,
        }
    }

    /// Highest cell holding a point of the box from `lo` to `hi`: at least what [`Self::max_in`]
    /// finds in any rectangle inside the box.
    pub fn max_in_box(&self, lo: Vector2<f32>, hi: Vector2<f32>) -> f32 {
        let cell_of = |x: f32, n: usize| -> Option<usize> { (x >= 0.0).then(|| (x as usize).min(n.saturating_sub(1))) };
        let (a, b) = ((lo - self.origin) / self.cell, (hi - self.origin) / self.cell);
        let (Some(i1), Some(j1)) = (cell_of(b.x, self.nx), cell_of(b.y, self.ny)) else {
            return f32::NEG_INFINITY;
        };
        let (i0, j0) = (cell_of(a.x, self.nx).unwrap_or(0), cell_of(a.y, self.ny).unwrap_or(0));
        if self.nx == 0 || i0 > i1 || j0 > j1 {
            return f32::NEG_INFINITY;
        }
        let len = i1 - i0 + 1;
        let j = len.ilog2() as usize;
        let level = if j == 0 { &self.z } else { &self.runs[j - 1] };
        let width = 1 << j;
        (j0..=j1)
            .map(|y| level[y * self.nx + i0].max(level[y * self.nx + i1 + 1 - width]))
            .fold(f32::NEG_INFINITY, f32::max)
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

#[cfg(test)]
mod height_tests {
    use super::*;

    #[test]
    fn a_box_bounds_every_rectangle_inside_it_and_no_more_than_its_cells() {
        // A rough surface of 3000 points over 20 x 12 cm.
        let points: Vec<Point3<f32>> = (0..3000)
            .map(|k| {
                let (x, y) = ((k % 60) as f32 * 0.0033, (k / 60) as f32 * 0.0024);
                Point3::new(x, y, ((k * 7919) % 101) as f32 * 0.001)
            })
            .collect();
        let map = HeightMap::of(&points, 0.002);
        for k in 0..200 {
            let lo = Vector2::new((k % 17) as f32 * 0.011 - 0.01, (k % 11) as f32 * 0.012 - 0.01);
            let hi = lo + Vector2::new(0.005 + (k % 5) as f32 * 0.013, 0.003 + (k % 7) as f32 * 0.009);
            // By hand: every cell the box's points fall in, and those of the box a cell wider.
            let top_in = |lo: Vector2<f32>, hi: Vector2<f32>| {
                let mut top = f32::NEG_INFINITY;
                let mut x = lo.x;
                while x <= hi.x {
                    let mut y = lo.y;
                    while y <= hi.y {
                        top = top.max(map.at(Vector2::new(x, y)));
                        y += 0.0005;
                    }
                    x += 0.0005;
                }
                top
            };
            let bound = map.max_in_box(lo, hi);
            let top = top_in(lo, hi);
            let wide = top_in(lo.add_scalar(-0.002), hi.add_scalar(0.002));
            assert!(bound >= top && bound <= wide, "box {k}: {top} <= {bound} <= {wide}");
            // A rectangle inside the box, turned.
            let centre = (lo + hi) / 2.0;
            let u = Vector2::new(0.8, 0.6);
            let half = (hi - lo).min() / 2.0 * 0.7;
            assert!(bound >= map.max_in(centre, u, [-half, half], half * 0.9), "box {k}");
        }
    }
}
