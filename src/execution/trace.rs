//! What the gripper measured during one execution, and the mechanism of a failure told from it.
//!
//! The outcome says *that* a grasp failed (`slipped`, `collision`, ...); the trace says *why*, in
//! numbers taken from the world at the phases of the execution: what stopped the descent, how
//! far the target moved before the jaws closed, how deep the fingers reached over it, where they
//! touched it, whether it was between both pads when the jaws stopped, and where it was lost.
//! [`Mechanism`] turns those numbers into one named cause, in a fixed order of precedence (the
//! first phase that went wrong), so that failures can be counted per mechanism.
//!
//! The target is ground truth (bookkeeping): the trace is for reports and diagnosis, never for
//! a policy.

use serde::{Deserialize, Serialize};

/// Measurements of one execution about its target (all zero / `None` without a target).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// The object whose contact force was the largest when the descent stopped short of its
    /// planned height (0 = the table), `None` when it got there.
    pub stopped_on: Option<u32>,
    /// Whether that contact was on the palm rather than a finger.
    pub stopped_by_palm: bool,
    /// How far the target's centre of mass moved between the gripper's arrival above the pile
    /// and the start of closing, metres (the pile shifting under the descent).
    pub target_shift: f32,
    /// How far the target's top lay above the finger tips when the jaws began to close, metres
    /// (the grip's depth; at most the target's height).
    pub grip_depth: f32,
    /// Mean height of the pad-target contacts above the target's centre of mass once the jaws
    /// had closed, metres; `None` when no pad touched it. Above the centre a round body is
    /// pressed upwards by the pads (a wedge).
    pub contact_above_centre: Option<f32>,
    /// Whether the target touched a pad at any time while the jaws closed, and whether it was
    /// between both pads when they had closed.
    pub touched_in_close: bool,
    pub held_after_close: bool,
    /// Whether the jaws closed completely (within 1 mm of the fingers touching), so that
    /// whatever touched both pads was no longer between them (measured: the losses held at
    /// under 2 N).
    #[serde(default)]
    pub jaws_shut: bool,
    /// Rise of the target's centre of mass while the jaws closed, metres.
    pub rise_in_close: f32,
    /// Height the palm had risen when the target last left a pad, metres; `None` when it was
    /// held to the end or never held.
    pub lost_at: Option<f32>,
    /// Target mass, kg, and the mean combined friction coefficient of its pad contacts.
    pub target_mass: f32,
    pub grip_friction: f32,
    /// The squeeze during the lift, newtons: the weaker of the two pads' forces on the target,
    /// at its largest over the lift and hold.
    pub grip_force: f32,
}

/// Why a grasp failed, by the first phase of the execution that went wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mechanism {
    /// The descent stopped short (over [`SHORT`]) on a neighbour or the table, and the grasp
    /// failed from there.
    StoppedOnNeighbour,
    /// The descent stopped short on the target itself (a finger landed on it).
    StoppedOnTarget,
    /// The target moved more than [`SHIFT`] while the gripper came down.
    PileShifted,
    /// The jaws closed with the finger tips less than [`SHALLOW`] below the target's top, and
    /// it was lost.
    Shallow,
    /// The target touched the pads while they closed and was pushed out from between them (not
    /// between both after closing, or the jaws shut past it), or rose out of the grip (pads
    /// above its centre).
    SqueezedOut,
    /// Held, but heavier than the grip's friction can carry: m g > 2 F mu.
    Heavy,
    /// Held after closing, deep enough and not too heavy, and lost while lifting or holding
    /// (it turned or slid out).
    LostInLift,
    /// The pads never touched the target (the grasp missed it), or something else came up.
    Missed,
}

/// A descent that stops this far above its planned height has stopped short, metres.
pub const SHORT: f32 = 0.005;
/// The target moved this far under the descent: the pile shifted, metres.
pub const SHIFT: f32 = 0.010;
/// Finger tips less than this below the target's top grip it shallowly, metres: the pads are
/// 37 mm long, so less than 15 mm is under half of them on the object.
pub const SHALLOW: f32 = 0.015;

impl Mechanism {
    pub fn name(self) -> &'static str {
        match self {
            Mechanism::StoppedOnNeighbour => "stopped_on_neighbour",
            Mechanism::StoppedOnTarget => "stopped_on_target",
            Mechanism::PileShifted => "pile_shifted",
            Mechanism::Shallow => "shallow",
            Mechanism::SqueezedOut => "squeezed_out",
            Mechanism::Heavy => "heavy",
            Mechanism::LostInLift => "lost_in_lift",
            Mechanism::Missed => "missed",
        }
    }

    /// Every mechanism, in precedence order.
    pub const ALL: [Mechanism; 8] = [
        Mechanism::StoppedOnNeighbour,
        Mechanism::StoppedOnTarget,
        Mechanism::PileShifted,
        Mechanism::Shallow,
        Mechanism::SqueezedOut,
        Mechanism::Heavy,
        Mechanism::LostInLift,
        Mechanism::Missed,
    ];

    /// The mechanism of a failed execution with a target; `grip_force_limit` is the pads'
    /// force limit (N) and `stopped_short` how far above its plan the descent stopped (m).
    pub fn of(trace: &Trace, target: u32, stopped_short: f32, grip_force_limit: f32) -> Mechanism {
        if stopped_short > SHORT {
            return match trace.stopped_on {
                Some(id) if id == target => Mechanism::StoppedOnTarget,
                _ => Mechanism::StoppedOnNeighbour,
            };
        }
        if trace.target_shift > SHIFT {
            return Mechanism::PileShifted;
        }
        if !trace.touched_in_close {
            return Mechanism::Missed;
        }
        if trace.grip_depth < SHALLOW {
            return Mechanism::Shallow;
        }
        if !trace.held_after_close || trace.jaws_shut || trace.rise_in_close > SHORT {
            return Mechanism::SqueezedOut;
        }
        let weight = trace.target_mass * 9.81;
        if weight > 2.0 * grip_force_limit * trace.grip_friction {
            return Mechanism::Heavy;
        }
        Mechanism::LostInLift
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn held() -> Trace {
        Trace {
            grip_depth: 0.03,
            touched_in_close: true,
            held_after_close: true,
            target_mass: 0.1,
            grip_friction: 0.5,
            ..Trace::default()
        }
    }

    #[test]
    fn a_stop_short_is_the_first_cause_and_says_on_what() {
        let t = Trace {
            stopped_on: Some(7),
            ..held()
        };
        assert_eq!(Mechanism::of(&t, 3, 0.02, 30.0), Mechanism::StoppedOnNeighbour);
        assert_eq!(Mechanism::of(&t, 7, 0.02, 30.0), Mechanism::StoppedOnTarget);
        assert_eq!(
            Mechanism::of(&t, 3, 0.002, 30.0),
            Mechanism::LostInLift,
            "2 mm is not short"
        );
    }

    #[test]
    fn each_phase_is_told_apart() {
        let of = |t: Trace| Mechanism::of(&t, 1, 0.0, 30.0);
        assert_eq!(
            of(Trace {
                target_shift: 0.02,
                ..held()
            }),
            Mechanism::PileShifted
        );
        assert_eq!(
            of(Trace {
                touched_in_close: false,
                ..held()
            }),
            Mechanism::Missed
        );
        assert_eq!(
            of(Trace {
                grip_depth: 0.01,
                ..held()
            }),
            Mechanism::Shallow
        );
        assert_eq!(
            of(Trace {
                held_after_close: false,
                ..held()
            }),
            Mechanism::SqueezedOut
        );
        assert_eq!(
            of(Trace {
                rise_in_close: 0.01,
                ..held()
            }),
            Mechanism::SqueezedOut
        );
        // Touching both pads, but the jaws shut past it.
        assert_eq!(
            of(Trace {
                jaws_shut: true,
                ..held()
            }),
            Mechanism::SqueezedOut
        );
        // 3 kg on 2 x 30 N at mu 0.5 (30 N of friction) is too heavy; 0.1 kg is not.
        assert_eq!(
            of(Trace {
                target_mass: 3.5,
                ..held()
            }),
            Mechanism::Heavy
        );
        assert_eq!(of(held()), Mechanism::LostInLift);
    }

    #[test]
    fn names_are_unique() {
        let mut names: Vec<_> = Mechanism::ALL.iter().map(|m| m.name()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), Mechanism::ALL.len());
    }
}
