//! The depth sensor's noise model on a rendered depth image: occlusion-edge dropouts, axial
//! Gaussian noise growing with z^2, quantisation (the model and its sources: the harness's
//! `camera::sensor`, which maps its `SensorSpec` to [`DepthNoise`]).

use rand::Rng as _;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The model's parameters, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthNoise {
    /// A neighbour nearer by more than this makes a pixel the far side of an occlusion edge.
    pub edge_step: f32,
    /// The probability that a far-side pixel reads 0.
    pub edge_dropout: f32,
    /// Standard deviation of the axial noise at 0.4 m.
    pub noise_at_400mm: f32,
    /// The depth step readings are rounded to (0: none).
    pub quantisation: f32,
}

/// Applies noise, dropouts and quantisation to `depth` (row-major, `width` wide; 0 = no
/// reading) in place, drawing from `rng` (the view's own generator).
///
/// Two passes, because the generator is sequential and the rest is not: first every valid
/// pixel's two draws in pixel order (so one pixel's draws never depend on its neighbours'
/// geometry), then each pixel from its exact depth, its four neighbours' and its draws, a
/// branch-free loop the compiler vectorises. The result is the one-pass model's bit for bit
/// (`tests::two_passes_are_the_one_pass_model_bit_for_bit`).
pub fn apply(spec: &DepthNoise, depth: &mut [f32], width: usize, rng: &mut ChaCha8Rng) {
    if width == 0 || depth.is_empty() {
        return;
    }
    let mut drop_draw = vec![0.0f32; depth.len()];
    let mut noise = vec![0.0f32; depth.len()];
    for ((&d, u), n) in depth.iter().zip(drop_draw.iter_mut()).zip(noise.iter_mut()) {
        // Every pixel but a hole (d <= 0) draws, NaN included, as the one-pass model did.
        if d > 0.0 || d.is_nan() {
            *u = rng.random();
            *n = StandardNormal.sample(rng);
        }
    }
    // Dropouts are decided on the exact depth (`depth` is read only until the copy back), so
    // noise cannot create edges. `noise` becomes the output row by row.
    let exact: &[f32] = depth;
    let none = vec![0.0f32; width];
    for (j, (out, draws)) in noise.chunks_mut(width).zip(drop_draw.chunks(width)).enumerate() {
        let row = &exact[j * width..j * width + out.len()];
        // A missing neighbour (outside the image) reads 0, which is never "nearer".
        let up = if j > 0 {
            &exact[(j - 1) * width..j * width]
        } else {
            &none[..]
        };
        let down = exact.get((j + 1) * width..(j + 2) * width).unwrap_or(&none[..]);
        sensor_row(spec, row, up, down, draws, out);
    }
    depth.copy_from_slice(&noise);
}

/// One row of [`apply`]'s second pass: `noise` holds each pixel's normal draw on entry and
/// its reading on return.
fn sensor_row(spec: &DepthNoise, row: &[f32], up: &[f32], down: &[f32], drop_draw: &[f32], noise: &mut [f32]) {
    let w = row.len();
    let (step, dropout, q, at_400) = (
        spec.edge_step,
        spec.edge_dropout,
        spec.quantisation,
        spec.noise_at_400mm,
    );
    let reading = |d: f32, far_side_of_edge: bool, u: f32, n: f32| -> f32 {
        let s = d / 0.4;
        let sigma = at_400 * (s * s);
        let z = d + sigma * n;
        let z = if q > 0.0 { round_half_away(z / q) * q } else { z };
        let z = if far_side_of_edge & (u < dropout) {
            0.0
        } else {
            z.max(0.0)
        };
        if d <= 0.0 {
            d
        } else {
            z
        }
    };
    let nearer = |d: f32, n: f32| (n > 0.0) & (d - n > step);
    // The first and last pixels (every pixel of a row under 3 wide), whose missing side
    // neighbour reads 0; then the interior.
    let edge = |i: usize| {
        let d = row[i];
        let left = if i > 0 { row[i - 1] } else { 0.0 };
        let right = if i + 1 < w { row[i + 1] } else { 0.0 };
        nearer(d, down[i]) | nearer(d, up[i]) | nearer(d, right) | nearer(d, left)
    };
    let ends: &[usize] = if w < 3 { &[0, 1][..w] } else { &[0, w - 1] };
    for &i in ends {
        noise[i] = reading(row[i], edge(i), drop_draw[i], noise[i]);
    }
    if w < 3 {
        return;
    }
    // The interior, as zipped slices so the loop carries no bounds checks.
    let inner = noise[1..w - 1].iter_mut().zip(&drop_draw[1..w - 1]);
    let around = row.windows(3).zip(&up[1..w - 1]).zip(&down[1..w - 1]);
    for ((out, &u), ((lcr, &a), &b)) in inner.zip(around) {
        let d = lcr[1];
        let far = nearer(d, b) | nearer(d, a) | nearer(d, lcr[2]) | nearer(d, lcr[0]);
        *out = reading(d, far, u, *out);
    }
}

/// `x.round()` (half away from zero), bit for bit, without the libm call: baseline x86-64 has
/// no rounding instruction (SSE4.1's), so `f32::round` is a call to `roundf` per pixel, 2 % of a
/// quick reproduction's CPU (perf, 2026-12-25). Below 2^23 a float's truncation through `i32`
/// is exact and so is its fractional part; from 2^23 on every float is an integer.
#[inline]
fn round_half_away(x: f32) -> f32 {
    if x.abs() < 8_388_608.0 {
        let t = x as i32 as f32;
        let f = x - t;
        // Selects, not branches: a depth's fractional part is noise, so a branch on it is
        // mispredicted half the time (measured: slower than the libm call).
        let r = t + (f >= 0.5) as i32 as f32 - (f <= -0.5) as i32 as f32;
        // round keeps the sign of a zero result (round(-0.3) is -0.0); the cast gives +0.0.
        r.copysign(x)
    } else {
        x // an integer already, an infinity or NaN: round returns it
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng as _;

    /// The harness's default sensor (a RealSense D435's figures).
    const D435: DepthNoise = DepthNoise {
        edge_step: 0.01,
        edge_dropout: 0.5,
        noise_at_400mm: 0.001,
        quantisation: 0.001,
    };

    /// The sensor model as one pass over the pixels (the form it was written in first): the
    /// reference the two-pass [`apply`] must match.
    fn apply_one_pass(spec: &DepthNoise, depth: &mut [f32], width: usize, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let height = depth.len() / width.max(1);
        let exact = depth.to_vec();
        for j in 0..height {
            for i in 0..width {
                let k = j * width + i;
                let d = exact[k];
                if d <= 0.0 {
                    continue;
                }
                let nearer = |n: f32| n > 0.0 && d - n > spec.edge_step;
                let far_side_of_edge = (j + 1 < height && nearer(exact[k + width]))
                    || (j > 0 && nearer(exact[k - width]))
                    || (i + 1 < width && nearer(exact[k + 1]))
                    || (i > 0 && nearer(exact[k - 1]));
                let drop_draw: f32 = rng.random();
                let noise: f32 = StandardNormal.sample(&mut rng);
                if far_side_of_edge && drop_draw < spec.edge_dropout {
                    depth[k] = 0.0;
                    continue;
                }
                let sigma = spec.noise_at_400mm * (d / 0.4).powi(2);
                let mut z = d + sigma * noise;
                if spec.quantisation > 0.0 {
                    z = (z / spec.quantisation).round() * spec.quantisation;
                }
                depth[k] = z.max(0.0);
            }
        }
    }

    #[test]
    fn two_passes_are_the_one_pass_model_bit_for_bit() {
        // Piles of boxes at random depths with holes and negative readings, on widths that
        // take every path of a row (1, 2, 3 and wider), with and without quantisation.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for (w, h) in [(1, 7), (2, 5), (3, 4), (4, 1), (37, 23), (64, 48)] {
            for spec in [
                D435,
                DepthNoise {
                    edge_dropout: 0.7,
                    quantisation: 0.0,
                    ..D435
                },
            ] {
                let exact: Vec<f32> = (0..w * h)
                    .map(|_| match rng.random_range(0..10) {
                        0 => 0.0,
                        1 => -0.1,
                        k => 0.3 + 0.02 * k as f32 + rng.random::<f32>() * 1e-3,
                    })
                    .collect();
                let (mut want, mut got) = (exact.clone(), exact.clone());
                apply_one_pass(&spec, &mut want, w, 5);
                apply(&spec, &mut got, w, &mut ChaCha8Rng::seed_from_u64(5));
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "{w} x {h}, {spec:?}");
                assert!(
                    exact.iter().zip(&got).any(|(a, b)| a != b),
                    "{w} x {h}: nothing changed"
                );
            }
        }
    }

    #[test]
    fn round_half_away_is_f32_round_bit_for_bit() {
        let mut xs = vec![
            0.0f32,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            0.49999997,
            -0.49999997,
            8_388_607.5,
            -8_388_607.5,
            8_388_608.0,
            16_777_216.0,
            f32::MAX,
            f32::MIN,
            f32::MIN_POSITIVE,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            400.5,
            399.49997,
        ];
        // Every bit pattern's neighbourhood is too many; a spread of them (all exponents, both
        // signs, both halves of the mantissa) with a fixed step.
        xs.extend((0..u32::MAX / 7919).map(|k| f32::from_bits(k.wrapping_mul(7919))));
        for x in xs {
            let (want, got) = (x.round(), round_half_away(x));
            assert!(
                want.to_bits() == got.to_bits() || (want.is_nan() && got.is_nan()),
                "{x:e} ({:#x}): round {want:e}, round_half_away {got:e}",
                x.to_bits()
            );
        }
    }
}
