//! Segmentation: binary masks of the object under a prompt, and the paper's Contour Prompt
//! Sampling (CPS) that refines a first mask. The segmenter registry (oracle, rgbd-grow,
//! sam-onnx) builds on these.

pub mod cps;
pub mod mask;

pub use mask::Mask;
