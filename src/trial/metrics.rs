//! The metrics of DESIGN.md ("Trial protocol and metrics"), per trial or pooled over trials,
//! each rate with a 95 % Wilson score interval.
//!
//! - **Paper GSR** = objects / (objects + failed attempts): the paper's own figure (100/107 =
//!   93.5 % in its tables). As a proportion it has k = objects, n = objects + failures.
//! - **Strict success rate** = successful attempts / attempts.
//! - **Declutter rate** = objects the robot took away (lifted in successful attempts, several
//!   per attempt when it lifted several) / objects; manual removals and capped trials lower it.

use super::protocol::TrialResult;
use crate::execution::{FailureCause, Outcome};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Duration;

/// z for a two-sided 95 % interval.
const Z95: f64 = 1.959_963_984_540_054;

/// The 95 % Wilson score interval of k successes in n trials ([0, 1] when n = 0). Unlike the
/// normal approximation it stays inside [0, 1] and is honest at 0 and n, which is where grasp
/// success rates live.
pub fn wilson(k: u64, n: u64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = Z95 * Z95;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z95 / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// A proportion k / n with its interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rate {
    pub value: f64,
    pub ci95: [f64; 2],
    pub k: u64,
    pub n: u64,
}

impl Rate {
    /// k / n (0 when n = 0, with the uninformative interval [0, 1]).
    pub fn new(k: u64, n: u64) -> Rate {
        Rate {
            value: if n == 0 { 0.0 } else { k as f64 / n as f64 },
            ci95: wilson(k, n),
            k,
            n,
        }
    }
}

/// Time of one stage over attempts, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StageTime {
    pub median_ms: f64,
    pub mean_ms: f64,
    pub total_ms: f64,
}

impl StageTime {
    fn of(mut ms: Vec<f64>) -> StageTime {
        if ms.is_empty() {
            return StageTime {
                median_ms: 0.0,
                mean_ms: 0.0,
                total_ms: 0.0,
            };
        }
        ms.sort_by(f64::total_cmp);
        let n = ms.len();
        let median = if n % 2 == 1 {
            ms[n / 2]
        } else {
            (ms[n / 2 - 1] + ms[n / 2]) / 2.0
        };
        let total: f64 = ms.iter().sum();
        StageTime {
            median_ms: median,
            mean_ms: total / n as f64,
            total_ms: total,
        }
    }
}

/// Every failure cause, in the order result files list them.
pub const CAUSES: [FailureCause; 7] = [
    FailureCause::NoGrasp,
    FailureCause::Empty,
    FailureCause::Slipped,
    FailureCause::Collision,
    FailureCause::WrongObject,
    FailureCause::Unreachable,
    FailureCause::PhysicsError,
];

/// Counts and rates over one or more trials.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    pub trials: usize,
    pub objects: u64,
    pub attempts: u64,
    pub successes: u64,
    pub failures: u64,
    /// Successes that lifted more than one object.
    pub multi_object_successes: u64,
    /// Objects lifted in successful attempts.
    pub objects_grasped: u64,
    pub manual_removals: u64,
    /// Objects put back into the pile area (off the table or out of view), start included.
    pub put_back: u64,
    /// Trials that hit the attempt cap instead of clearing the table.
    pub capped_trials: u64,
    /// Trials that ended early because the physics blew up again from the state restored after
    /// a `physics_error` attempt (flagged in tables).
    pub physics_error_trials: u64,
    pub gsr_paper: Rate,
    pub success_rate: Rate,
    pub declutter_rate: Rate,
    /// Every cause, zeros included, so tables line up.
    pub failures_by_cause: BTreeMap<&'static str, u64>,
    /// Per attempt: `plan` (policy, rendering excluded), `render`, `exec` (the grasp's physics),
    /// `settle` (the protocol's physics after it), `wall` (all of it).
    pub time: BTreeMap<&'static str, StageTime>,
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

impl Metrics {
    /// The metrics of `trials` pooled (counts summed, rates from the sums).
    pub fn of(trials: &[TrialResult]) -> Metrics {
        let rows = || trials.iter().flat_map(|t| t.rows.iter());
        let objects: u64 = trials.iter().map(|t| t.objects as u64).sum();
        let attempts = rows().count() as u64;
        let lifted_in_successes = |o: &Outcome| match o {
            Outcome::Success { lifted } => lifted.len() as u64,
            Outcome::Failure(_) => 0,
        };
        let successes = rows().filter(|r| r.record.outcome.is_success()).count() as u64;
        let failures = attempts - successes;
        let objects_grasped: u64 = rows().map(|r| lifted_in_successes(&r.record.outcome)).sum();
        let mut failures_by_cause: BTreeMap<&'static str, u64> = CAUSES.iter().map(|c| (c.name(), 0)).collect();
        for r in rows() {
            if let Outcome::Failure(c) = r.record.outcome {
                *failures_by_cause.entry(c.name()).or_default() += 1;
            }
        }
        let stage =
            |f: &dyn Fn(&super::protocol::AttemptRow) -> Duration| StageTime::of(rows().map(|r| ms(f(r))).collect());
        let time = BTreeMap::from([
            ("plan", stage(&|r| r.record.plan)),
            ("render", stage(&|r| r.record.render)),
            ("exec", stage(&|r| r.record.exec)),
            ("settle", stage(&|r| r.settle)),
            ("wall", stage(&|r| r.wall)),
        ]);
        Metrics {
            trials: trials.len(),
            objects,
            attempts,
            successes,
            failures,
            multi_object_successes: rows().filter(|r| lifted_in_successes(&r.record.outcome) > 1).count() as u64,
            objects_grasped,
            manual_removals: rows().filter(|r| r.manual_removal.is_some()).count() as u64,
            put_back: trials
                .iter()
                .map(|t| t.put_back_at_start as u64 + t.rows.iter().map(|r| r.put_back.len() as u64).sum::<u64>())
                .sum(),
            capped_trials: trials
                .iter()
                .filter(|t| t.end == super::protocol::TrialEnd::Capped)
                .count() as u64,
            physics_error_trials: trials
                .iter()
                .filter(|t| t.end == super::protocol::TrialEnd::PhysicsError)
                .count() as u64,
            gsr_paper: Rate::new(objects, objects + failures),
            success_rate: Rate::new(successes, attempts),
            declutter_rate: Rate::new(objects_grasped.min(objects), objects),
            failures_by_cause,
            time,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_published_values() {
        // Reference values (Newcombe 1998, table I): 81/263 -> 0.2553 .. 0.3662.
        let [lo, hi] = wilson(81, 263);
        assert!((lo - 0.2553).abs() < 5e-4 && (hi - 0.3662).abs() < 5e-4, "{lo} {hi}");
        // 0/10 -> 0 .. 0.2775; 10/10 -> 0.7225 .. 1.
        let [lo, hi] = wilson(0, 10);
        assert!(lo == 0.0 && (hi - 0.2775).abs() < 5e-4, "{lo} {hi}");
        let [lo, hi] = wilson(10, 10);
        assert!((lo - 0.7225).abs() < 5e-4 && (hi - 1.0).abs() < 1e-12, "{lo} {hi}");
    }

    #[test]
    fn the_paper_gsr_reproduces_the_papers_figures() {
        // Table I, PMSGP: 100 objects, 7 failures -> 93.5 %.
        let r = Rate::new(100, 107);
        assert!((r.value - 0.9346).abs() < 1e-4);
        assert!(r.ci95[0] < r.value && r.value < r.ci95[1]);
    }

    #[test]
    fn stage_medians_are_medians() {
        let t = StageTime::of(vec![5.0, 1.0, 3.0, 100.0]);
        assert_eq!(t.median_ms, 4.0);
        assert_eq!(t.total_ms, 109.0);
    }
}
