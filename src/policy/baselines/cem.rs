//! The cross-entropy method with a Gaussian mixture, as Dex-Net 4.0's `CrossEntropyRobustGraspingPolicy`
//! runs it: score seed samples, keep the best `refit_fraction`, fit a mixture of
//! `component_fraction` x elites components (diagonal covariances regularised by
//! `regularisation`), draw `samples` from it, repeat `iterations` times; the best sample scored
//! anywhere on the way wins.

use crate::rng::Rng;
use rand::Rng as _;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CemSpec {
    pub seeds: usize,
    pub samples: usize,
    pub iterations: usize,
    pub refit_fraction: f64,
    pub component_fraction: f64,
    pub regularisation: f64,
    /// EM iterations per mixture fit.
    pub em_iterations: usize,
}

impl Default for CemSpec {
    /// gqcnn's published Dex-Net 4.0 parallel-jaw values.
    fn default() -> Self {
        CemSpec {
            seeds: 128,
            samples: 64,
            iterations: 3,
            refit_fraction: 0.25,
            component_fraction: 0.4,
            regularisation: 0.01,
            em_iterations: 20,
        }
    }
}

/// A Gaussian mixture with diagonal covariances.
#[derive(Debug, Clone, PartialEq)]
pub struct Gmm {
    pub weights: Vec<f64>,
    pub means: Vec<Vec<f64>>,
    pub variances: Vec<Vec<f64>>,
}

fn log_density(x: &[f64], mean: &[f64], var: &[f64]) -> f64 {
    x.iter()
        .zip(mean)
        .zip(var)
        .map(|((x, m), v)| -0.5 * ((x - m).powi(2) / v + (2.0 * std::f64::consts::PI * v).ln()))
        .sum()
}

impl Gmm {
    /// EM fit of `k` components to `points` (at least one). Components start at points spread
    /// through the list (elites come best first, so the best point seeds a component).
    pub fn fit(points: &[Vec<f64>], k: usize, regularisation: f64, iterations: usize) -> Gmm {
        let n = points.len();
        let k = k.clamp(1, n);
        let d = points[0].len();
        let mut gmm = Gmm {
            weights: vec![1.0 / k as f64; k],
            means: (0..k).map(|j| points[j * n / k].clone()).collect(),
            variances: vec![vec![1.0; d]; k],
        };
        // A shared starting spread: each dimension's variance over all points.
        let mean: Vec<f64> = (0..d)
            .map(|i| points.iter().map(|p| p[i]).sum::<f64>() / n as f64)
            .collect();
        let spread: Vec<f64> = (0..d)
            .map(|i| points.iter().map(|p| (p[i] - mean[i]).powi(2)).sum::<f64>() / n as f64 + regularisation)
            .collect();
        for v in &mut gmm.variances {
            v.clone_from(&spread);
        }
        let mut resp = vec![vec![0.0; k]; n];
        for _ in 0..iterations {
            for (p, r) in points.iter().zip(resp.iter_mut()) {
                let logs: Vec<f64> = (0..k)
                    .map(|j| gmm.weights[j].ln() + log_density(p, &gmm.means[j], &gmm.variances[j]))
                    .collect();
                let top = logs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                let total: f64 = logs.iter().map(|l| (l - top).exp()).sum();
                for j in 0..k {
                    r[j] = (logs[j] - top).exp() / total;
                }
            }
            for j in 0..k {
                let nj: f64 = resp.iter().map(|r| r[j]).sum::<f64>().max(1e-12);
                gmm.weights[j] = nj / n as f64;
                for i in 0..d {
                    let m = points.iter().zip(&resp).map(|(p, r)| r[j] * p[i]).sum::<f64>() / nj;
                    let v = points
                        .iter()
                        .zip(&resp)
                        .map(|(p, r)| r[j] * (p[i] - m).powi(2))
                        .sum::<f64>()
                        / nj;
                    gmm.means[j][i] = m;
                    gmm.variances[j][i] = v + regularisation;
                }
            }
        }
        gmm
    }

    pub fn sample(&self, rng: &mut Rng) -> Vec<f64> {
        let u: f64 = rng.random();
        let mut acc = 0.0;
        let mut j = self.weights.len() - 1;
        for (i, w) in self.weights.iter().enumerate() {
            acc += w;
            if u < acc {
                j = i;
                break;
            }
        }
        self.means[j]
            .iter()
            .zip(&self.variances[j])
            .map(|(m, v)| {
                let z: f64 = StandardNormal.sample(rng);
                m + z * v.sqrt()
            })
            .collect()
    }
}

/// Runs CEM from `seeds` (already drawn); `score` rates a point (higher is better, 0 for an
/// invalid one). Returns the best point and its score, or None without seeds.
pub fn cem(
    seeds: Vec<Vec<f64>>,
    score: &mut dyn FnMut(&[f64]) -> f64,
    spec: &CemSpec,
    rng: &mut Rng,
) -> Option<(Vec<f64>, f64)> {
    let mut scored: Vec<(Vec<f64>, f64)> = seeds
        .into_iter()
        .map(|p| {
            let s = score(&p);
            (p, s)
        })
        .collect();
    let mut best: Option<(Vec<f64>, f64)> = None;
    for iteration in 0..=spec.iterations {
        scored.sort_by(|a, b| b.1.total_cmp(&a.1));
        if let Some(top) = scored.first() {
            if best.as_ref().is_none_or(|b| top.1 > b.1) {
                best = Some(top.clone());
            }
        }
        if iteration == spec.iterations || scored.is_empty() {
            break;
        }
        let elites = ((scored.len() as f64 * spec.refit_fraction).ceil() as usize).max(1);
        let points: Vec<Vec<f64>> = scored[..elites].iter().map(|(p, _)| p.clone()).collect();
        let k = ((elites as f64 * spec.component_fraction).ceil() as usize).max(1);
        let gmm = Gmm::fit(&points, k, spec.regularisation, spec.em_iterations);
        scored = (0..spec.samples)
            .map(|_| {
                let p = gmm.sample(rng);
                let s = score(&p);
                (p, s)
            })
            .collect();
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn cem_concentrates_on_the_best_mode_of_a_known_quality_function() {
        // Two bumps: a broad low one at (20, 20) and a narrow high one at (70, 60).
        let f = |p: &[f64]| {
            let bump = |cx: f64, cy: f64, s: f64, h: f64| {
                h * (-((p[0] - cx).powi(2) + (p[1] - cy).powi(2)) / (2.0 * s * s)).exp()
            };
            bump(20.0, 20.0, 15.0, 0.6).max(bump(70.0, 60.0, 4.0, 1.0))
        };
        let mut rng = Rng::seed_from_u64(7);
        let seeds: Vec<Vec<f64>> = (0..128)
            .map(|_| vec![rng.random_range(0.0..100.0), rng.random_range(0.0..100.0)])
            .collect();
        let best_seed = seeds.iter().map(|p| f(p)).fold(0.0, f64::max);
        let mut calls = 0;
        let mut score = |p: &[f64]| {
            calls += 1;
            f(p)
        };
        let (p, s) = cem(seeds, &mut score, &CemSpec::default(), &mut rng).unwrap();
        // On the narrow high mode, not the broad one that holds most of the seeds' mass, and
        // better than any seed.
        assert!((p[0] - 70.0).hypot(p[1] - 60.0) < 4.0, "{p:?}");
        assert!(s > 0.6 && s > best_seed, "{s} vs seeds' best {best_seed}");
        assert_eq!(calls, 128 + 3 * 64);
    }

    #[test]
    fn a_mixture_fit_finds_two_separated_clusters() {
        let mut pts: Vec<Vec<f64>> = (0..20).map(|i| vec![i as f64 * 0.1, 0.0]).collect();
        pts.extend((0..20).map(|i| vec![10.0 + i as f64 * 0.1, 5.0]));
        let g = Gmm::fit(&pts, 2, 0.01, 30);
        let mut xs: Vec<f64> = g.means.iter().map(|m| m[0]).collect();
        xs.sort_by(f64::total_cmp);
        assert!((xs[0] - 0.95).abs() < 0.05 && (xs[1] - 10.95).abs() < 0.05, "{xs:?}");
        assert!(g.weights.iter().all(|w| (w - 0.5).abs() < 1e-6));
    }
}
