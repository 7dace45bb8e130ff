//! `rgbd-grow`: classical point-prompted segmentation, needing no weights. From each prompt it
//! grows a 4-connected region over pixels whose colour is close to the prompt pixel's and whose
//! depth continues smoothly from the neighbour that reached them; the mask is the union over
//! prompts. On a busy print a single prompt covers only the patch of colour it landed on and
//! leaves holes where the print changes: the failure the paper describes for SAM, which CPS's
//! extra contour prompts and depth mask repair.

use super::mask::Mask;
use super::{Pixel, SegmentInput, Segmenter};
use crate::error::Result;
use serde::Serialize;
use std::collections::VecDeque;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RgbdGrow {
    /// Largest Euclidean RGB distance (0-441) from the prompt pixel's colour. Default 40.
    pub colour_tolerance: f32,
    /// Largest depth step between 4-neighbours, metres. Default 0.004: a smooth surface seen
    /// at 0.3 m changes by well under 1 mm per pixel; an object's border with what lies under
    /// it is a step of centimetres.
    pub depth_step: f32,
}

impl Default for RgbdGrow {
    fn default() -> Self {
        RgbdGrow {
            colour_tolerance: 40.0,
            depth_step: 0.004,
        }
    }
}

fn colour_distance(a: [u8; 3], b: [u8; 3]) -> f32 {
    let d = |i: usize| a[i] as f32 - b[i] as f32;
    (d(0) * d(0) + d(1) * d(1) + d(2) * d(2)).sqrt()
}

impl RgbdGrow {
    fn grow(&self, image: &SegmentInput, seed: Pixel, mask: &mut Mask) {
        let (w, h) = (image.width, image.height);
        if seed.0 >= w || seed.1 >= h {
            return;
        }
        let at = |x: u32, y: u32| (y * w + x) as usize;
        let k0 = at(seed.0, seed.1);
        if image.depth[k0] <= 0.0 {
            return;
        }
        let c0 = image.rgb[k0];
        let mut seen = vec![false; image.depth.len()];
        seen[k0] = true;
        mask.data[k0] = true;
        let mut queue = VecDeque::from([seed]);
        while let Some((x, y)) = queue.pop_front() {
            let d = image.depth[at(x, y)];
            for (nx, ny) in [(x.wrapping_sub(1), y), (x + 1, y), (x, y.wrapping_sub(1)), (x, y + 1)] {
                if nx >= w || ny >= h {
                    continue;
                }
                let k = at(nx, ny);
                if seen[k] {
                    continue;
                }
                let dn = image.depth[k];
                if dn > 0.0
                    && (dn - d).abs() <= self.depth_step
                    && colour_distance(image.rgb[k], c0) <= self.colour_tolerance
                {
                    seen[k] = true;
                    mask.data[k] = true;
                    queue.push_back((nx, ny));
                }
            }
        }
    }
}

impl Segmenter for RgbdGrow {
    fn name(&self) -> &'static str {
        "rgbd-grow"
    }

    fn segment(&mut self, image: &SegmentInput, prompts: &[Pixel]) -> Result<Mask> {
        let mut mask = Mask::empty(image.width, image.height);
        for &p in prompts {
            self.grow(image, p, &mut mask);
        }
        Ok(mask)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 30 x 20 view: table at 0.40 m, grey; an object top at 0.30 m over x in 5..25, y in
    /// 5..15, printed in vertical stripes of red and blue 5 px wide; a green neighbour at the
    /// same height touching it on the right (x 25..29).
    fn scene() -> (Vec<[u8; 3]>, Vec<f32>) {
        let (mut rgb, mut depth) = (vec![[128, 128, 128]; 600], vec![0.40; 600]);
        for y in 5..15 {
            for x in 5..29 {
                let k = y * 30 + x;
                depth[k] = 0.30;
                rgb[k] = if x >= 25 {
                    [0, 200, 0]
                } else if (x / 5) % 2 == 1 {
                    [200, 0, 0]
                } else {
                    [0, 0, 200]
                };
            }
        }
        (rgb, depth)
    }

    fn input<'a>(rgb: &'a [[u8; 3]], depth: &'a [f32]) -> SegmentInput<'a> {
        SegmentInput {
            width: 30,
            height: 20,
            rgb,
            depth,
            ids: None,
        }
    }

    #[test]
    fn one_prompt_on_a_busy_print_gives_a_partial_mask_and_more_prompts_complete_it() {
        let (rgb, depth) = scene();
        let img = input(&rgb, &depth);
        let mut seg = RgbdGrow::default();
        let one = seg.segment(&img, &[(7, 10)]).unwrap();
        // Only the stripe it landed on (x 5..10).
        assert_eq!(one.count(), 50);
        let all = seg.segment(&img, &[(7, 10), (12, 10), (17, 10), (22, 10)]).unwrap();
        assert_eq!(all.count(), 200);
        // Never into the green neighbour or down onto the table.
        assert!(!all.get(25, 10) && !all.get(7, 4));
    }

    #[test]
    fn a_depth_step_stops_the_growth_even_in_the_same_colour() {
        let (mut rgb, mut depth) = scene();
        // Paint the table the blue of the print: the 10 cm step must still stop the mask.
        for k in 0..600 {
            if depth[k] > 0.35 {
                rgb[k] = [0, 0, 200];
            }
        }
        depth[0] = 0.0;
        let m = RgbdGrow::default().segment(&input(&rgb, &depth), &[(7, 10)]).unwrap();
        assert_eq!(m.count(), 50);
    }
}
