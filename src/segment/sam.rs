//! `sam-onnx`: Segment Anything through ONNX Runtime, prompted with points.
//!
//! Two files, as SAM is usually deployed: the image encoder, run once per view (the embedding
//! is kept for the next prompt on the same image: PMSGP prompts every view twice, for M_f and
//! for CPS's M_s), and the prompt decoder with the signature of SAM's own ONNX export
//! (`scripts/export_onnx_model.py`): image_embeddings, point_coords, point_labels, mask_input,
//! has_mask_input, orig_im_size -> masks, iou_predictions, low_res_masks.
//!
//! The encoder takes what SAM's `SamPredictor.set_image` gives the image encoder: `1 x 3 x 1024 x
//! 1024`, the image resized so its longest side is 1024 (bilinear), normalised by SAM's pixel
//! mean and standard deviation and zero-padded at the bottom and right. Prompt points are scaled
//! into that resized frame and followed by SAM's padding point (0, 0) with label -1, as for a
//! prompt without a box; no previous mask is given. Of the masks returned the one with the
//! highest predicted IoU is taken, thresholded at logit 0.

use super::{Mask, Pixel, SegmentInput, Segmenter};
use crate::error::{Error, Result};
use crate::onnx::{output, Lent, Model};
use std::path::Path;

/// The encoder's input side.
pub const SIDE: u32 = 1024;
/// SAM's pixel normalisation (RGB, 0-255 scale).
pub const PIXEL_MEAN: [f32; 3] = [123.675, 116.28, 103.53];
pub const PIXEL_STD: [f32; 3] = [58.395, 57.12, 57.375];
const DECODER_INPUTS: [&str; 6] = [
    "image_embeddings",
    "point_coords",
    "point_labels",
    "mask_input",
    "has_mask_input",
    "orig_im_size",
];

pub struct SamOnnx {
    encoder: Lent,
    encoder_input: String,
    decoder: Lent,
    /// The last view's fingerprint and its embedding (shape, values).
    cached: Option<(u64, Vec<i64>, Vec<f32>)>,
}

impl std::fmt::Debug for SamOnnx {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SamOnnx")
            .field("encoder", &self.encoder.file)
            .field("decoder", &self.decoder.file)
            .finish()
    }
}

impl SamOnnx {
    /// Loads both files and checks their signatures.
    pub fn load(encoder: &Path, decoder: &Path) -> Result<Self> {
        let enc = Model::lend(encoder, "`sam_encoder=`")?;
        let encoder_input = enc.only_input(&[1, 3, SIDE as i64, SIDE as i64], "a SAM image encoder")?;
        if enc.outputs.is_empty() {
            return Err(Error::model(encoder, "has no output (expected image_embeddings)"));
        }
        let dec = Model::lend(decoder, "`sam_decoder=`")?;
        for name in DECODER_INPUTS {
            if !dec.inputs.iter().any(|p| p.name == name) {
                return Err(Error::model(
                    decoder,
                    format!(
                        "is not a SAM prompt decoder: it has no input `{name}` (SAM's ONNX export has {}; this one: {})",
                        DECODER_INPUTS.join(", "),
                        dec.input_list()
                    ),
                ));
            }
        }
        for name in ["masks", "iou_predictions"] {
            if !dec.outputs.iter().any(|p| p.name == name) {
                return Err(Error::model(
                    decoder,
                    format!("is not a SAM prompt decoder: it has no output `{name}`"),
                ));
            }
        }
        Ok(SamOnnx {
            encoder: enc,
            encoder_input,
            decoder: dec,
            cached: None,
        })
    }

    fn embedding(&mut self, image: &SegmentInput) -> Result<(Vec<i64>, Vec<f32>)> {
        let key = fingerprint(image);
        if let Some((k, shape, data)) = &self.cached {
            if *k == key {
                return Ok((shape.clone(), data.clone()));
            }
        }
        let s = SIDE as i64;
        let outputs = self.encoder.run(vec![(
            self.encoder_input.clone(),
            vec![1, 3, s, s],
            encoder_input(image),
        )])?;
        let (_, shape, data) = output(&outputs, "image_embeddings")
            .or(outputs.first())
            .cloned()
            .ok_or_else(|| Error::model(&self.encoder.file, "returned no output"))?;
        self.cached = Some((key, shape.clone(), data.clone()));
        Ok((shape, data))
    }
}

fn fingerprint(image: &SegmentInput) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    (image.width, image.height).hash(&mut h);
    image.rgb.hash(&mut h);
    h.finish()
}

/// The scale from image pixels to SAM's resized frame.
pub fn scale(width: u32, height: u32) -> f32 {
    SIDE as f32 / width.max(height).max(1) as f32
}

/// The encoder's input, `3 x 1024 x 1024`: resized (longest side 1024), normalised, padded.
pub fn encoder_input(image: &SegmentInput) -> Vec<f32> {
    let k = scale(image.width, image.height);
    let (w, h) = (
        ((image.width as f32 * k).round() as u32).clamp(1, SIDE),
        ((image.height as f32 * k).round() as u32).clamp(1, SIDE),
    );
    let raw: Vec<u8> = image.rgb.iter().flat_map(|p| p.iter().copied()).collect();
    let resized = image::RgbImage::from_raw(image.width, image.height, raw)
        .map(|img| image::imageops::resize(&img, w, h, image::imageops::FilterType::Triangle));
    let side = SIDE as usize;
    let mut out = vec![0.0f32; 3 * side * side];
    if let Some(img) = resized {
        for (x, y, p) in img.enumerate_pixels() {
            for c in 0..3 {
                out[c * side * side + y as usize * side + x as usize] = (p[c] as f32 - PIXEL_MEAN[c]) / PIXEL_STD[c];
            }
        }
    }
    out
}

impl Segmenter for SamOnnx {
    fn name(&self) -> &'static str {
        "sam-onnx"
    }

    fn model_files(&self) -> Vec<std::path::PathBuf> {
        vec![self.encoder.file.clone(), self.decoder.file.clone()]
    }

    fn segment(&mut self, image: &SegmentInput, prompts: &[Pixel]) -> Result<Mask> {
        let (w, h) = (image.width, image.height);
        if prompts.is_empty() {
            return Ok(Mask::from_fn(w, h, |_, _| false));
        }
        let (shape, embedding) = self.embedding(image)?;
        let k = scale(w, h);
        let n = prompts.len() as i64 + 1;
        let mut coords: Vec<f32> = prompts
            .iter()
            .flat_map(|&(x, y)| [(x as f32 + 0.5) * k, (y as f32 + 0.5) * k])
            .collect();
        coords.extend([0.0, 0.0]);
        let mut labels = vec![1.0f32; prompts.len()];
        labels.push(-1.0);
        let outputs = self.decoder.run(vec![
            ("image_embeddings".into(), shape, embedding),
            ("point_coords".into(), vec![1, n, 2], coords),
            ("point_labels".into(), vec![1, n], labels),
            ("mask_input".into(), vec![1, 1, 256, 256], vec![0.0; 256 * 256]),
            ("has_mask_input".into(), vec![1], vec![0.0]),
            ("orig_im_size".into(), vec![2], vec![h as f32, w as f32]),
        ])?;
        let file = &self.decoder.file;
        let (_, mshape, masks) = output(&outputs, "masks").ok_or_else(|| Error::model(file, "returned no `masks`"))?;
        let (_, _, iou) =
            output(&outputs, "iou_predictions").ok_or_else(|| Error::model(file, "returned no `iou_predictions`"))?;
        let cells = (w * h) as usize;
        if mshape.len() != 4 || mshape[2] != h as i64 || mshape[3] != w as i64 || masks.len() < cells {
            return Err(Error::model(
                file,
                format!("`masks` has shape {mshape:?}, expected [1, K, {h}, {w}]"),
            ));
        }
        let best = iou
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or(0, |(i, _)| i)
            .min(masks.len() / cells - 1);
        let logits = &masks[best * cells..(best + 1) * cells];
        Ok(Mask {
            width: w,
            height: h,
            data: logits.iter().map(|&v| v > 0.0).collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_encoder_input_is_resized_to_the_longest_side_normalised_and_zero_padded() {
        // 8 x 4, left half black, right half white: 1024 x 512 after resizing.
        let rgb: Vec<[u8; 3]> = (0..32).map(|k| if k % 8 < 4 { [0; 3] } else { [255; 3] }).collect();
        let depth = vec![0.5; 32];
        let img = SegmentInput {
            width: 8,
            height: 4,
            rgb: &rgb,
            depth: &depth,
            ids: None,
        };
        let t = encoder_input(&img);
        let side = SIDE as usize;
        let at = |c: usize, x: usize, y: usize| t[c * side * side + y * side + x];
        assert!((at(0, 10, 10) - (-PIXEL_MEAN[0] / PIXEL_STD[0])).abs() < 1e-4);
        assert!((at(2, 1000, 500) - ((255.0 - PIXEL_MEAN[2]) / PIXEL_STD[2])).abs() < 1e-4);
        assert_eq!(at(1, 500, 600), 0.0, "below the resized image is padding");
        assert!((scale(8, 4) - 128.0).abs() < 1e-6);
    }
}
