//! Trials: one grasp attempt end to end ([`attempt`]), the paper's clearing protocol over
//! attempts ([`protocol`]), and the metrics counted from them ([`metrics`]).

pub mod attempt;
pub mod metrics;
pub mod protocol;
#[cfg(test)]
pub(crate) mod test_piles;

pub use attempt::{attempt, AttemptRecord};
pub use metrics::{wilson, Metrics, Rate};
pub use protocol::{run_trial, trial_seed, AttemptRow, Clearing, ProtocolSpec, TrialEnd, TrialResult};
