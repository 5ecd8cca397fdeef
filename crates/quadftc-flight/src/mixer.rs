//! The motor mixer: eq. (8) with saturation handled as a flight controller
//! does (roll and pitch first, then thrust, yaw given up first), in the
//! fault-aware form of eq. (25): each rotor's demanded thrust is divided by
//! (1 − f̂_i), the effectiveness left after the identified loss
//! (docs/paper.md C7). A vehicle that has given up yaw may also trade yaw
//! torque for thrust ([`YawPriority::TradedForThrust`]).

use crate::math::Vec3;
use crate::vehicle::{Actuation, VehicleModel};

/// The four virtual inputs of eq. (7).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VirtualInputs {
    /// Collective thrust u_z `[N]`.
    pub thrust_n: f32,
    /// Body torque `[u_φ, u_θ, u_ψ]` `[N·m]`.
    pub torque_body_nm: Vec3,
}

/// What the mixer could not give, this step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MixerSaturation {
    /// Roll and pitch torque had to be scaled down.
    pub roll_pitch: bool,
    /// Thrust was moved away from the demand to make room for roll and pitch.
    pub thrust: bool,
    /// Yaw torque was scaled down (given up first).
    pub yaw: bool,
    /// Rotors left at their upper or lower speed limit.
    pub rotor_at_limit: [bool; 4],
}

impl MixerSaturation {
    /// True when anything was cut.
    pub fn any(&self) -> bool {
        self.roll_pitch || self.thrust || self.yaw || self.rotor_at_limit.iter().any(|&r| r)
    }
}

/// The mixer's output.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MixerOutput {
    /// Rotor speed commands `[rpm]`.
    pub rotor_speed_cmd_rpm: [f32; 4],
    /// The virtual inputs the commands produce on the model with the
    /// identified losses, after the cuts.
    pub achieved: VirtualInputs,
    /// What was cut.
    pub saturation: MixerSaturation,
}

/// What the mixer may do with the yaw direction of eq. (8), the
/// differential of the rotors spinning one way against those spinning the
/// other, which changes no thrust, roll or pitch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum YawPriority {
    /// The thrust is shared as eq. (8) shares it, every rotor its collective
    /// part, and the yaw torque gets what room is left: the usual mixer.
    #[default]
    Kept,
    /// The thrust may be moved between the two spin directions, so rotors
    /// with room make up for one at its limit, and the yaw torque is only
    /// what that leaves. Beyond a loss of about 52 % on one rotor of the
    /// S500 no trim holds thrust, roll, pitch and yaw at once (the faulty
    /// rotor would need Ω² above the 2.1 hover Ω² its 4500 rpm allow); with
    /// yaw given up the other three carry the weight and the vehicle spins
    /// (Mueller and D'Andrea's relaxed hover).
    TradedForThrust,
}

/// The mixer: eq. (8) computed once from the rotor table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mixer {
    actuation: Actuation,
    /// Ω_i² per newton of collective thrust, the u_z column of eq. (8).
    collective_per_newton: [f32; 4],
    /// Ω_i² per newton-metre of yaw torque, the u_ψ column of eq. (8).
    yaw_per_newton_metre: [f32; 4],
    rotor_speed_min_rpm: f32,
    rotor_speed_max_rpm: f32,
}

/// Largest loss the mixer compensates: beyond it 1/(1 − f̂) would ask a
/// rotor for more than ten times its thrust, which no motor has.
pub const MAX_COMPENSATED_LOSS: f32 = 0.9;

impl Mixer {
    /// The mixer of a vehicle; `None` when its rotor table cannot produce
    /// all four inputs.
    pub fn new(vehicle: &VehicleModel) -> Option<Self> {
        let actuation = vehicle.actuation()?;
        Some(Mixer {
            collective_per_newton: core::array::from_fn(|i| actuation.inverse[i][0]),
            yaw_per_newton_metre: core::array::from_fn(|i| actuation.inverse[i][3]),
            actuation,
            rotor_speed_min_rpm: vehicle.rotor_speed_min_rpm,
            rotor_speed_max_rpm: vehicle.rotor_speed_max_rpm,
        })
    }

    /// The actuation matrix and its inverse.
    pub fn actuation(&self) -> &Actuation {
        &self.actuation
    }

    /// Ω_i² that produce `inputs` on a healthy vehicle, eq. (8) `[rpm²]`.
    fn healthy_squares(&self, thrust_n: f32, torque: Vec3) -> [f32; 4] {
        let inv = &self.actuation.inverse;
        core::array::from_fn(|i| {
            inv[i][0] * thrust_n + inv[i][1] * torque.x + inv[i][2] * torque.y + inv[i][3] * torque.z
        })
    }

    /// Mixes the demanded inputs for rotors with the losses `loss_estimate`
    /// (f̂_i, zero when healthy).
    ///
    /// The work is done in "effective" Ω² = (1 − f̂_i)·Ω_i², in which the
    /// damaged vehicle is the healthy one of eq. (8) with narrower rotor
    /// ranges; the result is divided by (1 − f̂_i) at the end (eq. 25).
    pub fn mix(&self, demand: &VirtualInputs, loss_estimate: &[f32; 4]) -> MixerOutput {
        self.mix_with(demand, loss_estimate, YawPriority::Kept)
    }

    /// [`Mixer::mix`] with a choice of what the yaw direction may be used
    /// for. With [`YawPriority::TradedForThrust`] the order stays roll and
    /// pitch, thrust, yaw, but the thrust may use the yaw direction: it is
    /// the nearest to the demand for which some yaw torque fits every
    /// rotor, and the yaw torque is the nearest to its demand among those.
    pub fn mix_with(&self, demand: &VirtualInputs, loss_estimate: &[f32; 4], yaw_priority: YawPriority) -> MixerOutput {
        let effectiveness: [f32; 4] =
            core::array::from_fn(|i| 1.0 - sanitise(loss_estimate[i]).clamp(0.0, MAX_COMPENSATED_LOSS));
        let (low2, high2) =
            (self.rotor_speed_min_rpm * self.rotor_speed_min_rpm, self.rotor_speed_max_rpm * self.rotor_speed_max_rpm);
        let lower: [f32; 4] = core::array::from_fn(|i| effectiveness[i] * low2);
        let upper: [f32; 4] = core::array::from_fn(|i| effectiveness[i] * high2);

        let thrust_demand = sanitise(demand.thrust_n).max(0.0);
        let torque = Vec3::new(
            sanitise(demand.torque_body_nm.x),
            sanitise(demand.torque_body_nm.y),
            sanitise(demand.torque_body_nm.z),
        );
        let collective = &self.collective_per_newton;
        let roll_pitch = self.healthy_squares(0.0, Vec3::new(torque.x, torque.y, 0.0));
        let yaw = self.healthy_squares(0.0, Vec3::new(0.0, 0.0, torque.z));

        // 1. Roll and pitch, scaled by the largest β ≤ 1 for which some
        //    thrust fits every rotor's range.
        let roll_pitch_scale = largest_fitting_scale(collective, &roll_pitch, &lower, &upper);
        // 2. The thrust nearest the demand that fits with that roll and pitch.
        let (thrust_low, thrust_high) = match yaw_priority {
            YawPriority::Kept => thrust_interval(collective, &roll_pitch, roll_pitch_scale, &lower, &upper),
            YawPriority::TradedForThrust => {
                self.thrust_interval_with_free_yaw(&roll_pitch, roll_pitch_scale, &lower, &upper)
            }
        };
        let thrust = thrust_demand.clamp(thrust_low, thrust_high.max(thrust_low));
        // 3. As much yaw as still fits, given up first.
        let base: [f32; 4] = core::array::from_fn(|i| collective[i] * thrust + roll_pitch[i] * roll_pitch_scale);
        let (yaw_offset, yaw_cut) = match yaw_priority {
            YawPriority::Kept => {
                let mut yaw_scale = 1.0f32;
                for i in 0..4 {
                    if yaw[i] > 0.0 && base[i] + yaw[i] > upper[i] {
                        yaw_scale = yaw_scale.min(((upper[i] - base[i]) / yaw[i]).max(0.0));
                    } else if yaw[i] < 0.0 && base[i] + yaw[i] < lower[i] {
                        yaw_scale = yaw_scale.min(((lower[i] - base[i]) / yaw[i]).max(0.0));
                    }
                }
                (core::array::from_fn(|i| yaw[i] * yaw_scale), yaw_scale < 1.0)
            }
            // The yaw torque nearest the demand that fits; at a thrust the
            // collective share cannot carry, zero torque does not fit, so
            // this is the torque that makes the thrust fit.
            YawPriority::TradedForThrust => {
                let (yaw_low, yaw_high) = self.yaw_interval(&base, &lower, &upper);
                let yaw_torque = torque.z.clamp(yaw_low, yaw_high.max(yaw_low));
                let offset: [f32; 4] = core::array::from_fn(|i| self.yaw_per_newton_metre[i] * yaw_torque);
                (offset, yaw_torque != torque.z)
            }
        };

        let mut saturation = MixerSaturation {
            roll_pitch: roll_pitch_scale < 1.0,
            thrust: (thrust - thrust_demand).abs() > 1e-4 * thrust_demand.max(1.0),
            yaw: yaw_cut,
            rotor_at_limit: [false; 4],
        };
        let mut command = [0.0f32; 4];
        let mut achieved_squares = [0.0f32; 4];
        for i in 0..4 {
            let effective = (base[i] + yaw_offset[i]).clamp(lower[i], upper[i]);
            achieved_squares[i] = effective;
            let speed =
                libm::sqrtf(effective / effectiveness[i]).clamp(self.rotor_speed_min_rpm, self.rotor_speed_max_rpm);
            command[i] = if speed.is_finite() { speed } else { self.rotor_speed_min_rpm };
            let margin = 1e-3 * high2;
            saturation.rotor_at_limit[i] =
                effective >= upper[i] - margin || (low2 > 0.0 && effective <= lower[i] + margin * effectiveness[i]);
        }
        MixerOutput { rotor_speed_cmd_rpm: command, achieved: self.inputs_from_squares(&achieved_squares), saturation }
    }

    /// The range of thrust t for which some yaw torque y puts
    /// collective·t + scale·roll_pitch + yaw·y within [lower, upper] on
    /// every rotor `[N]`; empty when low > high. Each rotor bounds y between
    /// two lines in t of the same slope; y exists when every rotor's lower
    /// line lies below every rotor's upper line, one condition on t per pair.
    fn thrust_interval_with_free_yaw(
        &self,
        roll_pitch: &[f32; 4],
        scale: f32,
        lower: &[f32; 4],
        upper: &[f32; 4],
    ) -> (f32, f32) {
        let collective = &self.collective_per_newton;
        let yaw = &self.yaw_per_newton_metre;
        let mut low = 0.0f32;
        let mut high = f32::INFINITY;
        // Rotor i's bounds on y: (room − collective·t)/yaw, with the room to
        // its lower and upper limit swapped where yaw is negative.
        let bounds = |i: usize| {
            let (to_lower, to_upper) = (lower[i] - scale * roll_pitch[i], upper[i] - scale * roll_pitch[i]);
            if yaw[i] > 0.0 { (to_lower, to_upper) } else { (to_upper, to_lower) }
        };
        for i in 0..4 {
            if yaw[i] == 0.0 {
                // A rotor without yaw authority bounds the thrust alone.
                let (to_lower, to_upper) = bounds(i);
                low = low.max(to_lower / collective[i]);
                high = high.min(to_upper / collective[i]);
                continue;
            }
            for j in 0..4 {
                if i == j || yaw[j] == 0.0 {
                    continue;
                }
                // (u_i − c_i t)/y_i ≤ (w_j − c_j t)/y_j, linear in t.
                let (u_i, _) = bounds(i);
                let (_, w_j) = bounds(j);
                let coefficient = collective[j] / yaw[j] - collective[i] / yaw[i];
                let room = w_j / yaw[j] - u_i / yaw[i];
                if coefficient > 0.0 {
                    high = high.min(room / coefficient);
                } else if coefficient < 0.0 {
                    low = low.max(room / coefficient);
                }
            }
        }
        (low, high)
    }

    /// The range of yaw torque y for which base + yaw·y lies within
    /// [lower, upper] on every rotor `[N·m]`; empty when low > high.
    fn yaw_interval(&self, base: &[f32; 4], lower: &[f32; 4], upper: &[f32; 4]) -> (f32, f32) {
        let yaw = &self.yaw_per_newton_metre;
        let mut low = f32::NEG_INFINITY;
        let mut high = f32::INFINITY;
        for i in 0..4 {
            let (a, b) = ((lower[i] - base[i]) / yaw[i], (upper[i] - base[i]) / yaw[i]);
            if yaw[i] > 0.0 {
                (low, high) = (low.max(a), high.min(b));
            } else if yaw[i] < 0.0 {
                (low, high) = (low.max(b), high.min(a));
            }
        }
        (low, high)
    }

    /// Eq. (7): the virtual inputs of (effective) Ω² `[rpm²]`.
    pub fn inputs_from_squares(&self, squares: &[f32; 4]) -> VirtualInputs {
        let m = &self.actuation.matrix;
        let row = |r: usize| (0..4).map(|i| m[r][i] * squares[i]).sum::<f32>();
        VirtualInputs { thrust_n: row(0), torque_body_nm: Vec3::new(row(1), row(2), row(3)) }
    }
}

/// NaN and infinities become zero: the mixer commands nothing it cannot
/// compute.
fn sanitise(value: f32) -> f32 {
    if value.is_finite() { value } else { 0.0 }
}

/// The range of thrust t for which collective·t + scale·roll_pitch lies
/// within [lower, upper] on every rotor; empty when low > high.
fn thrust_interval(
    collective: &[f32; 4],
    roll_pitch: &[f32; 4],
    scale: f32,
    lower: &[f32; 4],
    upper: &[f32; 4],
) -> (f32, f32) {
    let mut low = 0.0f32;
    let mut high = f32::INFINITY;
    for i in 0..4 {
        // Every collective entry is positive: each rotor lifts.
        low = low.max((lower[i] - scale * roll_pitch[i]) / collective[i]);
        high = high.min((upper[i] - scale * roll_pitch[i]) / collective[i]);
    }
    (low, high)
}

/// The largest β in [0, 1] for which the thrust interval is not empty: for
/// every pair of rotors (i, j), (lower_i − β r_i)/c_i ≤ (upper_j − β r_j)/c_j.
fn largest_fitting_scale(collective: &[f32; 4], roll_pitch: &[f32; 4], lower: &[f32; 4], upper: &[f32; 4]) -> f32 {
    let mut scale = 1.0f32;
    for i in 0..4 {
        for j in 0..4 {
            let coefficient = roll_pitch[j] / collective[j] - roll_pitch[i] / collective[i];
            let room = upper[j] / collective[j] - lower[i] / collective[i];
            if coefficient > 0.0 {
                scale = scale.min((room / coefficient).max(0.0));
            }
        }
    }
    scale
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::S500;

    fn mixer() -> Mixer {
        Mixer::new(&S500).expect("s500 mixes")
    }

    fn close(a: VirtualInputs, b: VirtualInputs) -> bool {
        (a.thrust_n - b.thrust_n).abs() < 1e-3 && (a.torque_body_nm - b.torque_body_nm).norm() < 1e-4
    }

    #[test]
    fn within_limits_the_mixer_is_eq8_and_gives_what_was_asked() {
        let demand = VirtualInputs { thrust_n: 16.0, torque_body_nm: Vec3::new(0.1, -0.05, 0.01) };
        let out = mixer().mix(&demand, &[0.0; 4]);
        assert!(close(out.achieved, demand), "{out:?}");
        assert!(!out.saturation.any(), "{out:?}");
    }

    #[test]
    fn the_fault_aware_mixer_restores_the_demand_on_the_damaged_vehicle() {
        // Eq. (25): with 40 % lost on rotor 2, commanding Ω_2²/(1 − 0.4)
        // makes the damaged rotor give the thrust the healthy mixer wanted.
        let demand = VirtualInputs { thrust_n: 15.7, torque_body_nm: Vec3::new(0.02, 0.0, 0.0) };
        let losses = [0.0, 0.4, 0.0, 0.0];
        let out = mixer().mix(&demand, &losses);
        let squares: [f32; 4] = core::array::from_fn(|i| (1.0 - losses[i]) * out.rotor_speed_cmd_rpm[i].powi(2));
        assert!(close(mixer().inputs_from_squares(&squares), demand), "{out:?}");
        // 3106/sqrt(0.6) = 4010 rpm at hover (docs/paper.md, maximum rotor speed).
        assert!((out.rotor_speed_cmd_rpm[1] - 4010.0).abs() < 40.0, "{out:?}");
    }

    #[test]
    fn yaw_is_given_up_first_then_thrust_and_roll_pitch_last() {
        let m = mixer();
        // A yaw demand far beyond authority: roll, pitch and thrust survive.
        let demand = VirtualInputs { thrust_n: 16.0, torque_body_nm: Vec3::new(0.2, 0.1, 1.0) };
        let out = m.mix(&demand, &[0.0; 4]);
        assert!(out.saturation.yaw && !out.saturation.roll_pitch && !out.saturation.thrust, "{out:?}");
        assert!((out.achieved.thrust_n - 16.0).abs() < 1e-3 && (out.achieved.torque_body_nm.x - 0.2).abs() < 1e-4);
        assert!(out.achieved.torque_body_nm.z > 0.0 && out.achieved.torque_body_nm.z < 1.0);
        // Full thrust with a roll demand: thrust gives way, roll is kept.
        let demand = VirtualInputs { thrust_n: 40.0, torque_body_nm: Vec3::new(0.5, 0.0, 0.0) };
        let out = m.mix(&demand, &[0.0; 4]);
        assert!(out.saturation.thrust && !out.saturation.roll_pitch, "{out:?}");
        assert!((out.achieved.torque_body_nm.x - 0.5).abs() < 1e-3, "{out:?}");
        // A roll demand beyond authority: scaled, and the rotors sit at their limits.
        let demand = VirtualInputs { thrust_n: 16.0, torque_body_nm: Vec3::new(5.0, 0.0, 0.0) };
        let out = m.mix(&demand, &[0.0; 4]);
        assert!(out.saturation.roll_pitch && out.saturation.rotor_at_limit[1], "{out:?}");
        for speed in out.rotor_speed_cmd_rpm {
            assert!((0.0..=4500.0).contains(&speed));
        }
    }

    #[test]
    fn beyond_the_yaw_trim_the_thrust_is_had_by_giving_up_yaw() {
        // 60 % lost on rotor 2: a roll-balanced trim keeps (1 − f)Ω² of
        // rotors 2 and 4 at most 0.4 × 2.1 = 0.84 hover Ω², so eq. (8)'s
        // collective share gives at most 84 % of the weight.
        let m = mixer();
        let losses = [0.0, 0.6, 0.0, 0.0];
        let weight_n = S500.weight_n();
        let demand = VirtualInputs { thrust_n: weight_n, torque_body_nm: Vec3::new(0.01, -0.02, 0.0) };
        let kept = m.mix(&demand, &losses);
        assert!(kept.saturation.thrust && kept.achieved.thrust_n < 0.85 * weight_n, "{kept:?}");
        assert_eq!(kept, m.mix_with(&demand, &losses, YawPriority::Kept));
        // Rotors 1 and 3 carry 1.16 hover Ω² each instead: the weight, the
        // roll and pitch asked for, and a yaw torque of the drag left over,
        // 0.64 hover Ω² of one rotor's 0.0813 N·m, about 0.052 N·m.
        let traded = m.mix_with(&demand, &losses, YawPriority::TradedForThrust);
        assert!(!traded.saturation.thrust && !traded.saturation.roll_pitch && traded.saturation.yaw, "{traded:?}");
        let achieved = traded.achieved;
        assert!((achieved.thrust_n - weight_n).abs() < 1e-3 * weight_n, "{traded:?}");
        assert!((achieved.torque_body_nm.x - 0.01).abs() < 1e-4 && (achieved.torque_body_nm.y + 0.02).abs() < 1e-4);
        assert!((achieved.torque_body_nm.z.abs() - 0.052).abs() < 0.003, "{traded:?}");
        // What the thrust leaves of a yaw demand is still given.
        let light = VirtualInputs { thrust_n: 0.7 * weight_n, torque_body_nm: Vec3::new(0.0, 0.0, 0.02) };
        let out = m.mix_with(&light, &losses, YawPriority::TradedForThrust);
        assert!(!out.saturation.any() && (out.achieved.torque_body_nm.z - 0.02).abs() < 1e-4, "{out:?}");
    }

    #[test]
    fn nonsense_demands_give_finite_commands_within_limits() {
        let m = mixer();
        for demand in [
            VirtualInputs { thrust_n: f32::NAN, torque_body_nm: Vec3::new(f32::INFINITY, 0.0, -1.0) },
            VirtualInputs { thrust_n: -5.0, torque_body_nm: Vec3::zeros() },
            VirtualInputs { thrust_n: 1e30, torque_body_nm: Vec3::new(1e30, -1e30, 1e30) },
        ] {
            for losses in [[0.0; 4], [f32::NAN, 2.0, -1.0, 0.5]] {
                for priority in [YawPriority::Kept, YawPriority::TradedForThrust] {
                    let out = m.mix_with(&demand, &losses, priority);
                    let speeds = out.rotor_speed_cmd_rpm;
                    assert!(speeds.iter().all(|s| s.is_finite() && (0.0..=4500.0).contains(s)), "{out:?}");
                }
            }
        }
    }
}
