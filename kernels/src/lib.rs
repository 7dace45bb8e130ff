//! Hot numeric kernels of the `pmsgp` harness, on plain slices.
//!
//! These are the loops a reproduction runs per view and per pixel: the depth sensor's noise
//! ([`depth_noise`]), resampling a crop to a network's input ([`resample`]), smoothing a
//! detector's maps ([`filter`]), and a segmentation mask's edges and dilation ([`mask`]). They
//! live in their own crate for one reason: the dev profile compiles the harness at opt-level 1
//! (fast rebuilds) and dependencies at 3, and generic code (`image`'s resampling, `imageproc`'s
//! filters, `rand_distr`'s normal sampler) is compiled in the crate that instantiates it. Here it
//! is instantiated by non-generic functions of an optimised crate, so CI's dev build runs them
//! as fast as a release build does (ARCHITECTURE.md, "Reproduction and sweeps"). Rust does not
//! reassociate or contract floating-point arithmetic at any opt-level, so every result is the
//! same bit for bit in both profiles.

pub mod depth_noise;
pub mod filter;
pub mod mask;
pub mod resample;
