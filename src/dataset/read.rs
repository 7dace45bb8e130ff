//! Reading a dataset back: its manifest and an image's files, as a detector is given them.

use super::write::parse_grasps;
use crate::error::{Error, Result};
use crate::grasp::ImageGrasp;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The columns of `manifest.csv`, in order.
pub const MANIFEST_HEADER: &str = "id,group,scene,seed,objects,view,split,candidates,positives,size,setting,labelled,faults,camera_height,camera_yaw_deg,fx,object_pixels,labelled_pixels";

/// One row of `manifest.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestRow {
    pub id: String,
    pub group: String,
    pub scene: String,
    pub seed: u64,
    pub objects: u32,
    pub view: String,
    pub split: String,
    pub candidates: u32,
    pub positives: u32,
    pub size: u32,
    pub setting: String,
    /// Objects candidates were tried on (`;`-separated ids).
    pub labelled: String,
    pub faults: u32,
    pub camera_height: f32,
    pub camera_yaw_deg: f32,
    /// Focal length in image pixels.
    pub fx: f32,
    /// Pixels showing an object, and those showing a labelled one (absent from datasets made
    /// before labels covered their images: 0).
    #[serde(default)]
    pub object_pixels: u32,
    #[serde(default)]
    pub labelled_pixels: u32,
}

impl ManifestRow {
    /// The image's files share this prefix.
    pub fn prefix(&self, dir: &Path) -> PathBuf {
        dir.join(&self.group).join(&self.id)
    }
}

/// Which depth image a detector is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DepthSource {
    /// The sensor model's, what a policy sees in a trial (the default).
    Stereo,
    Perfect,
}

/// One image as a detector is given it, with its ground truth.
#[derive(Debug, Clone)]
pub struct Sample {
    pub row: ManifestRow,
    pub size: u32,
    pub rgb: Vec<[u8; 3]>,
    pub depth: Vec<f32>,
    pub grasps: Vec<ImageGrasp>,
}

/// The rows of `DIR/manifest.csv`; an error names the file and the row.
pub fn manifest(dir: &Path) -> Result<Vec<ManifestRow>> {
    let file = dir.join("manifest.csv");
    let bad = |message: String| Error::Dataset {
        file: file.clone(),
        message,
    };
    if !file.exists() {
        return Err(bad("not found: is this a `pmsgp dataset` folder?".into()));
    }
    let mut reader = csv::Reader::from_path(&file).map_err(|e| bad(e.to_string()))?;
    reader
        .deserialize::<ManifestRow>()
        .enumerate()
        .map(|(k, r)| r.map_err(|e| bad(format!("row {}: {e}", k + 1))))
        .collect()
}

/// Loads one image's colour, depth and rectangles.
pub fn load(dir: &Path, row: &ManifestRow, depth: DepthSource) -> Result<Sample> {
    let prefix = row.prefix(dir);
    let path = |suffix: &str| PathBuf::from(format!("{}{suffix}", prefix.display()));
    let rgb_file = path("_RGB.png");
    let rgb = image::open(&rgb_file)
        .map_err(|e| Error::Dataset {
            file: rgb_file.clone(),
            message: e.to_string(),
        })?
        .to_rgb8();
    let size = rgb.width();
    if rgb.height() != size || size != row.size {
        return Err(Error::Dataset {
            file: rgb_file,
            message: format!(
                "{} x {} pixels, the manifest says {} square",
                rgb.width(),
                rgb.height(),
                row.size
            ),
        });
    }
    let depth_file = path(match depth {
        DepthSource::Stereo => "_stereo_depth.tiff",
        DepthSource::Perfect => "_perfect_depth.tiff",
    });
    let depth = read_tiff_f32(&depth_file, size)?;
    // Scoring needs no mask, but an image without one is not whole: a dataset that lost files
    // is refused here as the trainer refuses it, rather than scored as if it were complete.
    let mask_file = path("_mask.png");
    if !mask_file.is_file() {
        return Err(Error::Dataset {
            file: mask_file,
            message: format!("missing (image {} of the manifest)", row.id),
        });
    }
    let grasps_file = path("_grasps.txt");
    let text = std::fs::read_to_string(&grasps_file).map_err(|e| Error::io(&grasps_file, e))?;
    Ok(Sample {
        row: row.clone(),
        size,
        rgb: rgb.pixels().map(|p| p.0).collect(),
        depth,
        grasps: parse_grasps(&grasps_file, &text)?,
    })
}

/// A float32 grey TIFF of `size x size` pixels.
pub fn read_tiff_f32(file: &Path, size: u32) -> Result<Vec<f32>> {
    let bad = |message: String| Error::Dataset {
        file: file.to_path_buf(),
        message,
    };
    let bytes = std::fs::read(file).map_err(|e| Error::io(file, e))?;
    let mut decoder = tiff::decoder::Decoder::new(std::io::Cursor::new(bytes)).map_err(|e| bad(e.to_string()))?;
    let (w, h) = decoder.dimensions().map_err(|e| bad(e.to_string()))?;
    if (w, h) != (size, size) {
        return Err(bad(format!("{w} x {h} pixels, expected {size} x {size}")));
    }
    match decoder.read_image().map_err(|e| bad(e.to_string()))? {
        tiff::decoder::DecodingResult::F32(v) if v.len() == (size * size) as usize => Ok(v),
        _ => Err(bad("not a one-channel float32 image".into())),
    }
}
