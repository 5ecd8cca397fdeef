//! Partial rotor faults, eqs. (9)-(10): from its onset a fault scales the
//! faulty rotor's thrust and drag torque by (1 - f), stepping or ramping to
//! its full loss.

use serde::{Deserialize, Serialize};

use crate::schema::{Expr, Field, Limit};

/// Most faults a scenario may list: four per rotor (a step and three ramps
/// on each) is more than any study here needs, each is looked at on every
/// plant step, and the page's editor shows one row per fault.
pub const MAX_FAULTS: f64 = 16.0;

/// The `[[faults]]` declarations.
pub const FIELDS: &[Field] = &[
    Field::list("faults", "Rotor faults")
        .parts("Fault")
        .at_least(0.0)
        .at_most(MAX_FAULTS)
        .doc("rotor faults, in any order"),
    Field::integer("faults[].rotor", "Rotor")
        .at_least(1.0)
        .at_most(4.0)
        .required()
        .doc("the faulty rotor in the paper's numbering"),
    Field::number("faults[].loss", "Loss f", "")
        .at_least(0.0)
        .at_most(1.0)
        .step(0.05)
        .required()
        .doc("fraction of thrust and torque lost, f_i of eq. (10): 0 healthy, 1 propeller gone"),
    Field::number("faults[].at_s", "Onset", "s")
        .at_least(0.0)
        .max(Limit::Closed(Expr::Field("duration_s")))
        .step(0.5)
        .required()
        .doc("onset time t_f, within the run"),
    Field::number("faults[].ramp_s", "Ramp", "s")
        .at_least(0.0)
        .at_most(crate::scenario::MAX_DURATION_S)
        .step(0.5)
        .doc("time over which the loss grows linearly to `loss`; 0 is the paper's sudden fault"),
];

/// Times closer than this `[s]` count as equal, so that a fault at
/// `at_s = 10` starts exactly on the control-period boundary that binary
/// rounding of 1000 × 0.01 might otherwise place a hair before it.
pub const TIME_TOLERANCE_S: f64 = 1e-9;

/// One fault: from `at_s`, rotor `rotor` loses the fraction `loss` of its
/// effectiveness (Δb = -f·b and Δd = -f·d in eq. 9).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fault {
    /// The faulty rotor, 1 to 4 in the paper's numbering.
    #[serde(deserialize_with = "crate::whole_number::deserialize")]
    pub rotor: u8,
    /// Fraction of thrust and torque lost, f_i of eq. (10), 0 (healthy) to
    /// 1 (propeller gone).
    pub loss: f64,
    /// Onset time t_f `[s]`.
    pub at_s: f64,
    /// Duration `[s]` over which the loss grows linearly from 0 to `loss`;
    /// 0 (the default) is the paper's sudden fault.
    #[serde(default)]
    pub ramp_s: f64,
}

impl Fault {
    /// This fault's loss at time `t_s`: 0 before the onset, then the ramp.
    pub fn loss_at(&self, t_s: f64) -> f64 {
        let since_onset_s = t_s - self.at_s;
        if since_onset_s < -TIME_TOLERANCE_S {
            0.0
        } else if self.ramp_s <= 0.0 || since_onset_s >= self.ramp_s {
            self.loss
        } else {
            self.loss * (since_onset_s.max(0.0) / self.ramp_s)
        }
    }

    /// Index 0..4 of the faulty rotor (the scenario's validation guarantees
    /// 1..=4; anything else is folded into range rather than panicking).
    pub fn rotor_index(&self) -> usize {
        usize::from(self.rotor.clamp(1, 4) - 1)
    }
}

/// Loss of each rotor at time `t_s`, the diagonal of Γ in eq. (10).
///
/// Several faults on one rotor compose multiplicatively: each removes its
/// fraction of what the rotor still had, so 20 % then 50 % leaves
/// 0.8 × 0.5 = 40 % of the thrust (a total loss of 0.6), whatever the order.
pub fn rotor_losses_at(faults: &[Fault], t_s: f64) -> [f64; 4] {
    let mut losses = [0.0; 4];
    for fault in faults {
        // l + f·(1 - l) is 1 - (1 - l)(1 - f) written so that a single fault
        // reports exactly its own loss, with no 1 - (1 - f) rounding.
        let loss = &mut losses[fault.rotor_index()];
        *loss += fault.loss_at(t_s) * (1.0 - *loss);
    }
    losses
}

/// The losses of [`rotor_losses_at`] when they are the same at every time
/// from `from_s` to `to_s`, `None` when a fault starts or ramps in between.
/// Each fault's loss depends on `t − at_s`, which never decreases as `t`
/// grows, so a fault that has not started by `to_s`, or has finished its
/// ramp by `from_s`, gives the same bits throughout; the plant then skips
/// looking the faults up at each of its three RK4 stage times (2 % of a
/// flight with a fault, `cargo xtask bench -- --cli-only`).
pub fn steady_rotor_losses(faults: &[Fault], from_s: f64, to_s: f64) -> Option<[f64; 4]> {
    let steady = |fault: &Fault| {
        let not_started = to_s - fault.at_s < -TIME_TOLERANCE_S;
        let since_start_s = from_s - fault.at_s;
        let finished = since_start_s >= -TIME_TOLERANCE_S && (fault.ramp_s <= 0.0 || since_start_s >= fault.ramp_s);
        not_started || finished
    };
    faults.iter().all(steady).then(|| rotor_losses_at(faults, from_s))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fault(rotor: u8, loss: f64, at_s: f64, ramp_s: f64) -> Fault {
        Fault { rotor, loss, at_s, ramp_s }
    }

    #[test]
    fn sudden_fault_steps_at_onset() {
        let f = fault(2, 0.4, 10.0, 0.0);
        assert_eq!(f.loss_at(9.99), 0.0);
        assert_eq!(f.loss_at(1000.0 * 0.01), 0.4);
        assert_eq!(f.loss_at(10.0 - 1e-12), 0.4);
    }

    #[test]
    fn ramp_is_linear() {
        let f = fault(1, 0.5, 2.0, 1.0);
        assert_eq!(f.loss_at(2.0), 0.0);
        assert!((f.loss_at(2.5) - 0.25).abs() < 1e-15);
        assert_eq!(f.loss_at(3.0), 0.5);
        assert_eq!(f.loss_at(30.0), 0.5);
    }

    #[test]
    fn faults_compose_per_rotor() {
        let faults = [fault(3, 0.2, 1.0, 0.0), fault(3, 0.5, 2.0, 0.0), fault(4, 1.0, 0.0, 0.0)];
        let losses = rotor_losses_at(&faults, 5.0);
        assert_eq!(losses[0], 0.0);
        assert_eq!(losses[1], 0.0);
        assert!((losses[2] - 0.6).abs() < 1e-15);
        assert_eq!(losses[3], 1.0);
        assert_eq!(rotor_losses_at(&faults, 1.5)[2], 0.2);
    }

    #[test]
    fn steady_losses_are_the_losses_at_every_time_between() {
        // Steps, ramps and stacked faults around their onsets and ramp ends,
        // over windows of a 10 ms control period: where the losses are
        // reported steady, they equal the lookup bit for bit at 1000 times
        // in the window (a window may be reported changing when it is not:
        // at a ramp's onset the loss is still 0).
        let faults = [fault(2, 0.4, 10.0, 0.0), fault(3, 0.3, 12.0, 0.5), fault(3, 0.2, 12.25, 0.0)];
        let (mut steady, mut changing) = (0, 0);
        for start in 0..2000 {
            let from_s = 9.0 + f64::from(start) * 0.002;
            let to_s = from_s + 0.01;
            let times = (0..=1000).map(|k| from_s + (to_s - from_s) * f64::from(k) / 1000.0);
            match steady_rotor_losses(&faults, from_s, to_s) {
                Some(losses) => {
                    steady += 1;
                    for t in times {
                        assert_eq!(losses.map(f64::to_bits), rotor_losses_at(&faults, t).map(f64::to_bits), "{t}");
                    }
                }
                None => changing += 1,
            }
        }
        assert!(steady > 1500 && changing > 200, "{steady} {changing}");
    }
}
