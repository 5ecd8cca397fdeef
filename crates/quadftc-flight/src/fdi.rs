//! Fault detection and identification, section 4.4: the jump of the
//! estimated roll and pitch rates over one control period, tested against
//! thresholds (2 °/s by default) while the previous change of the control
//! input was small, matched against the signature table derived from the
//! vehicle model (Table 2), the loss estimated by eq. (27), latched, and
//! handed to the fault-aware mixer after a configurable delay (Fig. 8).
//!
//! One refinement over the paper's bare Δp, Δq: the part of the jump that
//! the commanded rotor speeds explain (through a model of the motors' lag)
//! and a slowly tracked baseline are subtracted first. At hover this changes
//! nothing; during maneuvers it keeps the controller's own rate changes, and
//! a small loss the robust rate loop already absorbs (section 5.1), from
//! looking like a new fault.

use crate::math::Vec3;
use crate::rate_loop::rigid_body_coupling_radps2;
use crate::vehicle::{Actuation, VehicleModel};

/// Settings of the detector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FdiConfig {
    /// Whether the detector runs at all (Fig. 5 flies without it).
    pub enabled: bool,
    /// p_threshold and q_threshold of section 4.4 `[rad/s]`. 2 °/s, the
    /// paper's value: above the rate noise (the difference of two gyro
    /// samples of 0.2 °/s has σ ≈ 0.28 °/s, so 7σ) and below the jump of a
    /// 10 % loss (2.5 °/s); a 5 % loss (1.3 °/s) is left to the rate loop.
    pub rate_jump_threshold_radps: [f32; 2],
    /// u_φ,threshold and u_θ,threshold: the largest change of the commanded
    /// roll and pitch torque over the previous period for which a jump is
    /// still blamed on a rotor `[N·m]`. The motor model already explains
    /// the rate change a command causes, so this gate only has to catch
    /// commands too abrupt for that model to be trusted: 0.15 N·m, the
    /// torque of a 16 % thrust step on one arm. A much tighter gate would
    /// blind the detector whenever a GPS fix moves the position estimate and
    /// steps the torque command, and a fault at a whole second always
    /// coincides with a 5 Hz fix.
    pub torque_change_threshold_nm: [f32; 2],
    /// Time from detection to the identified loss being used by the mixer
    /// `[s]`. Zero is the paper's normal case (identified at t_f + T_s);
    /// Fig. 8's delays of 0.05 and 0.1 s after the fault are 0.04 and 0.09.
    pub identification_hold_s: f32,
    /// Time after start-up before the detector tests anything, so the
    /// estimator and the baseline have settled `[s]`.
    pub warm_up_s: f32,
    /// Time constant of the baseline tracked out of the residual `[s]`.
    pub baseline_time_constant_s: f32,
    /// Fraction of the weight the thrust must exceed for the test to run:
    /// on the ground the contact, not a rotor, sets the rates.
    pub min_thrust_fraction: f32,
    /// Periods after the detection over which the loss estimate is refined:
    /// each one measures the loss again from the rate change the model,
    /// with the current estimate, fails to explain, and the estimates are
    /// averaged. Eq. (27) alone rests on one difference of two noisy gyro
    /// samples (σ ≈ 0.011 in f̂); ten of them bring it to about 0.004.
    pub refinement_periods: u32,
    /// A refinement step that disagrees with the estimate by more than this
    /// is ignored (a gust, a touchdown) `[-]`.
    pub refinement_gate: f32,
}

impl Default for FdiConfig {
    fn default() -> Self {
        let two_deg = 2.0f32.to_radians();
        FdiConfig {
            enabled: true,
            rate_jump_threshold_radps: [two_deg, two_deg],
            torque_change_threshold_nm: [0.15, 0.15],
            identification_hold_s: 0.0,
            warm_up_s: 1.0,
            baseline_time_constant_s: 0.5,
            min_thrust_fraction: 0.5,
            refinement_periods: 9,
            refinement_gate: 0.15,
        }
    }
}

/// A latched identification.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Identification {
    /// The faulty rotor, 1 to 4.
    pub rotor: u8,
    /// Its estimated loss f̂, in [0, 0.95]: eq. (27) at the detection, then
    /// refined (see [`FdiConfig::refinement_periods`]).
    pub loss: f32,
    /// The loss eq. (27) gave from the detecting jump alone.
    pub loss_at_detection: f32,
    /// How many rate changes the estimate averages (1 at the detection).
    pub samples: u32,
    /// Flight time of the detection `[s]`.
    pub detected_at_s: f32,
}

/// The detector's report at one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FdiStatus {
    /// The latched identification, once there is one.
    pub identification: Option<Identification>,
    /// True once the identified loss is handed to the mixer.
    pub applied: bool,
    /// The tested jump `[Δp, Δq]` after the model and baseline are
    /// subtracted `[rad/s]`.
    pub rate_jump_radps: [f32; 2],
    /// True when a jump crossed a threshold but the previous Δu was too
    /// large for it to be blamed on a rotor.
    pub gated_by_input: bool,
    /// True when a jump crossed a threshold but matched no single rotor.
    pub unexplained_jump: bool,
    /// Latched once a second jump crossed a threshold, with a quiet input,
    /// after the identified loss was in the model: a second faulty rotor,
    /// which the single-fault identification (and mixer) cannot handle.
    pub second_fault: bool,
}

/// Time after an identification before a second fault is looked for: the
/// recovery from the first, with the mixer compensating it, must be over `[s]`.
const SECOND_FAULT_SETTLE_S: f32 = 1.0;

/// Periods over which a second jump must persist to count.
const SECOND_FAULT_CONFIRM_PERIODS: u32 = 10;

/// The jump each rotor's loss causes per unit loss: `table[i]` is
/// `[Δp, Δq]` `[rad/s]` over one period `period_s` when rotor i + 1, giving
/// `thrust_n`, loses all its thrust (eq. 26 with k_i = 1 − f_i).
pub fn signature_per_unit_loss(vehicle: &VehicleModel, thrust_n: [f32; 4], period_s: f32) -> [[f32; 2]; 4] {
    core::array::from_fn(|i| {
        let torque = vehicle.torque_per_thrust_m(i) * (-thrust_n[i] * period_s);
        [torque.x / vehicle.inertia_kgm2.x, torque.y / vehicle.inertia_kgm2.y]
    })
}

/// Table 2 derived from the model: for each rotor and each loss in
/// `losses`, the `[Δp, Δq]` jump at hover (each rotor giving W/4) `[rad/s]`.
pub fn hover_signature_table<const N: usize>(
    vehicle: &VehicleModel,
    losses: [f32; N],
    period_s: f32,
) -> [[[f32; 2]; N]; 4] {
    let unit = signature_per_unit_loss(vehicle, [vehicle.hover_thrust_per_rotor_n(); 4], period_s);
    core::array::from_fn(|rotor| core::array::from_fn(|k| [unit[rotor][0] * losses[k], unit[rotor][1] * losses[k]]))
}

/// The detector's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FaultDetector {
    /// Modelled rotor speeds, eq. (5) run on the commands `[rpm]`; `None`
    /// until the first command.
    rotor_speed_model_rpm: Option<[f32; 4]>,
    /// The command sent at the previous step `[rpm]`.
    previous_command_rpm: [f32; 4],
    /// The roll/pitch torque demands of the last two steps `[N·m]`.
    previous_torque_nm: [[f32; 2]; 2],
    /// Body rates at the previous step `[rad/s]`.
    previous_rates_radps: Option<Vec3>,
    /// Mean of the residual, tracked slowly `[rad/s]`.
    baseline_radps: [f32; 2],
    elapsed_s: f32,
    identification: Option<Identification>,
    hold_remaining_s: f32,
    /// The second-fault monitor's own slow baseline (the first one stops
    /// at the identification, and the reported jump with it) `[rad/s]`.
    second_baseline_radps: [f32; 2],
    /// Time since the identification `[s]`.
    since_identification_s: f32,
    /// An open confirmation window: periods so far and the summed residual `[rad/s]`.
    second_window: Option<(u32, [f32; 2])>,
    second_fault: bool,
}

/// Rotor speeds over one period, from the motor model.
struct PeriodRotors {
    /// Thrust each rotor would give undamaged, b·Ω̄² `[N]`.
    nominal_thrust_n: [f32; 4],
    /// Roll and pitch torque from the rotors with the modelled losses
    /// (the detector tests p and q only, so yaw is left at zero) `[N·m]`.
    torque_nm: Vec3,
}

impl FaultDetector {
    /// One step, with the estimated body rates at this instant. Call
    /// [`FaultDetector::command_sent`] after mixing.
    pub fn update(
        &mut self,
        config: &FdiConfig,
        vehicle: &VehicleModel,
        actuation: &Actuation,
        angular_velocity_body_radps: Vec3,
        estimate_valid: bool,
        dt_s: f32,
    ) -> FdiStatus {
        let mut status = FdiStatus { identification: self.identification, ..FdiStatus::default() };
        let previous_rates = self.previous_rates_radps;
        self.previous_rates_radps = angular_velocity_body_radps.is_finite().then_some(angular_velocity_body_radps);
        // Flight time of this instant: the detector is updated once per step from t = 0.
        let now_s = self.elapsed_s;
        self.elapsed_s += dt_s;
        let Some(model_rpm) = self.rotor_speed_model_rpm else {
            return status;
        };

        let rotors = self.advance_motor_model(vehicle, actuation, model_rpm, dt_s);

        let Some(previous_rates) = previous_rates else {
            return status;
        };
        if !config.enabled {
            return status;
        }

        // Residual: the measured change of the rates minus what the modelled
        // rotor torque and the rigid body explain, minus the slow baseline.
        let predicted = (rotors.torque_nm.component_div(vehicle.inertia_kgm2)
            + rigid_body_coupling_radps2(previous_rates, vehicle.inertia_kgm2))
            * dt_s;
        let measured = angular_velocity_body_radps - previous_rates;
        let raw = [measured.x - predicted.x, measured.y - predicted.y];
        let jump = [raw[0] - self.baseline_radps[0], raw[1] - self.baseline_radps[1]];
        status.rate_jump_radps = jump;
        if !(jump[0].is_finite() && jump[1].is_finite()) {
            self.tick_hold(dt_s, &mut status);
            return status;
        }
        let thrust_n = rotors.nominal_thrust_n;
        let total_thrust: f32 = thrust_n.iter().sum();
        let armed = estimate_valid
            && now_s >= config.warm_up_s
            && total_thrust > config.min_thrust_fraction * vehicle.weight_n();
        if let Some(identification) = &mut self.identification {
            if identification.samples <= config.refinement_periods {
                refine(identification, vehicle, &rotors, dt_s, jump, config.refinement_gate);
            }
            status.identification = Some(*identification);
            let rotor = usize::from(identification.rotor.clamp(1, 4)) - 1;
            let signature = signature_per_unit_loss(vehicle, thrust_n, dt_s)[rotor];
            self.watch_for_second_fault(config, raw, signature, armed, dt_s);
            self.since_identification_s += dt_s;
            status.second_fault = self.second_fault;
            self.tick_hold(dt_s, &mut status);
            return status;
        }
        let [p_threshold, q_threshold] = config.rate_jump_threshold_radps;
        let crossed = libm::fabsf(jump[0]) > p_threshold || libm::fabsf(jump[1]) > q_threshold;
        if armed && crossed {
            let [older, newer] = self.previous_torque_nm;
            let input_quiet = libm::fabsf(newer[0] - older[0]) < config.torque_change_threshold_nm[0]
                && libm::fabsf(newer[1] - older[1]) < config.torque_change_threshold_nm[1];
            if !input_quiet {
                status.gated_by_input = true;
            } else if let Some((rotor, loss)) =
                identify(vehicle, thrust_n, dt_s, jump, config.rate_jump_threshold_radps)
            {
                let identification = Identification {
                    rotor: rotor as u8 + 1,
                    loss,
                    loss_at_detection: loss,
                    samples: 1,
                    detected_at_s: now_s,
                };
                self.identification = Some(identification);
                self.hold_remaining_s = config.identification_hold_s;
                status.identification = Some(identification);
                self.tick_hold(0.0, &mut status);
                return status;
            } else {
                status.unexplained_jump = true;
            }
        }
        // The baseline follows only what is not a jump, so a fault is never
        // absorbed before it is tested.
        if !crossed {
            let alpha = (dt_s / config.baseline_time_constant_s.max(dt_s)).clamp(0.0, 1.0);
            self.baseline_radps[0] += (raw[0] - self.baseline_radps[0]) * alpha;
            self.baseline_radps[1] += (raw[1] - self.baseline_radps[1]) * alpha;
        }
        status
    }

    /// After an identification: the same jump test on the residual (which
    /// now models the identified loss) against a baseline of its own, once
    /// the recovery has settled ([`SECOND_FAULT_SETTLE_S`]). A crossing
    /// with a quiet input and enough thrust opens a confirmation window: a
    /// second faulty rotor leaves the residual offset by its jump every
    /// period (the model does not know it), a maneuver or a gust does not,
    /// so the mean residual over [`SECOND_FAULT_CONFIRM_PERIODS`] must stay
    /// beyond half the threshold, and not along the identified rotor's own
    /// signature (`signature`, per unit loss), for the second fault to latch.
    fn watch_for_second_fault(
        &mut self,
        config: &FdiConfig,
        raw: [f32; 2],
        signature: [f32; 2],
        armed: bool,
        dt_s: f32,
    ) {
        let jump = [raw[0] - self.second_baseline_radps[0], raw[1] - self.second_baseline_radps[1]];
        let [p_threshold, q_threshold] = config.rate_jump_threshold_radps;
        let crossed = libm::fabsf(jump[0]) > p_threshold || libm::fabsf(jump[1]) > q_threshold;
        let settled = self.since_identification_s >= SECOND_FAULT_SETTLE_S;
        if let Some((periods, sum)) = &mut self.second_window {
            *periods += 1;
            sum[0] += jump[0];
            sum[1] += jump[1];
            if *periods >= SECOND_FAULT_CONFIRM_PERIODS {
                let n = *periods as f32;
                let mean = [sum[0] / n, sum[1] / n];
                // What the identified rotor's signature explains is its loss
                // misjudged, not a second rotor: only the rest counts.
                let norm2 = signature[0] * signature[0] + signature[1] * signature[1];
                let along = if norm2 > 0.0 { (mean[0] * signature[0] + mean[1] * signature[1]) / norm2 } else { 0.0 };
                let rest = [mean[0] - along * signature[0], mean[1] - along * signature[1]];
                self.second_fault |=
                    libm::fabsf(rest[0]) > 0.5 * p_threshold || libm::fabsf(rest[1]) > 0.5 * q_threshold;
                self.second_window = None;
            }
            // The baseline waits for the verdict.
            return;
        }
        let [older, newer] = self.previous_torque_nm;
        let input_quiet = libm::fabsf(newer[0] - older[0]) < config.torque_change_threshold_nm[0]
            && libm::fabsf(newer[1] - older[1]) < config.torque_change_threshold_nm[1];
        if settled && armed && crossed && input_quiet {
            self.second_window = Some((0, [0.0; 2]));
            return;
        }
        // During the recovery the baseline is the residual itself, so the
        // first fault's transient is not held against a second; after it,
        // it follows slowly what is not a jump.
        let rate = if settled { dt_s / config.baseline_time_constant_s.max(dt_s) } else { 1.0 };
        if !crossed || !settled {
            for axis in 0..2 {
                self.second_baseline_radps[axis] +=
                    (raw[axis] - self.second_baseline_radps[axis]) * rate.clamp(0.0, 1.0);
            }
        }
    }

    /// Runs eq. (5) over the last period for the command that was held, and
    /// returns the rotors' nominal thrust and modelled torque over it.
    fn advance_motor_model(
        &mut self,
        vehicle: &VehicleModel,
        actuation: &Actuation,
        model_rpm: [f32; 4],
        dt_s: f32,
    ) -> PeriodRotors {
        // A first-order lag solved exactly for a held command; its mean
        // speed over the period gives the torque.
        let tau = vehicle.motor_time_constant_s;
        let decay = libm::expf(-dt_s / tau);
        let mean_weight = if dt_s > 0.0 { tau / dt_s * (1.0 - decay) } else { 1.0 };
        let losses = self.modelled_losses();
        let mut effective_squares = [0.0f32; 4];
        let mut nominal_thrust_n = [0.0f32; 4];
        let mut next_model = [0.0f32; 4];
        for i in 0..4 {
            let command = self.previous_command_rpm[i];
            let mean = command + (model_rpm[i] - command) * mean_weight;
            next_model[i] = command + (model_rpm[i] - command) * decay;
            nominal_thrust_n[i] = vehicle.thrust_coefficient * mean * mean;
            effective_squares[i] = (1.0 - losses[i]) * mean * mean;
        }
        self.rotor_speed_model_rpm = Some(next_model);
        let m = &actuation.matrix;
        let torque_nm = Vec3::new(
            (0..4).map(|i| m[1][i] * effective_squares[i]).sum::<f32>(),
            (0..4).map(|i| m[2][i] * effective_squares[i]).sum::<f32>(),
            0.0,
        );
        PeriodRotors { nominal_thrust_n, torque_nm }
    }

    /// Counts down the identification delay; reports whether the loss is
    /// now handed to the mixer.
    fn tick_hold(&mut self, dt_s: f32, status: &mut FdiStatus) {
        if self.identification.is_some() {
            if self.hold_remaining_s > 0.0 {
                self.hold_remaining_s -= dt_s;
            }
            // Half a period of slack: the hold is counted in f32 steps.
            status.applied = self.hold_remaining_s <= 0.5 * dt_s.max(1e-6);
        }
    }

    /// Records what was commanded this step: the rotor speeds (for the
    /// motor model) and the roll/pitch torque demand (for the Δu gate).
    pub fn command_sent(&mut self, rotor_speed_cmd_rpm: [f32; 4], torque_demand_nm: Vec3) {
        if self.rotor_speed_model_rpm.is_none() {
            // Nothing is known of the motors before the first command; assume
            // they already turn at it.
            self.rotor_speed_model_rpm = Some(rotor_speed_cmd_rpm);
        }
        self.previous_command_rpm = rotor_speed_cmd_rpm;
        let [_, newer] = self.previous_torque_nm;
        self.previous_torque_nm = [newer, [torque_demand_nm.x, torque_demand_nm.y]];
    }

    /// The losses the mixer should compensate now: the identified one once
    /// its delay has passed, zero elsewhere.
    pub fn applied_losses(&self) -> [f32; 4] {
        if self.hold_remaining_s <= 1e-6 { self.modelled_losses() } else { [0.0; 4] }
    }

    /// The losses the detector's own model of the vehicle assumes: the
    /// identified one from the moment of detection, whether or not the
    /// mixer uses it yet.
    fn modelled_losses(&self) -> [f32; 4] {
        let mut losses = [0.0f32; 4];
        if let Some(identification) = self.identification
            && (1..=4).contains(&identification.rotor)
        {
            losses[identification.rotor as usize - 1] = identification.loss;
        }
        losses
    }

    /// The modelled rotor speeds `[rpm]` (zero before the first command).
    pub fn rotor_speed_model_rpm(&self) -> [f32; 4] {
        self.rotor_speed_model_rpm.unwrap_or([0.0; 4])
    }
}

/// One refinement step: the residual left with the current estimate in the
/// model is a further loss δf along the identified rotor's signature; the
/// estimate becomes the running mean of f̂ + δf over the samples.
fn refine(
    identification: &mut Identification,
    vehicle: &VehicleModel,
    rotors: &PeriodRotors,
    period_s: f32,
    residual: [f32; 2],
    gate: f32,
) {
    let rotor = identification.rotor as usize - 1;
    let s = signature_per_unit_loss(vehicle, rotors.nominal_thrust_n, period_s)[rotor.min(3)];
    let norm2 = s[0] * s[0] + s[1] * s[1];
    if !(norm2 > 0.0) {
        return;
    }
    let further = (residual[0] * s[0] + residual[1] * s[1]) / norm2;
    if !(libm::fabsf(further) <= gate) {
        return;
    }
    identification.samples += 1;
    let mean = identification.loss + further / identification.samples as f32;
    identification.loss = mean.clamp(0.0, 0.95);
}

/// Matches a jump against every rotor's signature: the rotor whose
/// signature explains most of the jump, with a positive loss (eq. 27:
/// f = projection of the jump on the signature), and nothing left over on
/// either axis above its threshold. `None` when no rotor fits.
fn identify(
    vehicle: &VehicleModel,
    thrust_n: [f32; 4],
    period_s: f32,
    jump: [f32; 2],
    thresholds: [f32; 2],
) -> Option<(usize, f32)> {
    let signatures = signature_per_unit_loss(vehicle, thrust_n, period_s);
    let mut best: Option<(usize, f32, f32)> = None;
    for (rotor, s) in signatures.iter().enumerate() {
        let norm2 = s[0] * s[0] + s[1] * s[1];
        if !(norm2 > 0.0) {
            continue;
        }
        let loss = (jump[0] * s[0] + jump[1] * s[1]) / norm2;
        let explained = loss * libm::sqrtf(norm2);
        let left = [jump[0] - loss * s[0], jump[1] - loss * s[1]];
        let consistent = loss > 0.0 && libm::fabsf(left[0]) < thresholds[0] && libm::fabsf(left[1]) < thresholds[1];
        if consistent && best.is_none_or(|(_, _, e)| explained > e) {
            best = Some((rotor, loss, explained));
        }
    }
    best.map(|(rotor, loss, _)| (rotor, loss.clamp(0.0, 0.95)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::S500;

    #[test]
    fn the_hover_signatures_are_the_hand_computed_jumps() {
        // PAPER-NOTES: 25.65·f °/s on p for rotors 2/4, 24.72·f °/s on q for 1/3.
        let table = hover_signature_table(&S500, [0.1, 0.5], 0.01);
        let deg = |x: f32| x.to_degrees();
        assert!((deg(table[1][0][0]) + 2.565).abs() < 0.005, "rotor 2 lowers p: {:?}", table[1]);
        assert!((deg(table[3][1][0]) - 12.82).abs() < 0.02, "rotor 4 raises p: {:?}", table[3]);
        assert!((deg(table[0][0][1]) - 2.472).abs() < 0.005, "rotor 1 raises q: {:?}", table[0]);
        assert!((deg(table[2][1][1]) + 12.36).abs() < 0.02, "rotor 3 lowers q: {:?}", table[2]);
        assert_eq!(table[0][0][0], 0.0);
    }

    #[test]
    fn each_rotors_jump_is_identified_with_its_loss() {
        let thrust = [S500.hover_thrust_per_rotor_n(); 4];
        let unit = signature_per_unit_loss(&S500, thrust, 0.01);
        let thresholds = FdiConfig::default().rate_jump_threshold_radps;
        for rotor in 0..4 {
            for loss in [0.1f32, 0.3, 0.5] {
                let jump = [unit[rotor][0] * loss, unit[rotor][1] * loss];
                let (found, estimate) = identify(&S500, thrust, 0.01, jump, thresholds).expect("identified");
                assert_eq!(found, rotor);
                assert!((estimate - loss).abs() < 1e-5);
            }
        }
        // A jump on both axes at once is no single rotor of the + layout.
        let both = [unit[1][0] * 0.4, unit[0][1] * 0.4];
        assert_eq!(identify(&S500, thrust, 0.01, both, thresholds), None);
    }
}
