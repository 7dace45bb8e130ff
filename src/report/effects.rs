//! Ablation effects by detector: PMSGP's GSR minus that of the same policy without one stage
//! (TVA, CPS, MSP), each pair on one detector, and whether the detectors agree. A table that
//! runs its ablation on two detectors (the trained GR-ConvNet, as the paper; the model-free
//! antipodal detector) can then tell an effect of the stage from an effect of one network.

use super::{fisher_exact, p_value, pct};
use crate::trial::metrics::Rate;
use std::fmt::Write as _;

/// Below this two-sided Fisher p, an effect counts as shown.
pub const SIGNIFICANT: f64 = 0.05;

/// One stage's ablation on one detector.
#[derive(Debug, Clone, PartialEq)]
pub struct Effect {
    /// The stage taken out, as the policy names it (`TVA`).
    pub stage: String,
    /// The detector both rows ran (`grconvnet-onnx (grconvnet.onnx)`, `antipodal`).
    pub detector: String,
    /// PMSGP's GSR, and the ablation's.
    pub full: Rate,
    pub ablated: Rate,
    /// The paper's effect for this stage, points (its PMSGP row minus its ablation row).
    pub paper_points: Option<f64>,
}

/// How an effect reads: a gain or a loss shown at [`SIGNIFICANT`], or neither.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reading {
    Gain,
    Loss,
    Unshown,
}

impl Effect {
    /// Two-sided Fisher exact p of the two rows' (objects, failures).
    pub fn p(&self) -> f64 {
        let (f, a) = (&self.full, &self.ablated);
        fisher_exact(f.k, f.n - f.k, a.k, a.n - a.k)
    }

    /// PMSGP's GSR minus the ablation's, percentage points.
    pub fn points(&self) -> f64 {
        100.0 * (self.full.value - self.ablated.value)
    }

    fn reading(&self) -> Reading {
        match (self.p() < SIGNIFICANT, self.points() > 0.0) {
            (true, true) => Reading::Gain,
            (true, false) => Reading::Loss,
            (false, _) => Reading::Unshown,
        }
    }
}

/// Whether the detectors agree on `stage`'s effect, as a sentence; None with fewer than two.
pub fn agreement(stage: &str, effects: &[&Effect]) -> Option<String> {
    if effects.len() < 2 {
        return None;
    }
    let named = |r: Reading| -> Vec<&str> {
        effects
            .iter()
            .filter(|e| e.reading() == r)
            .map(|e| e.detector.as_str())
            .collect()
    };
    let (gain, loss, unshown) = (named(Reading::Gain), named(Reading::Loss), named(Reading::Unshown));
    let list = |v: &[&str]| v.join(" and ");
    let text = if !gain.is_empty() && !loss.is_empty() {
        format!(
            "the detectors disagree: taking {stage} out costs GSR on {}, and gains it on {}",
            list(&gain),
            list(&loss)
        )
    } else if unshown.len() == effects.len() {
        let same_sign = effects.iter().all(|e| e.points() > 0.0) || effects.iter().all(|e| e.points() < 0.0);
        format!(
            "no effect of {stage} is shown on any detector (p >= {SIGNIFICANT}){}",
            if same_sign {
                ", though every detector points the same way"
            } else {
                ""
            }
        )
    } else if unshown.is_empty() {
        let what = if gain.is_empty() { "gains" } else { "costs" };
        format!("the detectors agree: taking {stage} out {what} GSR on every detector (p < {SIGNIFICANT})")
    } else {
        let (shown, what) = if gain.is_empty() {
            (&loss, "gains")
        } else {
            (&gain, "costs")
        };
        format!(
            "the detectors agree only in part: taking {stage} out {what} GSR on {} (p < {SIGNIFICANT}), no effect is shown on {}",
            list(shown),
            list(&unshown)
        )
    };
    Some(format!("- {stage}: {text}."))
}

/// The effects as a Markdown table (in the given order), then a line per stage run on two
/// detectors or more saying whether they agree. Empty for no effects.
pub fn effects_markdown(effects: &[Effect]) -> String {
    if effects.is_empty() {
        return String::new();
    }
    let mut out = String::from(
        "Ablation effects: PMSGP's GSR minus the ablation's on the same detector, percentage points, \
         with the two-sided Fisher exact p of the two rows.\n\n\
         | stage | detector | PMSGP GSR % | without it % | effect | paper effect | Fisher p |\n\
         | --- | --- | ---: | ---: | ---: | ---: | ---: |\n",
    );
    let mut stages: Vec<&str> = Vec::new();
    for e in effects {
        if !stages.contains(&e.stage.as_str()) {
            stages.push(&e.stage);
        }
        let paper = e.paper_points.map_or("-".to_string(), |p| format!("{p:+.1}"));
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {:+.1} | {paper} | {} |",
            e.stage,
            e.detector,
            pct(e.full.value),
            pct(e.ablated.value),
            e.points(),
            p_value(e.p())
        );
    }
    let lines: Vec<String> = stages
        .iter()
        .filter_map(|s| {
            let of: Vec<&Effect> = effects.iter().filter(|e| e.stage == *s).collect();
            agreement(s, &of)
        })
        .collect();
    if !lines.is_empty() {
        out += "\n";
        out += &lines.join("\n");
        out += "\n";
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn effect(stage: &str, detector: &str, full: (u64, u64), ablated: (u64, u64)) -> Effect {
        Effect {
            stage: stage.into(),
            detector: detector.into(),
            full: Rate::new(full.0, full.1),
            ablated: Rate::new(ablated.0, ablated.1),
            paper_points: Some(15.4),
        }
    }

    #[test]
    fn effects_render_like_the_golden_file() {
        let effects = vec![
            effect("TVA", "grconvnet-onnx (grconvnet.onnx)", (100, 110), (100, 140)),
            effect("TVA", "antipodal", (100, 112), (100, 138)),
        ];
        let got = effects_markdown(&effects);
        let golden = include_str!("../../tests/golden/effects.md");
        assert_eq!(got, golden, "\n{got}");
    }

    #[test]
    fn agreement_tells_a_shared_effect_from_one_detectors() {
        let big_gain = |d: &str| effect("CPS", d, (100, 105), (100, 150));
        let small = |d: &str| effect("CPS", d, (100, 120), (100, 122));
        let big_loss = |d: &str| effect("CPS", d, (100, 150), (100, 105));
        let say = |v: Vec<Effect>| agreement("CPS", &v.iter().collect::<Vec<_>>()).unwrap();
        assert!(say(vec![big_gain("a"), big_gain("b")]).contains("agree: taking CPS out costs GSR on every"));
        assert!(say(vec![big_gain("a"), big_loss("b")])
            .contains("disagree: taking CPS out costs GSR on a, and gains it on b"));
        assert!(say(vec![big_gain("a"), small("b")])
            .contains("only in part: taking CPS out costs GSR on a (p < 0.05), no effect is shown on b"));
        assert!(say(vec![small("a"), small("b")]).contains("no effect of CPS is shown on any detector"));
        assert!(
            agreement("CPS", &[&big_gain("a")]).is_none(),
            "one detector: nothing to agree on"
        );
    }
}
