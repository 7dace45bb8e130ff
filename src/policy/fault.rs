//! `test-panic-oracle`: the oracle, made to panic at one chosen attempt, so the tests can show
//! that a panic inside a trial unit (the physics engine, a policy, ONNX Runtime) is caught, the
//! finished trials are written, and `--resume` re-runs the trial.
//!
//! The attempt is chosen by the environment, `PMSGP_TEST_PANIC_AT=SEED:ATTEMPT` (the trial's
//! seed, as trials.csv and the error line give it, and the 0-based attempt), so that a resumed
//! run without it is the same run. Without the variable it is the oracle. It is not in
//! [`super::POLICIES`]: no table or experiment lists it.

use super::oracle::OraclePolicy;
use super::{Observation, Policy};
use crate::error::Result;
use crate::grasp::ImageGrasp;

/// The registry name.
pub const NAME: &str = "test-panic-oracle";

/// The oracle with a fuse.
#[derive(Default)]
pub struct PanicAt {
    inner: OraclePolicy,
}

/// (trial seed, attempt) from `PMSGP_TEST_PANIC_AT`.
fn chosen() -> Option<(u64, u64)> {
    let v = std::env::var("PMSGP_TEST_PANIC_AT").ok()?;
    let (seed, attempt) = v.split_once(':')?;
    Some((seed.trim().parse().ok()?, attempt.trim().parse().ok()?))
}

impl Policy for PanicAt {
    fn name(&self) -> &'static str {
        NAME
    }

    fn is_oracle(&self) -> bool {
        true
    }

    fn plan(&mut self, obs: &mut Observation) -> Result<Option<ImageGrasp>> {
        if chosen() == Some((obs.seed(), obs.attempt())) {
            panic!(
                "test-panic-oracle: the panic asked for at attempt {} of the trial seeded {}",
                obs.attempt(),
                obs.seed()
            );
        }
        self.inner.plan(obs)
    }

    fn parameters(&self) -> serde_json::Value {
        self.inner.parameters()
    }
}
