//! A binary mask's Sobel edges and its square dilation, through `imageproc` on a 0/255 image.

use image::{GrayImage, Luma};

fn gray(mask: &[bool], width: u32, height: u32) -> GrayImage {
    GrayImage::from_fn(width, height, |x, y| {
        Luma([if mask[(y * width + x) as usize] { 255 } else { 0 }])
    })
}

/// Per pixel of a `width x height` mask (row-major), whether the Sobel gradient of its 0/255
/// image is not zero there (edges replicated at the border).
pub fn sobel_nonzero(mask: &[bool], width: u32, height: u32) -> Vec<bool> {
    let grad = imageproc::gradients::sobel_gradients(&gray(mask, width, height));
    grad.pixels().map(|p| p.0[0] > 0).collect()
}

/// The mask grown by `k` pixels in all 8 directions (a (2k+1)-square dilation).
pub fn dilate(mask: &[bool], width: u32, height: u32, k: u8) -> Vec<bool> {
    let grown = imageproc::morphology::dilate(&gray(mask, width, height), imageproc::distance_transform::Norm::LInf, k);
    grown.pixels().map(|p| p.0[0] > 0).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_has_its_border_as_edges_and_grows_by_k() {
        let (w, h) = (9u32, 7u32);
        let inside = |x: u32, y: u32| (3..6).contains(&x) && (2..5).contains(&y);
        let m: Vec<bool> = (0..w * h).map(|k| inside(k % w, k / w)).collect();
        let e = sobel_nonzero(&m, w, h);
        // The 3x3 square's centre is its only pixel without a gradient.
        let edge_in_mask: Vec<u32> = (0..w * h).filter(|&k| m[k as usize] && e[k as usize]).collect();
        assert_eq!(edge_in_mask.len(), 8);
        assert!(!e[(3 * w + 4) as usize]);
        let d = dilate(&m, w, h, 1);
        assert_eq!(d.iter().filter(|&&b| b).count(), 25);
        assert!(d[(w + 2) as usize] && !d[(w + 1) as usize]);
    }
}
