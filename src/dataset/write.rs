//! Jacquard's file layout, so the public GR-ConvNet and GG-CNN loaders read a dataset as they
//! read Jacquard: `DIR/<group>/<id>_RGB.png`, `_perfect_depth.tiff` (float32 metres),
//! `_stereo_depth.tiff` (float32 metres, the sensor model's), `_mask.png` (255 on the labelled
//! objects) and `_grasps.txt`, one positive rectangle per line: `x;y;theta;opening;jaw_size`;
//! beyond Jacquard, `_ignore.png` (255 on the visible objects no candidate was tried on: their
//! pixels are unknown, not ungraspable, and a trainer leaves them out of the loss).
//!
//! Conventions of `_grasps.txt`, as the public loader (`load_from_jacquard_file`) reads them:
//! x (column) and y (row) in pixel-index coordinates, the centre of pixel (0, 0) being (0, 0);
//! theta in degrees, the closing axis running along (cos theta, sin theta) with y pointing
//! down, i.e. clockwise as the image is seen, Jacquard's "horizontally mirrored" angle (the
//! loader negates it into GR-ConvNet's anticlockwise one); opening and jaw size in pixels.
//! Every file is written whole under a temporary name and renamed, `_grasps.txt` last, so an
//! image whose `_grasps.txt` exists is complete.

use super::views::Shot;
use crate::error::{Error, Result};
use crate::grasp::ImageGrasp;
use crate::output::write_atomic;
use std::path::Path;

/// The lines of `_grasps.txt` for `grasps` (image pixels, continuous coordinates).
pub fn grasp_lines(grasps: &[ImageGrasp]) -> String {
    grasps
        .iter()
        .map(|g| {
            format!(
                "{:.2};{:.2};{:.2};{:.2};{:.2}\n",
                g.x - 0.5,
                g.y - 0.5,
                g.theta.to_degrees(),
                g.w,
                g.h
            )
        })
        .collect()
}

/// Parses `_grasps.txt` back into rectangles (image pixels, continuous coordinates).
pub fn parse_grasps(file: &Path, text: &str) -> Result<Vec<ImageGrasp>> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, line)| {
            let v: Vec<f32> = line
                .split(';')
                .map(|f| f.trim().parse::<f32>())
                .collect::<std::result::Result<_, _>>()
                .map_err(|e| Error::Dataset {
                    file: file.to_path_buf(),
                    message: format!("line {}: `{line}`: {e}", i + 1),
                })?;
            if v.iter().any(|f| !f.is_finite()) {
                return Err(Error::Dataset {
                    file: file.to_path_buf(),
                    message: format!("line {}: `{line}`: not a finite number", i + 1),
                });
            }
            match v[..] {
                [x, y, theta, w, h] => Ok(ImageGrasp {
                    x: x + 0.5,
                    y: y + 0.5,
                    w,
                    h,
                    theta: theta.to_radians(),
                    quality: 1.0,
                }),
                _ => Err(Error::Dataset {
                    file: file.to_path_buf(),
                    message: format!("line {}: `{line}`: expected x;y;theta;opening;jaw_size", i + 1),
                }),
            }
        })
        .collect()
}

/// A float32 grey TIFF, uncompressed (every TIFF reader takes it).
fn tiff_f32(path: &Path, size: u32, data: &[f32]) -> Result<()> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    tiff::encoder::TiffEncoder::new(&mut bytes)
        .and_then(|mut e| e.write_image::<tiff::encoder::colortype::Gray32Float>(size, size, data))
        .map_err(|e| Error::Internal(format!("encoding {}: {e}", path.display())))?;
    write_atomic(path, bytes.get_ref())
}

/// Writes one image's six files into `folder` (which exists), `_grasps.txt` last.
pub fn write_image(folder: &Path, id: &str, shot: &Shot, labelled: &[u32], grasps: &[ImageGrasp]) -> Result<()> {
    write_pictures(folder, id, shot, labelled)?;
    write_atomic(&folder.join(format!("{id}_grasps.txt")), grasp_lines(grasps).as_bytes())
}

/// The files of an image besides `_grasps.txt`: what is made again from a kept label record.
pub const PICTURES: [&str; 5] = [
    "RGB.png",
    "perfect_depth.tiff",
    "stereo_depth.tiff",
    "mask.png",
    "ignore.png",
];

/// Writes the [`PICTURES`] of one image into `folder` (which exists).
pub fn write_pictures(folder: &Path, id: &str, shot: &Shot, labelled: &[u32]) -> Result<()> {
    let path = |k: usize| folder.join(format!("{id}_{}", PICTURES[k]));
    let s = shot.size;
    let rgb = image::RgbImage::from_raw(s, s, shot.rgb.iter().flatten().copied().collect())
        .ok_or_else(|| Error::Internal("dataset rgb buffer size".into()))?;
    crate::output::encode_png(&path(0), rgb)?;
    tiff_f32(&path(1), s, &shot.perfect_depth)?;
    tiff_f32(&path(2), s, &shot.stereo_depth)?;
    let mask: Vec<u8> = shot
        .ids
        .iter()
        .map(|id| if labelled.contains(id) { 255 } else { 0 })
        .collect();
    let mask =
        image::GrayImage::from_raw(s, s, mask).ok_or_else(|| Error::Internal("dataset mask buffer size".into()))?;
    crate::output::encode_png(&path(3), mask)?;
    let ignore: Vec<u8> = shot
        .ids
        .iter()
        .map(|&id| if id != 0 && !labelled.contains(&id) { 255 } else { 0 })
        .collect();
    let ignore =
        image::GrayImage::from_raw(s, s, ignore).ok_or_else(|| Error::Internal("dataset ignore buffer size".into()))?;
    crate::output::encode_png(&path(4), ignore)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grasp_lines_read_back_as_written() {
        let g = ImageGrasp {
            x: 100.5,
            y: 40.25,
            w: 31.0,
            h: 12.5,
            theta: 30f32.to_radians(),
            quality: 1.0,
        };
        let text = grasp_lines(&[g]);
        assert_eq!(text, "100.00;39.75;30.00;31.00;12.50\n");
        let back = parse_grasps(Path::new("g.txt"), &text).unwrap();
        assert_eq!(back.len(), 1);
        assert!((back[0].x - g.x).abs() < 1e-4 && (back[0].y - g.y).abs() < 1e-2);
        assert!((back[0].theta - g.theta).abs() < 1e-4);
    }

    #[test]
    fn a_bad_line_names_the_file_and_line() {
        let e = parse_grasps(Path::new("d/0_grasps.txt"), "1;2;3;4;5\n1;2;x;4;5\n").unwrap_err();
        let text = e.to_string();
        assert!(text.starts_with("d/0_grasps.txt: line 2"), "{text}");
        assert!(parse_grasps(Path::new("g"), "1;2;3;4\n").is_err());
    }
}
