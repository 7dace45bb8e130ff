//! Debug images of a PMSGP plan, like the paper's Fig. 2 and Fig. 4: the aligned block with
//! M_f (yellow) and M_r (cyan) outlined and the CPS prompts (magenta) on the left; the detector's
//! candidates (grey), the survivors of MGA's mask test (orange) and depth test (green), and g*
//! (red) on the right. Both panels are V''' scaled by 2: the context square the masks and MGA
//! use, with the detector's 224 block outlined in white.

use crate::grasp::ImageGrasp;
use crate::segment::Mask;
use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_line_segment_mut};

/// What one plan saw and chose, in the pixels of its view (a square of side `size`).
#[derive(Debug, Clone, Default)]
pub struct PlanTrace {
    pub size: u32,
    pub rgb: Vec<[u8; 3]>,
    /// The detector's block within the view: corner x, y and side.
    pub block: Option<(u32, u32, u32)>,
    pub first: Option<Mask>,
    pub refined: Option<Mask>,
    pub prompts: Vec<(u32, u32)>,
    pub candidates: Vec<ImageGrasp>,
    pub mask_survivors: Vec<ImageGrasp>,
    pub depth_survivors: Vec<ImageGrasp>,
    pub chosen: Option<ImageGrasp>,
}

const SCALE: f32 = 2.0;

fn panel(trace: &PlanTrace) -> RgbImage {
    let n = trace.size;
    let base = RgbImage::from_fn(n, n, |x, y| {
        let c = trace.rgb.get((y * n + x) as usize).copied().unwrap_or([0; 3]);
        // Dimmed, so the overlay reads.
        Rgb([c[0] / 2 + 40, c[1] / 2 + 40, c[2] / 2 + 40])
    });
    image::imageops::resize(&base, n * 2, n * 2, image::imageops::FilterType::Nearest)
}

fn outline(img: &mut RgbImage, mask: &Mask, colour: Rgb<u8>) {
    for (x, y) in mask.edges() {
        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let (px, py) = (x * 2 + dx, y * 2 + dy);
            if px < img.width() && py < img.height() {
                img.put_pixel(px, py, colour);
            }
        }
    }
}

fn rectangle(img: &mut RgbImage, g: &ImageGrasp, colour: Rgb<u8>) {
    let (c, s) = (g.theta.cos(), g.theta.sin());
    let corner = |a: f32, b: f32| ((g.x + a * c - b * s) * SCALE, (g.y + a * s + b * c) * SCALE);
    let (hw, hh) = (g.w / 2.0, g.h / 2.0);
    let pts = [corner(-hw, -hh), corner(hw, -hh), corner(hw, hh), corner(-hw, hh)];
    for k in 0..4 {
        draw_line_segment_mut(img, pts[k], pts[(k + 1) % 4], colour);
    }
}

fn block_outline(img: &mut RgbImage, trace: &PlanTrace) {
    if let Some((x, y, n)) = trace.block {
        let (x0, y0, x1, y1) = (
            x as f32 * SCALE,
            y as f32 * SCALE,
            (x + n) as f32 * SCALE,
            (y + n) as f32 * SCALE,
        );
        let white = Rgb([255, 255, 255]);
        for (a, b) in [
            ((x0, y0), (x1, y0)),
            ((x1, y0), (x1, y1)),
            ((x1, y1), (x0, y1)),
            ((x0, y1), (x0, y0)),
        ] {
            draw_line_segment_mut(img, a, b, white);
        }
    }
}

/// The two panels side by side.
pub fn render(trace: &PlanTrace) -> RgbImage {
    let mut left = panel(trace);
    block_outline(&mut left, trace);
    if let Some(m) = &trace.first {
        outline(&mut left, m, Rgb([255, 220, 0]));
    }
    if let Some(m) = &trace.refined {
        outline(&mut left, m, Rgb([0, 230, 255]));
    }
    for &(x, y) in &trace.prompts {
        draw_filled_circle_mut(&mut left, ((x * 2) as i32, (y * 2) as i32), 4, Rgb([255, 0, 255]));
    }
    let mut right = panel(trace);
    block_outline(&mut right, trace);
    for g in &trace.candidates {
        rectangle(&mut right, g, Rgb([160, 160, 160]));
    }
    for g in &trace.mask_survivors {
        rectangle(&mut right, g, Rgb([255, 140, 0]));
    }
    for g in &trace.depth_survivors {
        rectangle(&mut right, g, Rgb([0, 220, 0]));
    }
    if let Some(g) = &trace.chosen {
        for d in [-1.0f32, 0.0, 1.0] {
            rectangle(
                &mut right,
                &ImageGrasp {
                    w: g.w + d,
                    h: g.h + d,
                    ..*g
                },
                Rgb([255, 0, 0]),
            );
        }
    }
    let (w, h) = (left.width(), left.height());
    let mut out = RgbImage::new(w * 2 + 8, h);
    image::imageops::replace(&mut out, &left, 0, 0);
    image::imageops::replace(&mut out, &right, (w + 8) as i64, 0);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chosen_grasp_is_drawn_in_red_on_the_right_panel() {
        let n = 32;
        let trace = PlanTrace {
            size: n,
            rgb: vec![[0; 3]; (n * n) as usize],
            first: Some(Mask::from_fn(n, n, |x, y| {
                (10..20).contains(&x) && (10..20).contains(&y)
            })),
            chosen: Some(ImageGrasp {
                x: 16.0,
                y: 16.0,
                w: 20.0,
                h: 8.0,
                theta: 0.0,
                quality: 1.0,
            }),
            ..PlanTrace::default()
        };
        let img = render(&trace);
        assert_eq!((img.width(), img.height()), (2 * 64 + 8, 64));
        // The rectangle's top side on the right panel, at y = (16 - 4) * 2 = 24.
        let right = 64 + 8;
        assert_eq!(img.get_pixel(right + 32, 24), &Rgb([255, 0, 0]));
        // M_f's outline on the left.
        assert_eq!(img.get_pixel(20, 20), &Rgb([255, 220, 0]));
    }
}
