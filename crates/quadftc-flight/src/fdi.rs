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
//!
//! Two more, for a model that is not the vehicle (docs/paper.md, "The
//! detector under them"): each threshold is widened by what a wrong control
//! effectiveness leaves of the controller's own rate changes
//! ([`FdiConfig::effectiveness_uncertainty`]), and once the recovery is
//! over the loss is measured again in trim, where b, I and the arm cancel
//! (the trim check, `check_trim`).
//!
//! Two faulty rotors (for which the emergency logic decides the safe crash,
//! docs/paper.md "Controllability") are found in two ways. Two rotors failing in
//! the same period give a jump that is the sum of their signatures; eq. (26)
//! written for every rotor makes it a linear system, so the jump is
//! decomposed on each pair of rotors whose signatures are not parallel, and
//! the pair with two positive losses is identified (in the "+" layout a roll
//! rotor and a pitch rotor, and only one such pair fits a jump). A second
//! rotor failing later is found by the second-fault monitor, which keeps
//! testing the residual once the first loss is in the model.
//!
//! Two opposite rotors (1 and 3, or 2 and 4) failing in the same period
//! cancel in Δp, Δq when their losses are equal, and unequal ones look like
//! one rotor losing the difference: their roll/pitch signatures are
//! opposite. They share a spin direction, so the loss shows in two other
//! channels with magnitudes set by the same sum Σ f_i·b·Ω_i² (docs/paper.md,
//! "Two opposite rotors in one period"): the accelerometer's vertical
//! channel against the thrust model, eq. (1) along body z,
//! a_z − b·Σ Ω_i²/m = −Σ f_i·b·Ω_i²/m, and the yaw rate against eq. (2)'s
//! third row, whose drag torque loses Σ spin_i·d·f_i·Ω_i². The opposite-pair
//! watch (`OppositeWatch`) opens on a vertical drop beyond
//! [`VERTICAL_JUMP_THRESHOLD_MPS2`], sums the three residuals over
//! `OPPOSITE_CONFIRM_PERIODS` control periods, solves the vertical and the pair's
//! roll/pitch axis for the two losses, and takes the pair only when the yaw
//! residual agrees in sign and size: that picks the pair (1 and 3 spin one
//! way, 2 and 4 the other) and refuses what moves the vertical alone (a
//! gust, an unmodelled thrust change, the lift-off). It runs before any
//! identification, and for those periods after a single
//! rotor's, whose opposite may have gone with it.

use crate::math::{AllFinite, Vec3};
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
    /// Relative uncertainty of the control effectiveness the model assumes
    /// (b·l/I per axis) `[-]`: each threshold is raised by this times the
    /// predicted rate change's departure from its slow mean, the part of
    /// the residual a wrong b or I leaves (the baseline takes the mean).
    /// 0.25 covers ±10 % on b and on each inertia ((1.1/0.9) − 1 = 0.22);
    /// at hover the predicted change hardly moves, so a fault's jump meets
    /// the bare threshold.
    pub effectiveness_uncertainty: f32,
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
            effectiveness_uncertainty: 0.25,
        }
    }
}

/// Largest loss the detector reports: the whole rotor (the propeller
/// gone). A tighter clamp (0.95 before) read a lost propeller as 0.95, and
/// a relaxed hover derived for it counted on thrust that is not there; the
/// mixer bounds what it compensates itself ([`crate::mixer::MAX_COMPENSATED_LOSS`]).
pub const MAX_IDENTIFIED_LOSS: f32 = 1.0;

/// A latched identification.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Identification {
    /// The faulty rotor, 1 to 4.
    pub rotor: u8,
    /// Its estimated loss f̂, in [0, 1] ([`MAX_IDENTIFIED_LOSS`]): eq. (27) at the detection, then
    /// refined (see [`FdiConfig::refinement_periods`]).
    pub loss: f32,
    /// The loss eq. (27) gave from the detecting jump alone (for a pair,
    /// from the residual over the periods that confirmed it).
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
    /// True when a jump crossed a threshold but matched no single rotor
    /// and no pair of rotors.
    pub unexplained_jump: bool,
    /// Latched once a second faulty rotor is confirmed: a lasting residual
    /// after the identified loss was in the model, or the second rotor of a
    /// pair identified together once its refined loss stayed at least
    /// [`SECOND_ROTOR_MIN_LOSS`]. The emergency logic then decides the
    /// safe crash.
    pub second_fault: bool,
    /// The second faulty rotor, once one is found; its loss is handed to the
    /// mixer with the first (eq. 25 applies per rotor). A rotor found with
    /// the first in the same jump is reported at once and confirmed by
    /// `second_fault` after the refinement, or dropped.
    pub second_rotor: Option<SecondRotor>,
}

/// A second faulty rotor.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SecondRotor {
    /// The rotor, 1 to 4.
    pub rotor: u8,
    /// Its estimated loss f̂, in [0, 1] ([`MAX_IDENTIFIED_LOSS`]): from the decomposition of the
    /// jump on the pair's signatures (eq. 27 for two rotors), then refined
    /// with the first; or the mean residual of the monitor's window.
    pub loss: f32,
}

/// Time after an identification before a second fault is looked for: the
/// recovery from the first, with the mixer compensating it, must be over `[s]`.
const SECOND_FAULT_SETTLE_S: f32 = 1.0;

/// When the trim check starts, after the identification `[s]`: the
/// recovery is over (the rates settle within about 0.6 s of a 50 % loss
/// with ±10 % model errors), so the rotors hold the vehicle in trim.
const TRIM_CHECK_START_S: f32 = 1.0;

/// Periods the trim check averages: 1 s at 100 Hz, bringing the gyro
/// noise in one period's loss (σ ≈ 0.011) to about 0.001.
const TRIM_CHECK_PERIODS: u32 = 100;

/// Smallest correction the trim check applies `[-]`: ten times its noise,
/// so that with an exact model in still air (where eq. 27 and the
/// refinement already land within about 0.004) the estimate is left as it
/// is, and with it section 5's golden traces.
const TRIM_CHECK_DEADBAND: f32 = 0.01;

/// Largest correction the trim check applies `[-]`: the model errors it
/// absorbs (±10 % on b and each inertia move a 0.5 loss by about 0.1) stay
/// well under it; anything beyond is no trim (a maneuver, a touchdown).
const TRIM_CHECK_MAX: f32 = 0.25;

/// Largest yaw rate at which the trim check runs `[rad/s]`: the yaw-keeping
/// law holds r near zero (its maneuvers turn at most a few tenths of a
/// rad/s), while a relaxed hover spins up to 20-23 rad/s. The spin-up,
/// within the check's window, is no trim (the body's and the rotors'
/// angular momentum still change, the rotors' speeds with them), and what
/// it leaves along the lost rotor's signature read a propeller gone as
/// 0.82-0.94 one after the other (docs/paper.md); beyond this rate the
/// check ends undecided and the refined eq. (27) stands.
const TRIM_CHECK_MAX_YAW_RATE_RADPS: f32 = 3.0;

/// Periods over which a second jump must persist to count.
const SECOND_FAULT_CONFIRM_PERIODS: u32 = 10;

/// Periods over which a second rotor the monitor latched is measured again
/// with its loss in the model: its window's mean residual over the
/// signature at the rotor's last speed misreads a propeller gone in a
/// relaxed hover's spin as 0.74-0.83, the controller moving that rotor's
/// speed through the window; a least-squares fit over each period's own
/// signature does not depend on it.
const SECOND_REFINEMENT_PERIODS: u32 = 20;

/// Periods after a jump that only a pair of rotors explains over which the
/// residual must stay there for the pair to be identified. A single rotor
/// is identified on its jump (section 4.4), but in the "+" layout every
/// quadrant of (Δp, Δq) belongs to a roll-pitch pair, so a one-period kick
/// on both axes (a gust) would match one: a lost rotor leaves its torque
/// missing every period, a kick does not. Two periods of gyro noise average
/// to 0.2 °/s, a tenth of the threshold.
const PAIR_CONFIRM_PERIODS: u32 = 2;

/// The vertical drop that opens the opposite-pair watch `[m/s²]`: the
/// accelerometer's body-z specific force below the thrust model (eq. 1
/// along body z) by more than this, against its slow baseline. A fifth of
/// one rotor's hover thrust over the mass (W/4/m = 2.45 m/s² per unit
/// loss), 17 σ of the accelerometer's 0.03 m/s² noise; a single rotor
/// losing that much crosses the rate threshold first (0.08 of a loss), so
/// the watch is what finds two opposite rotors whose rate jumps cancel.
pub const VERTICAL_JUMP_THRESHOLD_MPS2: f32 = 0.5;

/// Periods the opposite-pair watch sums before it decides. The rate
/// residuals telescope (their sum is one difference of two gyro samples,
/// σ ≈ 0.28 °/s) while the yaw signal of two rotors gone grows by about
/// 3.3 °/s each period; the vertical mean of four samples is known to
/// 0.015 m/s², 0.006 of a loss. The vehicle falls for these 40 ms with
/// half its thrust gone: 0.2 m/s, a centimetre.
const OPPOSITE_CONFIRM_PERIODS: u32 = 4;

/// The smallest loss each rotor of an opposite pair must show `[-]`: the
/// vertical channel and the roll/pitch axis measure a single rotor's loss
/// with the thrust coefficient's and the inertia's errors in different
/// ratios (±10 % on each leaves up to 0.05 of a whole loss on the opposite
/// rotor), five times that is no misjudgment. Smaller equal losses leave the
/// vehicle balanced on its four rotors (the two faulty ones spin faster, and
/// eq. 9 scales their thrust and drag torque alike).
const OPPOSITE_MIN_LOSS: f32 = 0.25;

/// How far the yaw residual may miss the one the pair's two losses predict,
/// as a share of it `[-]`: the drag coefficient d is the least known of
/// the model's figures (docs/paper.md), and a gust or a lift-off that moves
/// the vertical alone leaves no yaw jump at all, missing by the whole.
const OPPOSITE_YAW_TOLERANCE: f32 = 0.5;

/// The smallest loss a second rotor must show for it to count `[-]`: a
/// residual along minus the identified rotor's signature worth more than
/// this is the opposite rotor, and a rotor identified together with the
/// first is kept only if its refined loss is at least this.
///
/// 0.04 is ten times the σ of the refined loss (about 0.004, see
/// [`FdiConfig::refinement_periods`]) and half the loss whose jump is the
/// 2 °/s threshold at hover (2 / 24.7 ≈ 0.08), so a second rotor that
/// crossed the threshold clears it by a factor of two. What must stay below
/// it: a one-period transient taken for a loss f ≤ the refinement gate
/// (0.15) is refined down to f/10 ≤ 0.015 over the ten samples, and a gust
/// over the monitor's window counts with its rate change after the
/// crossing divided by ten periods: a gust of 2.5 °/s per period for four
/// periods leaves 0.75 °/s, 0.03 of loss.
pub const SECOND_ROTOR_MIN_LOSS: f32 = 0.04;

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
    /// Mean of the predicted rate change, tracked as slowly `[rad/s]`.
    predicted_mean_radps: [f32; 2],
    elapsed_s: f32,
    identification: Option<Identification>,
    hold_remaining_s: f32,
    /// The second-fault monitor's own slow baseline (the first one stops
    /// at the identification, and the reported jump with it) `[rad/s]`.
    second_baseline_radps: [f32; 2],
    /// Time since the identification `[s]`.
    since_identification_s: f32,
    /// An open confirmation window of the second-fault monitor.
    second_window: Option<SecondFaultWindow>,
    second_fault: bool,
    second_rotor: Option<SecondRotor>,
    /// The refinement of a second rotor the monitor latched: Σ residual·s,
    /// Σ|s|² over its periods (s its signature per unit loss) and their
    /// count; `None` when there is none to do.
    second_refinement: Option<(f32, f32, u32)>,
    /// A jump only a pair explains, waiting for [`PAIR_CONFIRM_PERIODS`].
    pending_pair: Option<PendingPair>,
    /// The trim check's sum of further losses and its periods; `None` once
    /// it has been decided (see [`FaultDetector::check_trim`]).
    trim_check: Option<(f32, u32)>,
    /// Slow baselines of the vertical residual `[m/s²]` and of the yaw-rate
    /// residual `[rad/s]`, tracked until the identification.
    vertical_baseline_mps2: f32,
    yaw_baseline_radps: f32,
    /// Slow mean of the modelled thrust over the mass `[m/s²]`.
    vertical_predicted_mean_mps2: f32,
    /// The opposite-pair watch, while one is open.
    opposite_watch: Option<OppositeWatch>,
}

/// The opposite-pair watch: the residuals summed over its periods with no
/// loss in the model (eq. 26 for the rates, eq. 2's third row for yaw,
/// eq. 1 along body z for the vertical), and the rotors' nominal thrusts
/// summed alike, whose signatures are linear in them. Opened by a vertical
/// drop before any identification, or by a single rotor's identification.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct OppositeWatch {
    /// Flight time of the drop or identification that opened it `[s]`.
    detected_at_s: f32,
    /// Periods summed so far.
    periods: u32,
    /// Roll/pitch residual `[rad/s]`.
    rates_radps: [f32; 2],
    /// Yaw-rate residual `[rad/s]`.
    yaw_radps: f32,
    /// Vertical residual `[m/s²]`.
    vertical_mps2: f32,
    /// Each rotor's nominal thrust over the periods `[N]`.
    thrust_mean_n: [f32; 4],
    /// Each rotor's nominal thrust at the sample instants `[N]`.
    thrust_end_n: [f32; 4],
}

/// A pair's jump on probation: when it was seen, and the residual summed
/// over the periods since.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct PendingPair {
    /// Flight time of the jump `[s]`.
    detected_at_s: f32,
    /// Periods summed so far.
    periods: u32,
    /// The summed residual `[rad/s]`.
    sum_radps: [f32; 2],
}

/// The second-fault monitor's confirmation window, opened by a crossing.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct SecondFaultWindow {
    /// Periods summed so far.
    periods: u32,
    /// The summed residual `[rad/s]`.
    sum_radps: [f32; 2],
    /// Whether the identified loss was refined when the window opened:
    /// only then is a shortfall along its signature a measurement of the
    /// opposite rotor (see [`FaultDetector::watch_for_second_fault`]).
    loss_known: bool,
}

/// Rotor speeds over one period, from the motor model.
struct PeriodRotors {
    /// Thrust each rotor would give undamaged, b·Ω̄² `[N]`.
    nominal_thrust_n: [f32; 4],
    /// Roll and pitch torque from the rotors with the modelled losses, and
    /// the yaw torque without them while the opposite-pair watch runs (it
    /// alone reads yaw, and measures the losses there; zero otherwise)
    /// `[N·m]`.
    torque_nm: Vec3,
    /// Thrust each rotor would give undamaged at the end of the period,
    /// the instant of the accelerometer's sample, while the watch runs
    /// (zero otherwise) `[N]`.
    end_thrust_n: [f32; 4],
    /// The rotors' angular momentum along body z, J_T·Σ spin_i·Ω_i
    /// `[N·m·s]`.
    momentum_nms: f32,
}

impl FaultDetector {
    /// One step, with the estimated body rates and the accelerometer's
    /// body-z specific force (NaN without a sample) at this instant. Call
    /// [`FaultDetector::command_sent`] after mixing.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        config: &FdiConfig,
        vehicle: &VehicleModel,
        actuation: &Actuation,
        angular_velocity_body_radps: Vec3,
        specific_force_body_z_mps2: f32,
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

        // The opposite-pair watch runs before the identification and for a
        // few periods after it; only then are its channels computed.
        let watching = self.identification.is_none() || self.opposite_watch.is_some();
        let rotors = self.advance_motor_model(vehicle, actuation, model_rpm, watching, dt_s);

        let Some(previous_rates) = previous_rates else {
            return status;
        };
        if !config.enabled {
            return status;
        }

        // Residual: the measured change of the rates minus what the modelled
        // rotor torque and the rigid body explain, minus the slow baseline.
        // Eq. (2) whole: with the rotors' momentum H (which cancels at
        // hover) and the airframe's drag. Their roll and pitch terms are
        // nothing at hover, but in a relaxed hover's spin, with one rotor
        // stopped and its neighbours at full speed, H reaches 0.055 N·m·s
        // and p, q 3 rad/s: q·H/I_xx is 3 °/s per period, which moves as
        // the axis is steered, and the second-fault monitor took it for a
        // second rotor (0.07-0.10 of a loss on a neighbour of the lost one).
        let predicted = crate::relaxed_hover::angular_acceleration_body_radps2(
            vehicle,
            previous_rates,
            rotors.torque_nm,
            rotors.momentum_nms,
        ) * dt_s;
        let measured = angular_velocity_body_radps - previous_rates;
        let raw = [measured.x - predicted.x, measured.y - predicted.y];
        let alpha = (dt_s / config.baseline_time_constant_s.max(dt_s)).clamp(0.0, 1.0);
        let departure = [predicted.x - self.predicted_mean_radps[0], predicted.y - self.predicted_mean_radps[1]];
        if departure[0].is_finite() && departure[1].is_finite() {
            self.predicted_mean_radps[0] += departure[0] * alpha;
            self.predicted_mean_radps[1] += departure[1] * alpha;
        }
        let jump = [raw[0] - self.baseline_radps[0], raw[1] - self.baseline_radps[1]];
        status.rate_jump_radps = jump;
        // The opposite-pair watch's channels (see the module's documentation).
        let (end_thrust_n, yaw_jump, vertical_jump) = if watching {
            let end_thrust_n: f32 = rotors.end_thrust_n.iter().sum();
            let vertical_raw = specific_force_body_z_mps2 - end_thrust_n / vehicle.mass_kg;
            (
                end_thrust_n,
                measured.z - predicted.z - self.yaw_baseline_radps,
                vertical_raw - self.vertical_baseline_mps2,
            )
        } else {
            (0.0, 0.0, 0.0)
        };
        if !(jump[0].is_finite() && jump[1].is_finite()) {
            self.tick_hold(dt_s, &mut status);
            return status;
        }
        let thrust_n = rotors.nominal_thrust_n;
        let total_thrust: f32 = thrust_n.iter().sum();
        let armed = estimate_valid
            && now_s >= config.warm_up_s
            && total_thrust > config.min_thrust_fraction * vehicle.weight_n();
        if self.identification.is_some() && self.opposite_watch.is_some() {
            let signatures = signature_per_unit_loss(vehicle, thrust_n, dt_s);
            // The residual as if no loss were modelled: eq. (26) is linear
            // in each rotor's loss.
            let losses = self.modelled_losses();
            let nominal_jump: [f32; 2] =
                core::array::from_fn(|axis| jump[axis] + (0..4).map(|i| losses[i] * signatures[i][axis]).sum::<f32>());
            if let Some((found, _)) = self.watch_opposite(vehicle, &rotors, nominal_jump, yaw_jump, vertical_jump, dt_s)
            {
                self.take_opposite_pair(found);
            }
        }
        if let Some(identification) = &mut self.identification {
            let signatures = signature_per_unit_loss(vehicle, thrust_n, dt_s);
            let mut moved = if identification.samples <= config.refinement_periods {
                refine(identification, &mut self.second_rotor, &signatures, jump, config.refinement_gate)
            } else {
                [0.0; 2]
            };
            if self.second_rotor.is_none() && self.since_identification_s >= TRIM_CHECK_START_S {
                let in_trim = armed && libm::fabsf(angular_velocity_body_radps.z) < TRIM_CHECK_MAX_YAW_RATE_RADPS;
                moved[0] += check_trim(&mut self.trim_check, identification, &signatures, jump, in_trim);
            }
            let refined = identification.samples > config.refinement_periods;
            status.identification = Some(*identification);
            let rotor = rotor_index(identification.rotor);
            if self.second_rotor.is_some() {
                self.confirm_pair(refined);
                self.refine_second_rotor(raw, &signatures);
            } else {
                self.watch_for_second_fault(config, raw, &signatures, armed, dt_s);
            }
            if moved != [0.0; 2] {
                // From the next period on, the refined estimates change the
                // residual by −δf·s: the monitor's baseline moves with them,
                // so a refinement (which can come late, when a partial first
                // jump left the estimate beyond the gate) is never taken for
                // a new fault.
                let second = self.second_rotor.map(|second| rotor_index(second.rotor));
                for axis in 0..2 {
                    self.second_baseline_radps[axis] -= moved[0] * signatures[rotor][axis]
                        + second.map_or(0.0, |second| moved[1] * signatures[second][axis]);
                }
            }
            self.since_identification_s += dt_s;
            status.second_fault = self.second_fault;
            status.second_rotor = self.second_rotor;
            self.tick_hold(dt_s, &mut status);
            return status;
        }
        let signatures = signature_per_unit_loss(vehicle, thrust_n, dt_s);
        if let Some((found, detected_at_s)) = self.watch_opposite(vehicle, &rotors, jump, yaw_jump, vertical_jump, dt_s)
        {
            status = self.latch(config, found, detected_at_s, status);
            self.second_fault = true;
            status.second_fault = true;
            return status;
        }
        // The vertical threshold widened, as the rates' are, by what a
        // wrong thrust coefficient or mass (each ±10 %) leaves of the
        // modelled thrust's changes.
        let vertical_departure = end_thrust_n / vehicle.mass_kg - self.vertical_predicted_mean_mps2;
        let dropped = vertical_jump
            < -(VERTICAL_JUMP_THRESHOLD_MPS2 + config.effectiveness_uncertainty * libm::fabsf(vertical_departure));
        if self.opposite_watch.is_none() && yaw_jump.is_finite() && vertical_jump.is_finite() {
            // Until the test is armed the two baselines are running means
            // from the start, so that they hold the trim's offset (a wrong
            // b/m leaves up to a fifth of g) when it begins.
            let rate = if now_s < config.warm_up_s { (dt_s / (now_s + dt_s)).clamp(alpha, 1.0) } else { alpha };
            self.vertical_predicted_mean_mps2 += vertical_departure * rate;
            if armed && dropped {
                self.opposite_watch = Some(OppositeWatch { detected_at_s: now_s, ..OppositeWatch::default() });
            } else {
                self.yaw_baseline_radps += yaw_jump * rate;
                if !dropped {
                    self.vertical_baseline_mps2 += vertical_jump * rate;
                }
            }
        }
        let thresholds = config.rate_jump_threshold_radps;
        let beyond = |v: [f32; 2]| libm::fabsf(v[0]) > thresholds[0] || libm::fabsf(v[1]) > thresholds[1];
        // What a wrong effectiveness may leave in this period's residual.
        let margin = [
            thresholds[0] + config.effectiveness_uncertainty * libm::fabsf(departure[0]),
            thresholds[1] + config.effectiveness_uncertainty * libm::fabsf(departure[1]),
        ];
        if let Some(pending) = &mut self.pending_pair {
            pending.periods += 1;
            pending.sum_radps[0] += jump[0];
            pending.sum_radps[1] += jump[1];
            if pending.periods < PAIR_CONFIRM_PERIODS {
                return status;
            }
            let n = pending.periods as f32;
            let mean = [pending.sum_radps[0] / n, pending.sum_radps[1] / n];
            let detected_at_s = pending.detected_at_s;
            self.pending_pair = None;
            // The losses are measured on the periods after the jump, which
            // a fault starting within a period leaves only partly seen.
            match identify(&signatures, mean, thresholds).filter(|found| found.second.is_some() && beyond(mean)) {
                Some(found) => return self.latch(config, found, detected_at_s, status),
                // Gone: a transient. This period is tested as any other.
                None => status.unexplained_jump = true,
            }
        }
        let crossed = beyond(jump);
        let beyond_margin = libm::fabsf(jump[0]) > margin[0] || libm::fabsf(jump[1]) > margin[1];
        if armed && beyond_margin {
            let [older, newer] = self.previous_torque_nm;
            let input_quiet = libm::fabsf(newer[0] - older[0]) < config.torque_change_threshold_nm[0]
                && libm::fabsf(newer[1] - older[1]) < config.torque_change_threshold_nm[1];
            if !input_quiet {
                status.gated_by_input = true;
            } else if let Some(found) = identify(&signatures, jump, thresholds) {
                if found.second.is_none() {
                    return self.latch(config, found, now_s, status);
                }
                self.pending_pair = Some(PendingPair { detected_at_s: now_s, ..PendingPair::default() });
                return status;
            } else {
                status.unexplained_jump = true;
            }
        }
        // The baseline follows only what is not a jump, so a fault is never
        // absorbed before it is tested.
        if !crossed {
            self.baseline_radps[0] += (raw[0] - self.baseline_radps[0]) * alpha;
            self.baseline_radps[1] += (raw[1] - self.baseline_radps[1]) * alpha;
        }
        status
    }

    /// Latches the identification of `found`, seen at `detected_at_s`.
    fn latch(&mut self, config: &FdiConfig, found: Match, detected_at_s: f32, mut status: FdiStatus) -> FdiStatus {
        let identification = Identification {
            rotor: found.rotor as u8 + 1,
            loss: found.loss,
            loss_at_detection: found.loss,
            samples: 1,
            detected_at_s,
        };
        self.identification = Some(identification);
        self.trim_check = Some((0.0, 0));
        // A single rotor's opposite may have gone in the same period, its
        // part of the jump cancelled: the watch looks over the next periods.
        self.opposite_watch =
            found.second.is_none().then_some(OppositeWatch { detected_at_s, ..OppositeWatch::default() });
        self.second_rotor = found.second.map(|(rotor, loss)| SecondRotor { rotor: rotor as u8 + 1, loss });
        self.hold_remaining_s = config.identification_hold_s;
        status.identification = Some(identification);
        status.second_rotor = self.second_rotor;
        self.tick_hold(0.0, &mut status);
        status
    }

    /// A pair identified in one jump is decided once its refinement is over,
    /// or at the latest once the recovery has settled
    /// ([`SECOND_FAULT_SETTLE_S`]): the second rotor is confirmed if its
    /// refined loss is still at least [`SECOND_ROTOR_MIN_LOSS`], and dropped
    /// otherwise (a transient that happened to coincide with the first
    /// fault, which the refinement measured away).
    fn confirm_pair(&mut self, refined: bool) {
        if self.second_fault || !(refined || self.since_identification_s >= SECOND_FAULT_SETTLE_S) {
            return;
        }
        if self.second_rotor.is_some_and(|second| second.loss >= SECOND_ROTOR_MIN_LOSS) {
            self.second_fault = true;
        } else {
            self.second_rotor = None;
        }
    }

    /// After the monitor latched a second rotor: its further loss δf over
    /// [`SECOND_REFINEMENT_PERIODS`], the least-squares fit of the residual
    /// (against the monitor's baseline, frozen at its window) on the
    /// rotor's signature of each period, δf = Σ r·s / Σ|s|² (eq. 27 over
    /// many periods), added once.
    fn refine_second_rotor(&mut self, raw: [f32; 2], signatures: &[[f32; 2]; 4]) {
        let jump = [raw[0] - self.second_baseline_radps[0], raw[1] - self.second_baseline_radps[1]];
        let (Some((along, weight, periods)), Some(second)) = (&mut self.second_refinement, &mut self.second_rotor)
        else {
            return;
        };
        let s = signatures[rotor_index(second.rotor)];
        if jump[0].is_finite() && jump[1].is_finite() {
            *along += jump[0] * s[0] + jump[1] * s[1];
            *weight += s[0] * s[0] + s[1] * s[1];
        }
        *periods += 1;
        if *periods < SECOND_REFINEMENT_PERIODS {
            return;
        }
        if *weight > 0.0 {
            second.loss = (second.loss + *along / *weight).clamp(0.0, MAX_IDENTIFIED_LOSS);
        }
        self.second_refinement = None;
    }

    /// After an identification: the same jump test on the residual (which
    /// now models the identified loss) against a baseline of its own, once
    /// the recovery has settled ([`SECOND_FAULT_SETTLE_S`]). A crossing
    /// with a quiet input and enough thrust opens a confirmation window: a
    /// second faulty rotor leaves the residual offset by its jump every
    /// period (the model does not know it), a maneuver or a gust does not,
    /// so the mean residual over [`SECOND_FAULT_CONFIRM_PERIODS`] is what
    /// is judged, split along the identified rotor's signature (from
    /// `signatures`, per unit loss) and across it:
    ///
    /// - across it, more than half the threshold on either axis: another
    ///   rotor (in the "+" layout, one on the other axis);
    /// - along it, a growth of the loss (a positive component): the
    ///   identified rotor itself, its loss still growing (a ramped fault)
    ///   or misjudged, never a second rotor;
    /// - along minus it, more than [`SECOND_ROTOR_MIN_LOSS`] of loss: the
    ///   opposite rotor, whose signature is minus this one. The refined
    ///   loss is known to about 0.004, and the baseline has absorbed what
    ///   error it has, so a shortfall that large is no misjudgment. This
    ///   holds only for a window opened after the refinement is over
    ///   (`loss_known`): before, the estimate may still be far off (a fault
    ///   starting within a period gives a partial first jump, and the
    ///   refinement gate may hold the estimate there), and the unmodelled
    ///   part of the loss moves the residual along the signature whenever
    ///   the rotor's thrust changes.
    ///
    /// A latched second fault names the rotor that best explains the mean
    /// residual, with the loss its projection gives (eq. 27).
    fn watch_for_second_fault(
        &mut self,
        config: &FdiConfig,
        raw: [f32; 2],
        signatures: &[[f32; 2]; 4],
        armed: bool,
        dt_s: f32,
    ) {
        let Some(identification) = self.identification else {
            return;
        };
        let rotor = rotor_index(identification.rotor);
        let loss_known = identification.samples > config.refinement_periods;
        let jump = [raw[0] - self.second_baseline_radps[0], raw[1] - self.second_baseline_radps[1]];
        let [p_threshold, q_threshold] = config.rate_jump_threshold_radps;
        let crossed = libm::fabsf(jump[0]) > p_threshold || libm::fabsf(jump[1]) > q_threshold;
        let settled = self.since_identification_s >= SECOND_FAULT_SETTLE_S;
        if let Some(window) = &mut self.second_window {
            window.periods += 1;
            window.sum_radps[0] += jump[0];
            window.sum_radps[1] += jump[1];
            if window.periods >= SECOND_FAULT_CONFIRM_PERIODS {
                let n = window.periods as f32;
                let mean = [window.sum_radps[0] / n, window.sum_radps[1] / n];
                let signature = signatures[rotor];
                let norm2 = signature[0] * signature[0] + signature[1] * signature[1];
                // The mean residual as a further loss of the identified rotor.
                let along = if norm2 > 0.0 { (mean[0] * signature[0] + mean[1] * signature[1]) / norm2 } else { 0.0 };
                let rest = [mean[0] - along * signature[0], mean[1] - along * signature[1]];
                let across = libm::fabsf(rest[0]) > 0.5 * p_threshold || libm::fabsf(rest[1]) > 0.5 * q_threshold;
                let opposite = window.loss_known && along < -SECOND_ROTOR_MIN_LOSS;
                if across || opposite {
                    self.second_fault = true;
                    self.second_rotor =
                        best_single_rotor(signatures, mean, config.rate_jump_threshold_radps, Some(rotor))
                            .map(|(second, loss)| SecondRotor { rotor: second as u8 + 1, loss });
                    self.second_refinement = Some((0.0, 0.0, 0));
                }
                self.second_window = None;
            }
            // The baseline waits for the verdict.
            return;
        }
        let [older, newer] = self.previous_torque_nm;
        let input_quiet = libm::fabsf(newer[0] - older[0]) < config.torque_change_threshold_nm[0]
            && libm::fabsf(newer[1] - older[1]) < config.torque_change_threshold_nm[1];
        if settled && armed && crossed && input_quiet {
            self.second_window = Some(SecondFaultWindow { periods: 0, sum_radps: [0.0; 2], loss_known });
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

    /// One period of the opposite-pair watch, with the residuals as if no
    /// loss were modelled: summed, and once [`OPPOSITE_CONFIRM_PERIODS`]
    /// are, decided ([`opposite_pair`]); the pair found and when the watch
    /// opened. A period without an accelerometer sample is left out. A
    /// watch that finds no pair moves the vertical baseline by its mean: a
    /// lasting change the yaw does not confirm (a lift-off, a new trim) is
    /// no loss.
    fn watch_opposite(
        &mut self,
        vehicle: &VehicleModel,
        rotors: &PeriodRotors,
        rates_jump: [f32; 2],
        yaw_jump: f32,
        vertical_jump: f32,
        dt_s: f32,
    ) -> Option<(Match, f32)> {
        let watch = self.opposite_watch.as_mut()?;
        if !(vertical_jump.is_finite()
            && yaw_jump.is_finite()
            && rates_jump[0].is_finite()
            && rates_jump[1].is_finite())
        {
            return None;
        }
        watch.periods += 1;
        watch.rates_radps[0] += rates_jump[0];
        watch.rates_radps[1] += rates_jump[1];
        watch.yaw_radps += yaw_jump;
        watch.vertical_mps2 += vertical_jump;
        for i in 0..4 {
            watch.thrust_mean_n[i] += rotors.nominal_thrust_n[i];
            watch.thrust_end_n[i] += rotors.end_thrust_n[i];
        }
        if watch.periods < OPPOSITE_CONFIRM_PERIODS {
            return None;
        }
        let watch = *watch;
        self.opposite_watch = None;
        let first = self.identification.map(|identification| rotor_index(identification.rotor));
        let found = opposite_pair(vehicle, &watch, first, dt_s);
        if found.is_none() {
            self.vertical_baseline_mps2 += watch.vertical_mps2 / watch.periods as f32;
        }
        found.map(|found| (found, watch.detected_at_s))
    }

    /// A single rotor's identification turned out to be an opposite pair:
    /// the larger loss becomes the identification, the other the second
    /// rotor, confirmed at once (two channels agreed over the watch's
    /// periods).
    fn take_opposite_pair(&mut self, found: Match) {
        let Some(identification) = &mut self.identification else {
            return;
        };
        identification.rotor = found.rotor as u8 + 1;
        identification.loss = found.loss;
        self.second_rotor = found.second.map(|(rotor, loss)| SecondRotor { rotor: rotor as u8 + 1, loss });
        self.second_fault = true;
    }

    /// Runs eq. (5) over the last period for the command that was held, and
    /// returns the rotors' nominal thrust and modelled torque over it.
    fn advance_motor_model(
        &mut self,
        vehicle: &VehicleModel,
        actuation: &Actuation,
        model_rpm: [f32; 4],
        watching: bool,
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
        let mut mean_rpm = [0.0f32; 4];
        for i in 0..4 {
            let command = self.previous_command_rpm[i];
            let mean = command + (model_rpm[i] - command) * mean_weight;
            mean_rpm[i] = mean;
            next_model[i] = command + (model_rpm[i] - command) * decay;
            nominal_thrust_n[i] = vehicle.thrust_coefficient * mean * mean;
            effective_squares[i] = (1.0 - losses[i]) * mean * mean;
        }
        self.rotor_speed_model_rpm = Some(next_model);
        let m = &actuation.matrix;
        let mut torque_nm = Vec3::new(
            (0..4).map(|i| m[1][i] * effective_squares[i]).sum::<f32>(),
            (0..4).map(|i| m[2][i] * effective_squares[i]).sum::<f32>(),
            0.0,
        );
        // What only the opposite-pair watch reads.
        let mut end_thrust_n = [0.0f32; 4];
        if watching {
            torque_nm.z = (0..4).map(|i| m[3][i] * mean_rpm[i] * mean_rpm[i]).sum::<f32>();
            end_thrust_n = next_model.map(|rpm| vehicle.thrust_coefficient * rpm * rpm);
        }
        let spin_sum_rpm: f32 = (0..4).map(|i| vehicle.rotors[i].spin * mean_rpm[i]).sum();
        let momentum_nms = vehicle.rotor_inertia_kgm2 * spin_sum_rpm * (core::f32::consts::PI / 30.0);
        PeriodRotors { nominal_thrust_n, torque_nm, end_thrust_n, momentum_nms }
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

    /// The losses the mixer should compensate now: the identified ones once
    /// the delay has passed, zero elsewhere.
    pub fn applied_losses(&self) -> [f32; 4] {
        if self.hold_remaining_s <= 1e-6 { self.modelled_losses() } else { [0.0; 4] }
    }

    /// The losses the detector's own model of the vehicle assumes: the
    /// identified ones (the first rotor's and a second's) from the moment
    /// of detection, whether or not the mixer uses them yet.
    fn modelled_losses(&self) -> [f32; 4] {
        let mut losses = [0.0f32; 4];
        if let Some(identification) = self.identification
            && (1..=4).contains(&identification.rotor)
        {
            losses[identification.rotor as usize - 1] = identification.loss;
        }
        if let Some(second) = self.second_rotor
            && (1..=4).contains(&second.rotor)
        {
            losses[second.rotor as usize - 1] = second.loss;
        }
        losses
    }

    /// The modelled rotor speeds `[rpm]` (zero before the first command).
    pub fn rotor_speed_model_rpm(&self) -> [f32; 4] {
        self.rotor_speed_model_rpm.unwrap_or([0.0; 4])
    }
}

/// One refinement step: the residual left with the current estimate in the
/// model is a further loss δf along the identified rotor's signature (for a
/// pair, the residual decomposed on both signatures); each estimate becomes
/// the running mean of f̂ + δf over the samples. Returns how far the first
/// and the second estimate moved.
fn refine(
    identification: &mut Identification,
    second_rotor: &mut Option<SecondRotor>,
    signatures: &[[f32; 2]; 4],
    residual: [f32; 2],
    gate: f32,
) -> [f32; 2] {
    let s = signatures[rotor_index(identification.rotor)];
    let (further, second_further) = match second_rotor {
        None => {
            let norm2 = s[0] * s[0] + s[1] * s[1];
            if !(norm2 > 0.0) {
                return [0.0; 2];
            }
            ((residual[0] * s[0] + residual[1] * s[1]) / norm2, 0.0)
        }
        Some(second) => {
            let Some(pair) = decompose_on_pair(s, signatures[rotor_index(second.rotor)], residual) else {
                return [0.0; 2];
            };
            pair
        }
    };
    if identification.samples == 1 && second_rotor.is_none() && further > gate && further < 1.0 - identification.loss {
        // A fault that started within the detecting period showed only part
        // of its jump; the next period shows the rest. An onset can only
        // be under-seen, so a further loss beyond the gate at the first
        // refinement is taken whole, as if detected now: without it the
        // gate held such an estimate at its partial value for good (a 30 %
        // loss starting 60 % into a period stayed at 0.10).
        let before = identification.loss;
        identification.loss = (before + further).clamp(0.0, MAX_IDENTIFIED_LOSS);
        return [identification.loss - before, 0.0];
    }
    if !(libm::fabsf(further) <= gate && libm::fabsf(second_further) <= gate) {
        return [0.0; 2];
    }
    identification.samples += 1;
    let n = identification.samples as f32;
    let before = identification.loss;
    let mean = identification.loss + further / n;
    identification.loss = mean.clamp(0.0, MAX_IDENTIFIED_LOSS);
    let mut moved = [identification.loss - before, 0.0];
    if let Some(second) = second_rotor {
        let second_before = second.loss;
        second.loss = (second.loss + second_further / n).clamp(0.0, MAX_IDENTIFIED_LOSS);
        moved[1] = second.loss - second_before;
    }
    moved
}

/// The trim check, one period of it: once the recovery is over, the rotors
/// hold the vehicle in trim, and there the residual along the signature is
/// the loss still missing from the estimate whatever the model's b, I and
/// arm: eq. (27) at the jump measures f·(b̂/b)·(I/Î) (the true torque step
/// over the believed one), but in trim the true torque is zero, so the
/// modelled torque is b̂·(f − f̂)·Ω²·l and the residual, minus the baseline
/// that held the trim before the fault, is (f − f̂) times the signature,
/// which carries the same b̂ and Î. Each rotor's b cancels too where both
/// rotors of the axis give the same thrust after the fault (eq. 9 scales
/// the faulty one's drag torque with its thrust, so yaw asks for that), and
/// induced inflow and ground effect, which scale every rotor's thrust
/// alike. The mean over [`TRIM_CHECK_PERIODS`] corrects the estimate when
/// it lies beyond [`TRIM_CHECK_DEADBAND`] and within [`TRIM_CHECK_MAX`];
/// a period without enough thrust or a valid estimate ends the check
/// undecided. Returns how far the estimate moved.
fn check_trim(
    check: &mut Option<(f32, u32)>,
    identification: &mut Identification,
    signatures: &[[f32; 2]; 4],
    residual: [f32; 2],
    armed: bool,
) -> f32 {
    let Some((sum, periods)) = check else {
        return 0.0;
    };
    let s = signatures[rotor_index(identification.rotor)];
    let norm2 = s[0] * s[0] + s[1] * s[1];
    if !(armed && norm2 > 0.0) {
        *check = None;
        return 0.0;
    }
    *sum += (residual[0] * s[0] + residual[1] * s[1]) / norm2;
    *periods += 1;
    if *periods < TRIM_CHECK_PERIODS {
        return 0.0;
    }
    let further = *sum / *periods as f32;
    *check = None;
    if !(libm::fabsf(further) > TRIM_CHECK_DEADBAND && libm::fabsf(further) <= TRIM_CHECK_MAX) {
        return 0.0;
    }
    let before = identification.loss;
    identification.loss = (before + further).clamp(0.0, MAX_IDENTIFIED_LOSS);
    identification.loss - before
}

/// The index 0 to 3 of rotor `rotor` (1 to 4; anything else is folded
/// into range rather than indexing out of bounds).
fn rotor_index(rotor: u8) -> usize {
    usize::from(rotor.clamp(1, 4)) - 1
}

/// What a jump was matched to: a rotor (index 0 to 3) and its loss, and a
/// second rotor with its loss when the jump needs two.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Match {
    rotor: usize,
    loss: f32,
    second: Option<(usize, f32)>,
}

/// Matches a jump against the signatures (per unit loss, `[rad/s]`): one
/// rotor when one explains it ([`best_single_rotor`]), else a pair
/// ([`best_rotor_pair`]). `None` when neither fits.
fn identify(signatures: &[[f32; 2]; 4], jump: [f32; 2], thresholds: [f32; 2]) -> Option<Match> {
    if let Some((rotor, loss)) = best_single_rotor(signatures, jump, thresholds, None) {
        return Some(Match { rotor, loss, second: None });
    }
    best_rotor_pair(signatures, jump).map(|(rotor, loss, second, second_loss)| Match {
        rotor,
        loss,
        second: Some((second, second_loss)),
    })
}

/// The rotor (other than `excluded`) whose signature explains most of the
/// jump, with a positive loss (eq. 27: f = projection of the jump on the
/// signature), and nothing left over on either axis above its threshold.
/// `None` when no rotor fits.
fn best_single_rotor(
    signatures: &[[f32; 2]; 4],
    jump: [f32; 2],
    thresholds: [f32; 2],
    excluded: Option<usize>,
) -> Option<(usize, f32)> {
    let mut best: Option<(usize, f32, f32)> = None;
    for (rotor, s) in signatures.iter().enumerate() {
        let norm2 = s[0] * s[0] + s[1] * s[1];
        if !(norm2 > 0.0) || excluded == Some(rotor) {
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
    best.map(|(rotor, loss, _)| (rotor, loss.clamp(0.0, MAX_IDENTIFIED_LOSS)))
}

/// Two rotors failing in the same period: the jump decomposed exactly on
/// each pair of signatures that are not parallel (eq. 26 for both rotors,
/// solved for the two losses: eq. 27 for a pair), and the first pair with
/// two positive losses, as (rotor, loss, second rotor, its loss) with the
/// larger loss first. In the "+" layout the signatures are ±p for rotors
/// 2 and 4 and ±q for 1 and 3: each quadrant of (Δp, Δq) belongs to one
/// roll-pitch pair, so at most one pair fits. Opposite rotors are parallel
/// and never fit (see the module's documentation).
fn best_rotor_pair(signatures: &[[f32; 2]; 4], jump: [f32; 2]) -> Option<(usize, f32, usize, f32)> {
    for first in 0..4 {
        for second in first + 1..4 {
            let Some((loss, second_loss)) = decompose_on_pair(signatures[first], signatures[second], jump) else {
                continue;
            };
            if loss > 0.0 && second_loss > 0.0 {
                let (loss, second_loss) =
                    (loss.clamp(0.0, MAX_IDENTIFIED_LOSS), second_loss.clamp(0.0, MAX_IDENTIFIED_LOSS));
                return Some(if loss >= second_loss {
                    (first, loss, second, second_loss)
                } else {
                    (second, second_loss, first, loss)
                });
            }
        }
    }
    None
}

/// The opposite pair the watch's sums show (only the pair of rotor `first`
/// when one is identified), as a [`Match`] with the larger loss first. For
/// rotors a and c opposite, with the summed signatures per unit loss:
///
/// - roll/pitch along a's signature direction û (eq. 26):
///   Σ Δω·û = f_a·(s_a·û) + f_c·(s_c·û), where s_c·û ≈ −s_a·û;
/// - vertical (eq. 1 along body z): Σ Δa_z = −(f_a·ΣT_a + f_c·ΣT_c)/m;
///
/// solved by Cramer's rule (the determinant is about −2·|s_a|·ΣT/m, never
/// small), and taken when both losses are at least [`OPPOSITE_MIN_LOSS`]
/// and the yaw residual (eq. 2's third row, each rotor's drag torque
/// −spin·(d/b)·T) is within [`OPPOSITE_YAW_TOLERANCE`] of
/// f_a·y_a + f_c·y_c. The two pairs spin opposite ways, so the yaw's sign
/// picks the pair whose roll/pitch and vertical alone could be either.
fn opposite_pair(vehicle: &VehicleModel, watch: &OppositeWatch, first: Option<usize>, dt_s: f32) -> Option<Match> {
    let rates = signature_per_unit_loss(vehicle, watch.thrust_mean_n, dt_s);
    let yaw = |i: usize| vehicle.torque_per_thrust_m(i).z * (-watch.thrust_mean_n[i] * dt_s) / vehicle.inertia_kgm2.z;
    for a in 0..4 {
        let c = opposite_rotor(vehicle, a);
        if first.map_or(c < a, |first| first != a) {
            continue;
        }
        let s = rates[a];
        let norm = libm::sqrtf(s[0] * s[0] + s[1] * s[1]);
        if !(norm > 0.0) {
            continue;
        }
        let along = |v: [f32; 2]| (v[0] * s[0] + v[1] * s[1]) / norm;
        let (s_a, s_c, rates_sum) = (norm, along(rates[c]), along(watch.rates_radps));
        let (v_a, v_c) = (-watch.thrust_end_n[a] / vehicle.mass_kg, -watch.thrust_end_n[c] / vehicle.mass_kg);
        let determinant = s_a * v_c - s_c * v_a;
        let loss_a = (rates_sum * v_c - s_c * watch.vertical_mps2) / determinant;
        let loss_c = (s_a * watch.vertical_mps2 - rates_sum * v_a) / determinant;
        let predicted_yaw = loss_a * yaw(a) + loss_c * yaw(c);
        let agrees =
            libm::fabsf(watch.yaw_radps - predicted_yaw) <= OPPOSITE_YAW_TOLERANCE * libm::fabsf(predicted_yaw);
        if loss_a.min(loss_c) >= OPPOSITE_MIN_LOSS && agrees {
            let (loss_a, loss_c) = (loss_a.min(MAX_IDENTIFIED_LOSS), loss_c.min(MAX_IDENTIFIED_LOSS));
            let (rotor, loss, second) =
                if loss_a >= loss_c { (a, loss_a, (c, loss_c)) } else { (c, loss_c, (a, loss_a)) };
            return Some(Match { rotor, loss, second: Some(second) });
        }
    }
    None
}

/// The rotor across the body from rotor `a` (index 0 to 3): the one whose
/// arm points most nearly the other way.
fn opposite_rotor(vehicle: &VehicleModel, a: usize) -> usize {
    let r = vehicle.rotors[a];
    let mut best = (a, f32::INFINITY);
    for (j, other) in vehicle.rotors.iter().enumerate() {
        let alignment = r.x_m * other.x_m + r.y_m * other.y_m;
        if j != a && alignment < best.1 {
            best = (j, alignment);
        }
    }
    best.0
}

/// The losses (f_a, f_b) with f_a·a + f_b·b = `jump`, by Cramer's rule;
/// `None` when the two signatures are closer to parallel than about 6°
/// (|sin| < 0.1), where the split would amplify noise tenfold or more.
fn decompose_on_pair(a: [f32; 2], b: [f32; 2], jump: [f32; 2]) -> Option<(f32, f32)> {
    let determinant = a[0] * b[1] - a[1] * b[0];
    let norms = libm::sqrtf((a[0] * a[0] + a[1] * a[1]) * (b[0] * b[0] + b[1] * b[1]));
    if !(libm::fabsf(determinant) > 0.1 * norms) {
        return None;
    }
    Some(((jump[0] * b[1] - jump[1] * b[0]) / determinant, (a[0] * jump[1] - a[1] * jump[0]) / determinant))
}

#[cfg(test)]
mod tests {
    extern crate std;

    use std::vec::Vec;

    use super::*;
    use crate::mixer::{Mixer, VirtualInputs};
    use crate::test_support::{Noise, RateBench};
    use crate::vehicle::S500;

    #[test]
    fn the_hover_signatures_are_the_hand_computed_jumps() {
        // docs/paper.md, figures checked by tests: 25.65·f °/s on p for rotors 2/4, 24.72·f °/s on q for 1/3.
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
                let found = identify(&unit, jump, thresholds).expect("identified");
                assert_eq!((found.rotor, found.second), (rotor, None));
                assert!((found.loss - loss).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn a_jump_on_both_axes_is_decomposed_on_a_roll_and_a_pitch_rotor() {
        let thrust = [S500.hover_thrust_per_rotor_n(); 4];
        let unit = signature_per_unit_loss(&S500, thrust, 0.01);
        let thresholds = FdiConfig::default().rate_jump_threshold_radps;
        for (a, b) in [(0, 1), (1, 2), (2, 3), (3, 0)] {
            let (loss_a, loss_b) = (0.4f32, 0.15f32);
            let jump = [unit[a][0] * loss_a + unit[b][0] * loss_b, unit[a][1] * loss_a + unit[b][1] * loss_b];
            let found = identify(&unit, jump, thresholds).expect("a pair");
            assert_eq!(found.rotor, a, "the larger loss first");
            assert!((found.loss - loss_a).abs() < 1e-5, "{found:?}");
            let (second, second_loss) = found.second.expect("two rotors");
            assert_eq!(second, b);
            assert!((second_loss - loss_b).abs() < 1e-5, "{found:?}");
        }
        // Opposite rotors share a direction: equal losses cancel, unequal
        // ones look like one rotor losing the difference (the documented limit).
        let cancelled = [unit[0][0] * 0.3 + unit[2][0] * 0.3, unit[0][1] * 0.3 + unit[2][1] * 0.3];
        assert_eq!(identify(&unit, cancelled, thresholds), None);
        let unequal = [unit[0][0] * 0.4 + unit[2][0] * 0.1, unit[0][1] * 0.4 + unit[2][1] * 0.1];
        let found = identify(&unit, unequal, thresholds).expect("one rotor");
        assert_eq!((found.rotor, found.second), (0, None));
        assert!((found.loss - 0.3).abs() < 1e-5);
    }

    /// Control period of the bench `[s]`.
    const PERIOD_S: f32 = 0.01;

    /// A fault that starts at `at_s` and grows linearly to `loss` over
    /// `ramp_s` (zero: a step), on rotor `rotor` (1 to 4).
    #[derive(Clone, Copy)]
    struct BenchFault {
        rotor: usize,
        loss: f32,
        at_s: f32,
        ramp_s: f32,
    }

    fn step_fault(rotor: usize, loss: f32, at_s: f32) -> BenchFault {
        BenchFault { rotor, loss, at_s, ramp_s: 0.0 }
    }

    /// The detector on the shared rate bench, with `faults`, gyro noise of
    /// 0.2 °/s, and a rate-damping controller through the fault-aware mixer
    /// with the detector's losses (eq. 25), demanding `collective_n`.
    struct Bench {
        config: FdiConfig,
        /// Collective thrust demanded, hover unless a test changes it `[N]`.
        collective_n: f32,
        /// Added to the accelerometer's body-z reading, an unmodelled
        /// vertical force over the mass `[m/s²]`.
        specific_force_offset_mps2: f32,
        detector: FaultDetector,
        mixer: Mixer,
        plant: RateBench,
        noise: Noise,
        /// The accelerometer's own noise, so that the gyro's draws are those
        /// of a bench without it.
        accel_noise: Noise,
        step_count: u32,
    }

    impl Bench {
        fn new(seed: u64) -> Self {
            Bench {
                config: FdiConfig::default(),
                collective_n: S500.weight_n(),
                specific_force_offset_mps2: 0.0,
                detector: FaultDetector::default(),
                mixer: Mixer::new(&S500).expect("invertible"),
                plant: RateBench::hover(S500),
                noise: Noise::new(seed),
                accel_noise: Noise::new(seed ^ 0xACCE),
                step_count: 0,
            }
        }

        fn time_s(&self) -> f32 {
            self.step_count as f32 * PERIOD_S
        }

        /// The losses over the period from `t_s`: a step within the period
        /// counts for the part of it after the onset.
        fn losses_at(faults: &[BenchFault], t_s: f32) -> [f32; 4] {
            let mut losses = [0.0f32; 4];
            for fault in faults {
                let since_s = t_s - fault.at_s;
                let loss = if since_s <= -PERIOD_S + 1e-4 {
                    0.0
                } else if since_s < -1e-4 {
                    fault.loss * (1.0 + since_s / PERIOD_S)
                } else if fault.ramp_s <= 0.0 || since_s >= fault.ramp_s {
                    fault.loss
                } else {
                    fault.loss * since_s / fault.ramp_s
                };
                losses[fault.rotor - 1] = loss;
            }
            losses
        }

        /// One period: the detector and the controller at this instant
        /// (rate setpoint `setpoint_radps`), then the plant over the period
        /// with an external angular acceleration `disturbance_radps2`.
        fn step(&mut self, faults: &[BenchFault], setpoint_radps: Vec3, disturbance_radps2: Vec3) -> FdiStatus {
            let measured = self.plant.rates_radps + self.noise.vec(0.2f32.to_radians());
            let specific_force_z_mps2 =
                self.plant.specific_force_z_mps2() + self.specific_force_offset_mps2 + self.accel_noise.normal(0.03);
            let status = self.detector.update(
                &self.config,
                &S500,
                self.mixer.actuation(),
                measured,
                specific_force_z_mps2,
                true,
                PERIOD_S,
            );
            let torque_nm = (setpoint_radps - measured).component_mul(&S500.inertia_kgm2) * 20.0;
            let demand = VirtualInputs { thrust_n: self.collective_n, torque_body_nm: torque_nm };
            let command = self.mixer.mix(&demand, &self.detector.applied_losses()).rotor_speed_cmd_rpm;
            self.detector.command_sent(command, torque_nm);

            let losses = Self::losses_at(faults, self.time_s());
            self.plant.step(command, losses, disturbance_radps2, PERIOD_S);
            self.step_count += 1;
            // The accelerometer samples the end of the period, where a step
            // within it has taken its whole effect.
            self.plant.set_losses_now(Self::losses_at(faults, self.time_s()));
            status
        }

        /// Steps until `until_s` with no setpoint and no disturbance; the
        /// statuses in order.
        fn run(&mut self, faults: &[BenchFault], until_s: f32) -> Vec<(f32, FdiStatus)> {
            let mut statuses = Vec::new();
            while self.time_s() < until_s - 0.5 * PERIOD_S {
                let t_s = self.time_s();
                statuses.push((t_s, self.step(faults, Vec3::zeros(), Vec3::zeros())));
            }
            statuses
        }
    }

    /// Asserts that `status` holds the identification of rotor `rotor`
    /// (1 to 4) with a loss within 0.02 of `loss`, detected at `at_s`.
    fn assert_identified(status: &FdiStatus, rotor: usize, loss: f32, at_s: f32, case: &str) {
        let identification = status.identification.unwrap_or_else(|| panic!("{case}: nothing identified"));
        assert_eq!(identification.rotor, rotor as u8, "{case}: {identification:?}");
        assert!((identification.detected_at_s - at_s).abs() < 1e-3, "{case}: {identification:?}");
        assert!((identification.loss - loss).abs() < 0.02, "{case}: {identification:?}");
    }

    /// The time of the first status that latched a second fault.
    fn second_fault_latched_at_s(statuses: &[(f32, FdiStatus)]) -> Option<f32> {
        statuses.iter().find(|(_, s)| s.second_fault).map(|(t, _)| *t)
    }

    #[test]
    fn a_second_rotor_adjacent_or_opposite_to_the_first_latches_a_second_fault() {
        for (first, second) in [(1, 2), (1, 3), (2, 3), (2, 4), (4, 1)] {
            for seed in 1..=3 {
                let faults = [step_fault(first, 0.3, 3.0), step_fault(second, 0.3, 6.0)];
                let mut bench = Bench::new(seed);
                let statuses = bench.run(&faults, 8.0);
                let last = statuses.last().expect("statuses").1;
                assert_identified(&last, first, 0.3, 3.01, &std::format!("{first} then {second}, seed {seed}"));
                let latched_at_s = second_fault_latched_at_s(&statuses);
                assert!(
                    latched_at_s.is_some_and(|t| (6.0..6.2).contains(&t)),
                    "{first} then {second}, seed {seed}: latched at {latched_at_s:?}"
                );
                let second_rotor = last.second_rotor.expect("the second rotor named");
                assert_eq!(second_rotor.rotor, second as u8, "{first} then {second}, seed {seed}");
                assert!((second_rotor.loss - 0.3).abs() < 0.05, "{second_rotor:?}");
                assert!(bench.detector.applied_losses()[second - 1] > 0.2, "the mixer gets both losses");
            }
        }
    }

    #[test]
    fn a_gust_or_a_maneuver_after_an_identification_latches_nothing() {
        let faults = [step_fault(1, 0.3, 3.0)];
        let threshold = FdiConfig::default().rate_jump_threshold_radps[0];
        for seed in 1..=3 {
            let mut bench = Bench::new(seed);
            bench.run(&faults, 5.0);
            // Gusts of four periods, 2.5 °/s per period on each axis: across
            // the identified rotor's signature, along it, and along minus it
            // (where the opposite rotor would show).
            let kick = 2.5f32.to_radians() / PERIOD_S;
            let mut largest_jump = 0.0f32;
            for gust in [Vec3::new(kick, kick, 0.0), Vec3::new(0.0, kick, 0.0), Vec3::new(0.0, -kick, 0.0)] {
                let mut statuses: Vec<FdiStatus> = (0..4).map(|_| bench.step(&faults, Vec3::zeros(), gust)).collect();
                statuses.extend(bench.run(&faults, bench.time_s() + 1.5).into_iter().map(|(_, s)| s));
                for status in &statuses {
                    largest_jump =
                        largest_jump.max(status.rate_jump_radps[0].abs().max(status.rate_jump_radps[1].abs()));
                }
                assert!(statuses.iter().all(|s| !s.second_fault), "seed {seed}, gust {gust:?}");
            }
            assert!(largest_jump > threshold, "the gusts crossed the threshold: {largest_jump}");
            // A maneuver: 60 °/s roll and pitch rate commands at 1 Hz for 3 s.
            let start_s = bench.time_s();
            let mut statuses = Vec::new();
            while bench.time_s() < start_s + 3.0 {
                let phase = 2.0 * core::f32::consts::PI * (bench.time_s() - start_s);
                let amplitude = 60.0f32.to_radians();
                let setpoint = Vec3::new(amplitude * libm::sinf(phase), amplitude * libm::cosf(phase) - amplitude, 0.0);
                statuses.push(bench.step(&faults, setpoint, Vec3::zeros()));
            }
            let last = bench.run(&faults, bench.time_s() + 1.0).last().expect("statuses").1;
            assert!(statuses.iter().all(|s| !s.second_fault) && !last.second_fault, "seed {seed}");
            assert_eq!(last.second_rotor, None);
            assert_eq!(last.identification.map(|i| i.rotor), Some(1));
        }
    }

    #[test]
    fn a_partial_first_jump_is_completed_by_the_next_period_and_no_opposite_rotor_when_the_thrust_changes() {
        // 45 % on rotor 2 starting 70 % into a period: the first jump shows
        // 0.135, the next period the remaining 0.315, beyond the refinement
        // gate (0.15), which is taken whole; then a collective of 0.8-1.2 W
        // at 0.5 Hz moves the rotor's thrust (with the estimate held at
        // 0.135, the unmodelled 0.3 moved the residual along the signature).
        for seed in 1..=3 {
            let faults = [step_fault(2, 0.45, 3.007)];
            let mut bench = Bench::new(seed);
            bench.run(&faults, 5.0);
            let mut statuses = Vec::new();
            while bench.time_s() < 11.0 {
                let phase = core::f32::consts::PI * (bench.time_s() - 5.0);
                bench.collective_n = S500.weight_n() * (1.0 + 0.2 * libm::sinf(phase));
                statuses.push(bench.step(&faults, Vec3::zeros(), Vec3::zeros()));
            }
            let identification = statuses.last().and_then(|s| s.identification).expect("identified");
            assert_eq!(identification.rotor, 2);
            assert!(identification.loss_at_detection < 0.2, "a partial first jump: {identification:?}");
            assert!((identification.loss - 0.45).abs() < 0.02, "completed: {identification:?}");
            assert!(statuses.iter().all(|s| !s.second_fault), "seed {seed}");
        }
    }

    #[test]
    fn a_late_refinement_is_no_opposite_rotor() {
        // 45 % on rotor 1 starting 70 % into a period, the first jump 0.135;
        // a kick in the next period hides the remaining 0.315 from the first
        // refinement, and the gate then holds the estimate at 0.135.
        // Widening the gate at 6 s lets the refinement run long after the
        // monitor settled, moving the residual by 0.3 · 24.7 °/s along minus
        // the signature.
        for seed in 1..=3 {
            let faults = [step_fault(1, 0.45, 3.007)];
            let mut bench = Bench::new(seed);
            bench.run(&faults, 3.01);
            let rest_radps = (0.45 - 0.135) * 24.72f32.to_radians();
            bench.step(&faults, Vec3::zeros(), Vec3::new(0.0, -rest_radps / PERIOD_S, 0.0));
            let held = bench.run(&faults, 6.0).last().and_then(|(_, s)| s.identification).expect("identified");
            assert!(held.loss < 0.2 && held.samples <= 2, "held: {held:?}");
            bench.config.refinement_gate = 0.5;
            let statuses = bench.run(&faults, 9.0);
            let refined = statuses.last().and_then(|(_, s)| s.identification).expect("identified");
            assert!(refined.samples > bench.config.refinement_periods, "refined: {refined:?}");
            assert!(refined.loss > 0.35, "refined: {refined:?}");
            assert_eq!(second_fault_latched_at_s(&statuses), None, "seed {seed}");
        }
    }

    #[test]
    fn a_ramped_single_fault_is_one_rotor_whose_loss_grows() {
        for (rotor, seed) in [(1, 1), (2, 2), (3, 3), (4, 4)] {
            // 50 % over 4 s: detected early in the ramp, growing long after
            // the refinement is over.
            let faults = [BenchFault { rotor, loss: 0.5, at_s: 3.0, ramp_s: 4.0 }];
            let mut bench = Bench::new(seed);
            let statuses = bench.run(&faults, 10.0);
            let last = statuses.last().expect("statuses").1;
            let identification = last.identification.expect("identified");
            assert_eq!(identification.rotor, rotor as u8, "rotor {rotor}");
            assert!(identification.detected_at_s < 5.0, "{identification:?}");
            assert!(identification.loss < 0.3, "identified early in the ramp: {identification:?}");
            assert_eq!(second_fault_latched_at_s(&statuses), None, "rotor {rotor}");
            assert_eq!(last.second_rotor, None);
        }
    }

    #[test]
    fn two_rotors_failing_in_the_same_period_are_identified_as_two() {
        for (a, b) in [(1, 2), (2, 3), (3, 4), (4, 1)] {
            let faults = [step_fault(a, 0.3, 3.0), step_fault(b, 0.2, 3.0)];
            let mut bench = Bench::new(u64::try_from(a).unwrap_or(0));
            let statuses = bench.run(&faults, 4.5);
            let last = statuses.last().expect("statuses").1;
            // The larger loss is the identification.
            assert_identified(&last, a, 0.3, 3.01, &std::format!("{a} and {b}"));
            let second = last.second_rotor.expect("a second rotor");
            assert_eq!(second.rotor, b as u8);
            assert!((second.loss - 0.2).abs() < 0.02, "{second:?}");
            let latched_at_s = second_fault_latched_at_s(&statuses);
            assert!(latched_at_s.is_some_and(|t| t < 3.15), "{a} and {b}: latched at {latched_at_s:?}");
            let applied = bench.detector.applied_losses();
            assert!((applied[a - 1] - 0.3).abs() < 0.02 && (applied[b - 1] - 0.2).abs() < 0.02, "{applied:?}");
        }
    }

    /// The review's case: in the "+" layout any jump on both axes matches a
    /// pair, so a one-period kick with no fault (a gust) must not be taken
    /// for two lost rotors: a pair is identified only once the residual
    /// stays (`PAIR_CONFIRM_PERIODS`).
    #[test]
    fn a_one_period_kick_on_both_axes_is_no_pair_of_lost_rotors() {
        for (seed, kick_degps, signs) in [(1, 5.0f32, [1.0f32, 1.0]), (2, 8.0, [-1.0, 1.0]), (3, 5.0, [1.0, -1.0])] {
            let mut bench = Bench::new(seed);
            let mut statuses = bench.run(&[], 3.0);
            // One period of angular acceleration: the rates jump by the kick.
            let kick = kick_degps.to_radians() / PERIOD_S;
            let t_s = bench.time_s();
            statuses.push((t_s, bench.step(&[], Vec3::zeros(), Vec3::new(signs[0] * kick, signs[1] * kick, 0.0))));
            statuses.extend(bench.run(&[], 5.0));
            let last = statuses.last().expect("statuses").1;
            assert_eq!(last.identification, None, "kick {kick_degps} °/s, seed {seed}");
            assert!(statuses.iter().all(|(_, s)| !s.second_fault && s.second_rotor.is_none()), "seed {seed}");
            assert!(statuses.iter().any(|(_, s)| s.unexplained_jump), "the kick was seen and dismissed");
        }
    }

    #[test]
    fn a_single_fault_names_no_second_rotor() {
        for rotor in 1..=4 {
            let mut bench = Bench::new(10 + rotor as u64);
            let statuses = bench.run(&[step_fault(rotor, 0.4, 3.0)], 8.0);
            let last = statuses.last().expect("statuses").1;
            assert_eq!(last.identification.map(|i| i.rotor), Some(rotor as u8));
            assert!(statuses.iter().all(|(_, s)| s.second_rotor.is_none() && !s.second_fault), "rotor {rotor}");
        }
    }

    /// The rotors a status names, with their losses, sorted by rotor.
    fn named_rotors(status: &FdiStatus) -> Vec<(u8, f32)> {
        let mut named: Vec<(u8, f32)> = status.identification.map(|i| (i.rotor, i.loss)).into_iter().collect();
        named.extend(status.second_rotor.map(|s| (s.rotor, s.loss)));
        named.sort_by_key(|(rotor, _)| *rotor);
        named
    }

    #[test]
    fn two_opposite_rotors_failing_in_the_same_period_are_identified_from_the_vertical_and_the_yaw() {
        // Equal losses cancel in Δp, Δq; unequal ones first read as one
        // rotor losing the difference. Onsets at the start of a period and
        // 40 % into one.
        let cases = [(1, 3, 1.0, 1.0), (2, 4, 1.0, 1.0), (3, 1, 1.0, 1.0), (4, 2, 1.0, 1.0), (1, 3, 0.6, 0.3)];
        let mut worst_error = 0.0f32;
        for (a, c, loss_a, loss_c) in cases {
            for (seed, at_s) in [(1, 3.0), (2, 3.004), (3, 3.0)] {
                let faults = [step_fault(a, loss_a, at_s), step_fault(c, loss_c, at_s)];
                let mut bench = Bench::new(seed);
                let statuses = bench.run(&faults, 3.5);
                let case = std::format!("rotors {a} ({loss_a}) and {c} ({loss_c}) at {at_s} s, seed {seed}");
                let latched_at_s = second_fault_latched_at_s(&statuses);
                assert!(latched_at_s.is_some_and(|t| t < at_s + 0.1), "{case}: latched at {latched_at_s:?}");
                let last = statuses.last().expect("statuses").1;
                let mut expected = [(a as u8, loss_a), (c as u8, loss_c)];
                expected.sort_by_key(|(rotor, _)| *rotor);
                let named = named_rotors(&last);
                assert_eq!(named.iter().map(|(r, _)| *r).collect::<Vec<_>>(), [expected[0].0, expected[1].0], "{case}");
                for ((_, found), (_, loss)) in named.iter().zip(expected) {
                    worst_error = worst_error.max((found - loss).abs());
                    assert!((found - loss).abs() <= 0.03, "{case}: {named:?}");
                }
                let applied = bench.detector.applied_losses();
                assert!(applied[a - 1] > 0.2 && applied[c - 1] > 0.2, "{case}: the mixer gets both: {applied:?}");
            }
        }
        std::println!("two opposite rotors in one period: worst loss error {worst_error:.4}");
    }

    #[test]
    fn a_vertical_drop_without_its_yaw_is_no_pair_of_lost_rotors() {
        // An unmodelled vertical force (a lift-off, a gust on the airframe)
        // of 1 and 3 m/s², lasting, with no fault: the watch opens and the
        // yaw refuses it.
        for (seed, drop_mps2) in [(1, 1.0f32), (2, 3.0), (3, -3.0)] {
            let mut bench = Bench::new(seed);
            let mut statuses = bench.run(&[], 3.0);
            bench.specific_force_offset_mps2 = -drop_mps2;
            statuses.extend(bench.run(&[], 5.0));
            assert!(statuses.iter().all(|(_, s)| s.identification.is_none()), "drop {drop_mps2}, seed {seed}");
            // A single fault afterwards is still one rotor.
            let statuses = bench.run(&[step_fault(2, 0.4, 5.5)], 7.0);
            let last = statuses.last().expect("statuses").1;
            assert_identified(&last, 2, 0.4, 5.51, &std::format!("drop {drop_mps2}, seed {seed}"));
            assert!(statuses.iter().all(|(_, s)| s.second_rotor.is_none()), "drop {drop_mps2}, seed {seed}");
        }
    }
}
