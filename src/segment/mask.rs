//! Binary masks over an image (or a region of one) and the operations CPS needs: Sobel edges,
//! depth region growing, 3x3 dilation, union.

use std::collections::VecDeque;

/// A binary mask, row-major, `width x height`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mask {
    pub width: u32,
    pub height: u32,
    pub data: Vec<bool>,
}

impl Mask {
    pub fn empty(width: u32, height: u32) -> Mask {
        Mask {
            width,
            height,
            data: vec![false; (width * height) as usize],
        }
    }

    /// The mask where `inside(x, y)` holds.
    pub fn from_fn(width: u32, height: u32, inside: impl Fn(u32, u32) -> bool) -> Mask {
        let data = (0..height)
            .flat_map(|y| (0..width).map(move |x| (x, y)))
            .map(|(x, y)| inside(x, y))
            .collect();
        Mask { width, height, data }
    }

    /// Whether pixel (x, y) is in the mask; false off the image, however far.
    pub fn get(&self, x: i64, y: i64) -> bool {
        // Compared as i64: `x as u32` would wrap a coordinate of 2^32 or more back onto the image.
        x >= 0
            && y >= 0
            && x < i64::from(self.width)
            && y < i64::from(self.height)
            && self.data[(y as u32 * self.width + x as u32) as usize]
    }

    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&b| b).count()
    }

    /// Coordinates of the pixels in the mask.
    pub fn pixels(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        let w = self.width;
        self.data
            .iter()
            .enumerate()
            .filter(|(_, &b)| b)
            .map(move |(k, _)| (k as u32 % w, k as u32 / w))
    }

    pub fn union(&self, other: &Mask) -> Mask {
        assert_eq!(
            (self.width, self.height),
            (other.width, other.height),
            "masks of one image"
        );
        Mask {
            width: self.width,
            height: self.height,
            data: self.data.iter().zip(&other.data).map(|(a, b)| *a || *b).collect(),
        }
    }

    /// The mask's Sobel edges: pixels of the mask where the Sobel gradient of the 0/1 image is
    /// not zero. Taking only pixels inside the mask (the gradient is non-zero on both sides of
    /// the boundary) keeps CPS's prompt points on the object.
    pub fn edges(&self) -> Vec<(u32, u32)> {
        let edge = pmsgp_kernels::mask::sobel_nonzero(&self.data, self.width, self.height);
        self.pixels()
            .filter(|&(x, y)| edge[(y * self.width + x) as usize])
            .collect()
    }

    /// The mask grown by one pixel in all 8 directions (3x3 dilation).
    pub fn dilate3(&self) -> Mask {
        self.dilate(1)
    }

    /// The mask grown by `k` pixels in all 8 directions (a (2k+1)-square dilation: `k` 3x3
    /// dilations in one pass).
    pub fn dilate(&self, k: u8) -> Mask {
        Mask {
            width: self.width,
            height: self.height,
            data: pmsgp_kernels::mask::dilate(&self.data, self.width, self.height, k),
        }
    }
}

/// Region growing over depth: the 4-connected pixels reachable from `seed` whose depth is
/// within `tolerance` (metres) of the seed's depth. Holes (depth 0) never join. Empty when the
/// seed itself has no depth.
pub fn grow_depth(depth: &[f32], width: u32, seed: (u32, u32), tolerance: f32) -> Mask {
    let height = depth.len() as u32 / width.max(1);
    let mut mask = Mask::empty(width, height);
    let at = |x: u32, y: u32| (y * width + x) as usize;
    if seed.0 >= width || seed.1 >= height {
        return mask;
    }
    let d0 = depth[at(seed.0, seed.1)];
    if d0 <= 0.0 {
        return mask;
    }
    let mut queue = VecDeque::from([seed]);
    mask.data[at(seed.0, seed.1)] = true;
    while let Some((x, y)) = queue.pop_front() {
        let around = [(x.wrapping_sub(1), y), (x + 1, y), (x, y.wrapping_sub(1)), (x, y + 1)];
        for (nx, ny) in around {
            if nx >= width || ny >= height || mask.data[at(nx, ny)] {
                continue;
            }
            let d = depth[at(nx, ny)];
            if d > 0.0 && (d - d0).abs() <= tolerance {
                mask.data[at(nx, ny)] = true;
                queue.push_back((nx, ny));
            }
        }
    }
    mask
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_k_pixel_dilation_is_k_three_by_three_dilations() {
        let m = Mask::from_fn(40, 30, |x, y| {
            (x * 7 + y * 3) % 23 == 0 || (12..15).contains(&x) && y == 9
        });
        let stepped = (0..4).fold(m.clone(), |d, _| d.dilate3());
        assert_eq!(m.dilate(4).data, stepped.data);
        assert_ne!(m.dilate(3).data, stepped.data);
    }

    fn square(w: u32, x0: u32, x1: u32) -> Mask {
        Mask::from_fn(w, w, |x, y| (x0..x1).contains(&x) && (x0..x1).contains(&y))
    }

    #[test]
    fn the_edges_of_a_square_are_its_border_pixels() {
        let m = square(12, 3, 9);
        let mut e = m.edges();
        e.sort();
        let mut border: Vec<(u32, u32)> = m
            .pixels()
            .filter(|&(x, y)| x == 3 || x == 8 || y == 3 || y == 8)
            .collect();
        border.sort();
        assert_eq!(e, border);
    }

    #[test]
    fn dilation_grows_a_pixel_into_a_3x3_block() {
        let m = Mask::from_fn(7, 7, |x, y| x == 3 && y == 3);
        let d = m.dilate3();
        assert_eq!(d.count(), 9);
        assert!(d.get(2, 2) && d.get(4, 4) && !d.get(1, 3));
    }

    /// A 10 x 6 depth image: a box top at 0.30 m for x < 5, then a step down of 1 cm and a
    /// slope of `slope` metres per pixel.
    fn step_and_slope(slope: f32) -> Vec<f32> {
        (0..60)
            .map(|k| {
                let x = k % 10;
                if x < 5 {
                    0.30
                } else {
                    0.31 + slope * (x - 5) as f32
                }
            })
            .collect()
    }

    #[test]
    fn depth_growing_stops_at_steps_larger_than_the_tolerance() {
        let depth = step_and_slope(0.0015);
        let m = grow_depth(&depth, 10, (1, 1), 0.008);
        assert_eq!(m.count(), 30);
        assert!(m.get(4, 5) && !m.get(5, 0));
        // Beyond the step the gentle slope stays within 8 mm of the seed to the image's end.
        assert_eq!(grow_depth(&depth, 10, (5, 0), 0.008).count(), 30);
        // A steeper one leaves the tolerance after 3 pixels: x = 5, 6, 7.
        let steep = step_and_slope(0.003);
        assert_eq!(grow_depth(&steep, 10, (5, 0), 0.008).count(), 18);
        // No depth at the seed: nothing.
        let mut holes = depth.clone();
        holes[0] = 0.0;
        assert_eq!(grow_depth(&holes, 10, (0, 0), 0.008).count(), 0);
    }

    #[test]
    fn pixels_far_off_the_image_are_not_in_it() {
        let m = Mask::from_fn(4, 4, |_, _| true);
        assert!(m.get(3, 3));
        for (x, y) in [(4, 0), (0, 4), (-1, 0), (1 << 32, 0), (0, (1 << 32) + 1), (i64::MAX, 0)] {
            assert!(!m.get(x, y), "({x}, {y})");
        }
    }

    #[test]
    fn union_keeps_both() {
        let a = square(10, 0, 3);
        let b = square(10, 5, 8);
        assert_eq!(a.union(&b).count(), 18);
    }
}
