//! The emergency state machine of section 2 (Fig. 1): after the fault
//! detector identifies a loss it holds the vehicle until it has stabilised,
//! takes the companion's candidate sites (flying an expanding square to
//! look for one while none is in view), lets the decision maker choose,
//! flies the landing trajectory and detects the touchdown; or, when the
//! vehicle cannot stay controllable or the search finds nothing in time,
//! steers over the emptiest area in view and cuts the motors (the safe
//! crash). Every transition carries its reason, for telemetry.

use super::decision::{self, CriteriaWeights, RankingContext, Verdict};
use super::landing_trajectory::{DescentProfile, LandingPlan, MotionLimits};
use super::{LandingReport, SiteCandidate};
use crate::fdi::Identification;
use crate::math::{EulerAngles, Quaternion, Vec3};
use crate::trajectory::Reference;

coded_enum! {
    /// The phases of the emergency, with their telemetry codes, numbered in
    /// the order a landing goes through them.
    pub enum Phase {
        /// No fault: the scenario's trajectory flies.
        #[default]
        Nominal = 0 => "nominal",
        /// A fault was identified; holding position until the attitude settles.
        FaultDetected = 1 => "fault detected",
        /// Settled; waiting for the companion's candidate sites.
        Stabilised = 2 => "stabilised",
        /// No landable site in view: flying an expanding square at the current
        /// altitude, so the camera sees new ground, until one is.
        Searching = 3 => "searching",
        /// The decision maker chose a site.
        SiteSelected = 4 => "site selected",
        /// Flying over the site at the current altitude.
        Approaching = 5 => "approaching",
        /// Going down over the site.
        Descending = 6 => "descending",
        /// On the ground, motors stopped.
        Landed = 7 => "landed",
        /// Not controllable, or nowhere to land: over the emptiest area, motors cut.
        SafeCrash = 8 => "safe crash",
    }
}

coded_enum! {
    /// Why the last transition happened.
    pub enum TransitionReason {
        /// No transition yet.
        #[default]
        None = 0 => "",
        /// The detector latched an identification (section 4.4).
        FaultIdentified = 1 => "fault identified",
        /// Body rates and tilt stayed small for the settling time.
        AttitudeSettled = 2 => "attitude settled",
        /// The decision maker ranked a report and chose a site.
        SiteChosen = 3 => "site chosen",
        /// A trajectory to the site was planned.
        TrajectoryPlanned = 4 => "trajectory planned",
        /// A newer report found the site no longer free: another was chosen,
        /// and at the next step the trajectory is re-planned from the current
        /// reference.
        SiteChanged = 5 => "site changed",
        /// The approach ended over the site.
        OverSite = 6 => "over site",
        /// Near the ground and no longer sinking.
        TouchdownDetected = 7 => "touchdown",
        /// The identified loss is beyond the survivable limit.
        LossBeyondLimit = 8 => "loss beyond limit",
        /// Tilt beyond its limit, roll/pitch saturation that did not end, or an
        /// estimate that stayed invalid: the motors are cut at once.
        ControlLost = 9 => "control lost",
        /// Over the emptiest area (or out of time to reach it): motors cut.
        MotorsCut = 10 => "motors cut",
        /// A second faulty rotor (found with the first or after it): the mixer
        /// compensates both (eq. 25 per rotor), but two rotors down leave too
        /// little authority to land on (docs/paper.md, "Controllability").
        SecondFault = 11 => "second fault",
        /// Two reports found the site blocked and none offered another: hold
        /// where the reference is and wait for the next report.
        SiteBlocked = 12 => "site blocked",
        /// A report after the vehicle stabilised held no landable site: the
        /// search pattern begins.
        NoSiteInView = 13 => "no site in view",
        /// The search pattern ran out of time or radius without a landable site.
        SearchFailed = 14 => "search failed",
    }
}

/// Settings of the emergency logic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmergencyConfig {
    /// Whether the emergency logic runs; off, the flight code is exactly
    /// what it was without it.
    pub enabled: bool,
    /// Largest identified loss the vehicle is flown down with `[-]`. At
    /// hover the faulty rotor needs (1 − f)·Ω² = Ω_hover², which the S500
    /// reaches up to f = 1 − (Ω_hover/Ω_max)² = 0.524; beyond it no
    /// allocation holds both yaw and the weight (the safe crash then gives
    /// up yaw). The default, 0.5, leaves that rotor 5 % of its thrust range
    /// for control: Fig. 7's 50 % is the largest loss the paper flies.
    pub max_survivable_loss: f32,
    /// Limits of the healthy vehicle; they shrink with the loss.
    pub limits: MotionLimits,
    /// Share of the limits left at the survivable loss `[-]`.
    pub min_limit_fraction: f32,
    /// The descent's flare height, touchdown speed and gravity.
    pub profile: DescentProfile,
    /// How long rates and tilt must stay small before the vehicle counts as
    /// stabilised `[s]`.
    pub settle_s: f32,
    /// Roll and pitch rates below which the vehicle is settling `[rad/s]`.
    pub settled_rate_radps: f32,
    /// Angle between the body's z axis and the lift the position loop's
    /// trim asks for (its integral, plus gravity) below which the vehicle
    /// is settling `[rad]`: level in still air, leaning into a wind.
    pub settled_tilt_rad: f32,
    /// Tilt beyond which control counts as lost `[rad]`.
    pub lost_control_tilt_rad: f32,
    /// Roll/pitch saturation lasting longer than this counts as lost
    /// control `[s]`.
    pub lost_control_saturation_s: f32,
    /// An estimate reported invalid for longer than this counts as lost
    /// control `[s]`. The estimator re-aligns after a divergence, so one
    /// invalid step is no reason to cut the motors.
    pub lost_control_estimate_s: f32,
    /// An identified loss beyond the survivable limit decides the safe
    /// crash once it has stayed beyond it this long `[s]`: the detector
    /// refines its first estimate over 9 periods, and a noisy first jump
    /// of a 48 % loss can read above a 50 % limit.
    pub loss_beyond_limit_s: f32,
    /// A report's clearance below the vehicle decides a cut where it is only
    /// while the report is this young `[s]`...
    pub nadir_report_max_age_s: f32,
    /// ...and was taken within this horizontal distance of here `[m]`.
    pub nadir_report_max_offset_m: f32,
    /// Below this height the reports are no longer used to re-plan: the
    /// footprint is too small to see the site's surroundings `[m]`.
    pub replan_min_altitude_m: f32,
    /// How far the healthy vehicle may fly to a site `[m]`.
    pub max_reach_m: f32,
    /// The search pattern's first leg `[m]`; leg k is `(k / 2 + 1)` times
    /// it, an expanding square. At most the camera footprint's width at the
    /// search altitude (20 m at 10 m for a 90° camera), so that each lap
    /// sees the ground next to the last one's.
    pub search_leg_m: f32,
    /// Longest time spent searching, over all searches of the emergency,
    /// before the safe crash is decided `[s]`. Two minutes: a small
    /// multirotor's battery lasts some ten, and the damaged vehicle flies
    /// the legs at 1-2 m/s, stopping at each corner.
    pub search_time_s: f32,
    /// The search's corners stay within this distance of where it began `[m]`.
    pub search_radius_m: f32,
    /// A vehicle that can still fly but found nowhere to land descends over
    /// the emptiest area to this height before the motors are cut `[m]`:
    /// a fall from there is slow enough to spare what it hits.
    pub search_failed_cut_altitude_m: f32,
    /// The decision maker's weights.
    pub weights: CriteriaWeights,
    /// Within this horizontal distance of the emptiest area the motors
    /// are cut `[m]`.
    pub safe_crash_radius_m: f32,
    /// Longest time spent steering toward the emptiest area before the
    /// motors are cut anyway `[s]`.
    pub safe_crash_steer_s: f32,
    /// Below this height a second fault no longer switches to the safe
    /// crash `[m]`.
    pub second_fault_min_altitude_m: f32,
    /// Sinking faster than this while steering shows the vehicle cannot
    /// hold itself up: the motors are cut where it is `[m/s]`.
    pub safe_crash_sink_mps: f32,
    /// Distance to people, buildings and roads below the vehicle at which
    /// it cuts where it is rather than steer `[m]`.
    pub safe_crash_clearance_m: f32,
    /// Estimated height below which the vehicle may be on the ground `[m]`.
    pub landed_altitude_m: f32,
    /// Share of the weight below which the demanded thrust shows the ground
    /// carrying the vehicle `[-]`: the touchdown's second witness, for an
    /// estimate that stays above the site's ground (the first is the
    /// estimate reaching it). In the final descent the reference sinks at a
    /// constant speed, so in the air the thrust equals the weight; once the
    /// ground stops the vehicle the position error grows and the position
    /// loop throttles down. The estimated vertical speed is no witness: the
    /// sonar is blind below 0.2 m and the estimate keeps sinking for
    /// seconds after the contact.
    pub landed_thrust_fraction: f32,
    /// How long both must hold `[s]`.
    pub landed_s: f32,
    /// In the final descent the touchdown is detected as soon as the
    /// estimated height is this far below the site's ground `[m]`: the
    /// estimate keeps sinking with the descent's reference after the
    /// contact, at the touchdown speed (3 cm in 0.1 s), and near the ground
    /// it is within about 5 mm of the truth in aela-land, -crowded and
    /// -search. 1 cm stopped the motors in the air over one of the 200
    /// worlds of the landing campaign (its worst touchdown 0.428 m/s
    /// against 0.325); from 3 cm every touchdown is the same.
    pub touchdown_below_site_m: f32,
    /// Height above the site below which the final descent waits for a
    /// lull while the vehicle tilts more than
    /// [`EmergencyConfig::lull_wait_tilt_rad`] `[m]`. Holding position
    /// against a gust is leaning into it (13° for 5 m/s, the power-law
    /// wind's 2.6-3.3 m/s within 0.5 m of the ground, light turbulence's
    /// σ_u 1.5 m/s there), so the tilt at the contact is the gust's: 41 of
    /// the 200 windy landing worlds touched down slowly but beyond 10°.
    /// 0.35 m is 1.75 s of the windy final descent's 0.2 m/s
    /// ([`EmergencyConfig::windy_touchdown_speed_mps`]), shorter than the
    /// gusts' time near the ground (8 s); the vertical gusts (σ_w 0.77 m/s) move
    /// the waiting vehicle by up to 0.2 m, and waiting at 0.2 m put it on
    /// the ground during the wait (tilted, since it waits) in 3 of the
    /// windy worlds. In still air the damaged vehicle never tilts enough to
    /// wait (docs/paper.md, "The detector under them").
    pub lull_height_m: f32,
    /// Lowest height above the site the final descent waits at `[m]`: a
    /// wait that begins lower (the gust came in the last 0.2 m) first climbs
    /// back to it. The vertical gusts move a waiting vehicle by up to 0.2 m,
    /// and a wait begun a few centimetres up (held there leaning 10-20°)
    /// was put on the ground tilted by the next downdraft in 3 of the 200
    /// windy worlds.
    pub lull_floor_m: f32,
    /// Estimated height above the site below which the final descent no
    /// longer waits, and a wait the gusts brought down there ends, the plan
    /// going on from the vehicle's height `[m]`: the vehicle may be touching
    /// (at the contact the estimate read up to 4 cm above the ground), and
    /// climbing back from a contact lifted 2 of the windy worlds off the
    /// ground unbalanced (the ground had levelled the vehicle without the
    /// gyroscope seeing it turn), to crash metres away.
    pub lull_commit_height_m: f32,
    /// Speed of the final descent when the landing is planned in a wind
    /// `[m/s]`, instead of the profile's: the gusts add their own speed at
    /// the contact, the vertical ones (σ_w 0.77 m/s, through the induced
    /// inflow) 0.05-0.15 m/s and the horizontal drift 0.3-0.55 m/s, so at
    /// 0.3 m/s 11 of the 200 windy worlds touched down at 0.5-0.7 m/s.
    pub windy_touchdown_speed_mps: f32,
    /// Horizontal trim from which the landing counts as planned in a wind
    /// `[m/s²]` (`EmergencyInputs::trim_acceleration_world_mps2`): a 3°
    /// lean, where 5 m/s asks 2.3 m/s² (13°) and the still-air worlds trim
    /// only the model's small errors.
    pub windy_trim_mps2: f32,
    /// Tilt beyond which the final descent waits `[rad]`.
    pub lull_wait_tilt_rad: f32,
    /// Tilt below which a waiting descent goes on `[rad]`: below the wait's
    /// 8.5°, so that one step's wobble does not start and stop it.
    pub lull_go_tilt_rad: f32,
    /// The longest the final descent waits in all `[s]`: the battery's
    /// share of a landing, after which it goes down whatever the air. A
    /// gust near the ground lasts about L_u/V = 23 m / 2.9 m/s = 8 s
    /// (MIL-HDBK-1797 at 10 ft, the power-law wind at 0.35 m): 10 s ran out
    /// with the vehicle still tilted beyond 10° in 42 of the 200 windy
    /// worlds, 30 s in 7.
    pub lull_max_wait_s: f32,
    /// How much longer the final descent waits, past
    /// [`EmergencyConfig::lull_max_wait_s`], for the tilt to come under
    /// the wait's own [`EmergencyConfig::lull_wait_tilt_rad`] instead of
    /// the go's, and waits again above it `[s]`: going at once, at whatever
    /// tilt the gust held, 8 of the 200 windy worlds touched down beyond
    /// 10°, at 0.5 m/s or more, or tipped over.
    pub lull_last_wait_s: f32,
    /// Tilt beyond which control counts as lost while the vehicle spins in
    /// relaxed hover or spins up to it `[rad]`: the body z axis leans by
    /// the equilibrium's own tilt (8-9° with a propeller gone) and by up
    /// to 42° in the spin-up (docs/paper.md, "Relaxed hover"), so the
    /// yaw-keeping 40° would cut a vehicle that is about to hover. 60° is
    /// the equilibrium search's own bound (n̄_z ≥ cos 60°).
    pub relaxed_lost_control_tilt_rad: f32,
    /// [`EmergencyConfig::replan_min_altitude_m`] in relaxed hover `[m]`.
    /// The camera leans with the body by the equilibrium's tilt (up to 16°
    /// with a propeller gone) and turns with the spin, so the border of a
    /// 90° image comes nearer the point below by tan 45°/tan(45° − 16°) =
    /// 1.8 times: the reports see a site's surroundings from 1.8 × 4 m ≈
    /// 7.2 m only, and below it they read the border as an obstacle.
    pub relaxed_replan_min_altitude_m: f32,
    /// In relaxed hover the touchdown is the spin's end: below
    /// [`EmergencyConfig::landed_altitude_m`], body rates under this show
    /// the ground holding the vehicle `[rad/s]`. A quarter of the S500's
    /// slowest spin beyond the limit (17 rad/s at 60 %); the thrust test of
    /// the yaw-keeping landing takes 0.3 s, in which the spinning vehicle,
    /// stopped by the ground, lifts off again unbalanced.
    pub relaxed_landed_rate_radps: f32,
    /// The maneuver tilt limit in relaxed hover on two opposite rotors
    /// `[rad]`. Their thrust difference torques the body about one axis
    /// only, which the spin turns round: the thrust axis is steered with
    /// half the authority of three rotors and at 95 % of the thrust. With
    /// the loss's 10° the position diverges in 14 of the 23 losses one
    /// after the other of the 50-world campaign; with 4°, 20 land and the
    /// other 3 are still on their way at 90 s
    /// (`two_opposite_propellers_gone_over_50_worlds` in tests/tests/aela.rs).
    /// The spin's gyroscopic stiffness bounds it at 6° (the torque half the
    /// room leaves, averaged over the spin, turns the axis at 0.083 rad/s,
    /// which the position loop's 0.8 /s asks of a 6° tilt: docs/paper.md,
    /// "Landing in relaxed hover").
    pub relaxed_two_rotor_tilt_rad: f32,
    /// Time constant of the share of the time the identified rotor has been
    /// commanded at its top speed, the remaining authority a yaw-keeping
    /// landing is judged by in flight `[s]`.
    pub saturation_window_s: f32,
    /// Share of that time beyond which yaw is given up and the landing is
    /// flown in relaxed hover, whatever the identified loss `[-]`. At its
    /// top speed the faulty rotor gives no more thrust: the yaw torque is
    /// cut first, then the roll and pitch the position needs. In still air
    /// a loss up to the survivable limit leaves some 5 % of that rotor's
    /// range at hover, and over the 200 worlds of 10-50 % the share peaks
    /// at 0.23; leaning into a 5 m/s wind, losses of 0.41-0.50 hold that
    /// rotor at 4500 rpm for good (share 0.92-1.0 in every windy world
    /// that then drifted off or hit the ground faster than 1 m/s:
    /// docs/paper.md, "Landing in relaxed hover").
    pub saturated_share_for_relaxed: f32,
    /// Below this height the share no longer gives up yaw: the spin-up's
    /// transition loses up to 2.4 m (docs/paper.md, "Relaxed hover") `[m]`.
    pub saturated_relaxed_min_altitude_m: f32,
    /// Time over which the peak of the spinning vehicle's position error
    /// decays `[s]`: 5 s, the window over which docs/paper.md measures the
    /// spin's position error (0.14 m on average, 0.21 m at worst). A site
    /// chosen in relaxed hover needs the companion's clearance plus that
    /// peak.
    pub position_error_window_s: f32,
}

impl Default for EmergencyConfig {
    fn default() -> Self {
        EmergencyConfig {
            enabled: false,
            max_survivable_loss: 0.5,
            limits: MotionLimits::default(),
            min_limit_fraction: 0.5,
            profile: DescentProfile { flare_altitude_m: 1.5, touchdown_speed_mps: 0.3, gravity_mps2: 9.80665 },
            settle_s: 1.0,
            settled_rate_radps: 0.35,
            settled_tilt_rad: 15f32.to_radians(),
            lost_control_tilt_rad: 40f32.to_radians(),
            lost_control_saturation_s: 1.0,
            lost_control_estimate_s: 0.5,
            loss_beyond_limit_s: 0.1,
            nadir_report_max_age_s: 1.5,
            nadir_report_max_offset_m: 2.0,
            replan_min_altitude_m: 4.0,
            max_reach_m: 30.0,
            search_leg_m: 10.0,
            search_time_s: 120.0,
            search_radius_m: 40.0,
            search_failed_cut_altitude_m: 1.0,
            weights: CriteriaWeights::default(),
            safe_crash_radius_m: 1.0,
            safe_crash_steer_s: 20.0,
            safe_crash_sink_mps: 1.5,
            second_fault_min_altitude_m: 3.0,
            safe_crash_clearance_m: 4.0,
            landed_altitude_m: 0.5,
            landed_thrust_fraction: 0.85,
            landed_s: 0.3,
            touchdown_below_site_m: 0.03,
            lull_height_m: 0.35,
            lull_floor_m: 0.2,
            lull_commit_height_m: 0.05,
            lull_wait_tilt_rad: 8.5f32.to_radians(),
            lull_go_tilt_rad: 7f32.to_radians(),
            lull_max_wait_s: 30.0,
            lull_last_wait_s: 15.0,
            windy_touchdown_speed_mps: 0.2,
            windy_trim_mps2: 0.5,
            relaxed_lost_control_tilt_rad: 60f32.to_radians(),
            relaxed_replan_min_altitude_m: 8.0,
            relaxed_landed_rate_radps: 4.0,
            relaxed_two_rotor_tilt_rad: 4f32.to_radians(),
            saturation_window_s: 2.0,
            saturated_share_for_relaxed: 0.9,
            saturated_relaxed_min_altitude_m: 4.0,
            position_error_window_s: 5.0,
        }
    }
}

/// What the emergency logic reads at one step.
#[derive(Clone, Copy, Debug)]
pub struct EmergencyInputs<'a> {
    /// Flight time `[s]`.
    pub time_s: f32,
    /// The detector's latched identification, if any.
    pub identification: Option<Identification>,
    /// The detector's second-fault monitor latched: a lasting residual the
    /// identified rotor does not explain (see `fdi.rs`).
    pub second_fault: bool,
    /// How many rotors the cascade's relaxed hover counts lost: the
    /// identified one, and a second once the detector has confirmed it.
    pub rotors_lost: u8,
    /// Whether the estimate can be trusted (aligned, not diverged).
    pub estimate_valid: bool,
    /// Estimated position `[m]`.
    pub position_world_m: Vec3,
    /// Estimated velocity `[m/s]`.
    pub velocity_world_mps: Vec3,
    /// Estimated attitude.
    pub euler: EulerAngles,
    /// The same attitude as a quaternion (body to world).
    pub attitude: Quaternion,
    /// The acceleration the position loop's integral holds, its trim
    /// against a steady push (a wind's drag) `[m/s²]` (world).
    pub trim_acceleration_world_mps2: Vec3,
    /// Estimated body rates `[rad/s]`.
    pub angular_velocity_body_radps: Vec3,
    /// The scenario trajectory's reference at this instant.
    pub nominal: Reference,
    /// Whether the mixer scaled roll/pitch at the previous step.
    pub roll_pitch_saturated: bool,
    /// The thrust demanded at the previous step over the weight `[-]`.
    pub thrust_fraction: f32,
    /// A report the companion sent since the previous step.
    pub report: Option<&'a LandingReport>,
    /// What the cascade's relaxed hover can do for the identified loss, as
    /// of the previous step.
    pub relaxed_hover: RelaxedHoverStatus,
    /// Whether the mixer left the identified rotor at its top speed at the
    /// previous step.
    pub faulty_rotor_saturated: bool,
    /// What the relaxed hover found leaves for maneuvers, once there is an
    /// equilibrium.
    pub relaxed_room: Option<RelaxedHoverRoom>,
}

/// What a relaxed hover leaves for maneuvers: the figures of its
/// equilibrium that the emergency logic derives its limits from
/// (docs/paper.md, "Landing in relaxed hover").
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RelaxedHoverRoom {
    /// The smallest room from a free rotor's thrust to either of its
    /// limits, `RelaxedHover::margin_n` `[N]`.
    pub margin_n: f32,
    /// The same room of the healthy vehicle at hover `[N]`.
    pub hover_margin_n: f32,
    /// The rotors with thrust to give.
    pub free_rotors: u8,
    /// The collective thrust at the equilibrium `[N]`.
    pub total_thrust_n: f32,
    /// The vehicle's weight `[N]`.
    pub weight_n: f32,
}

impl RelaxedHoverRoom {
    /// The limits this room allows, within `limits` (those of the loss).
    /// Half of the room is left to steering the spin axis; the other half,
    /// on every free rotor, is the collective the maneuvers may add,
    /// ΔU = n·margin/2. A tilt θ of the axis costs U/cos θ − U of it, so
    /// cos θ ≥ U/(U + ΔU); the descent must be stoppable within the flare
    /// height h at the acceleration ΔU·g/W it leaves, v ≤ √(v_t² + 2·a·h);
    /// the horizontal speed shrinks with the tilt, which is what stops it.
    pub fn limits(&self, limits: MotionLimits, profile: &DescentProfile) -> MotionLimits {
        let spare_n = 0.5 * f32::from(self.free_rotors) * self.margin_n.max(0.0);
        let total_n = self.total_thrust_n.max(1e-3);
        let tilt_rad = libm::acosf((total_n / (total_n + spare_n)).clamp(-1.0, 1.0));
        let acceleration_mps2 = spare_n * profile.gravity_mps2 / self.weight_n.max(1e-3);
        let v = profile.touchdown_speed_mps;
        let descent_mps = libm::sqrtf(v * v + 2.0 * acceleration_mps2 * profile.flare_altitude_m);
        let tilt = tilt_rad.min(limits.tilt_rad);
        let speed_share = if limits.tilt_rad > 0.0 { tilt / limits.tilt_rad } else { 0.0 };
        MotionLimits {
            horizontal_speed_mps: limits.horizontal_speed_mps * speed_share,
            tilt_rad: tilt,
            descent_speed_mps: descent_mps.min(limits.descent_speed_mps),
        }
    }

    /// The authority left as a share of the healthy vehicle's, margin over
    /// the healthy hover's `[-]`.
    pub fn authority(&self) -> f32 {
        if self.hover_margin_n > 0.0 { self.margin_n / self.hover_margin_n } else { 0.0 }
    }
}

/// Whether the vehicle can hover spinning (docs/paper.md, "Relaxed
/// hover") with the loss identified: what the cascade's equilibrium
/// search found, from the vehicle's own figures.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RelaxedHoverStatus {
    /// The setting is off (or the vehicle is not flying).
    #[default]
    Off,
    /// The loss leaves a hover that keeps yaw: none is needed, and a
    /// loss read beyond the survivable limit is still flown keeping yaw
    /// (with the S500 up to 52.4 %).
    NotNeeded,
    /// The equilibrium is being searched for (at most 1.2 s); the vehicle
    /// spins up meanwhile when it cannot keep yaw.
    Searching,
    /// An equilibrium exists within the rotors' limits, and the vehicle
    /// is flying it or spinning up to it.
    Flyable,
    /// No equilibrium within the rotors' limits (two adjacent rotors gone).
    Infeasible,
}

/// What the emergency logic decided at one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EmergencyOutput {
    /// The phase after this step.
    pub phase: Phase,
    /// The reason of the latest transition.
    pub reason: TransitionReason,
    /// The reference to fly instead of the scenario's, once a fault is in.
    pub reference: Option<Reference>,
    /// The tilt limit the position loop must respect, once a fault is in `[rad]`.
    pub max_tilt_rad: Option<f32>,
    /// True when the motors must stop (landed, or the safe crash).
    pub motors_cut: bool,
    /// The chosen site, or the emptiest area of a safe crash `[m]`.
    pub site_world_m: Option<Vec3>,
    /// Which report the landing site was chosen from: its number among the
    /// reports received since the start, the first 0 (the simulator's camera
    /// frames in order), so a display shows the very report that was ranked.
    /// None in a safe crash, where `site_world_m` is the crash's target.
    pub site_report: Option<u32>,
    /// The clearance the companion reported for `site_world_m`: the site's,
    /// or the emptiest area's distance to people, buildings and roads `[m]`.
    pub site_clearance_m: Option<f32>,
    /// The decision maker's verdict.
    pub verdict: Verdict,
    /// True when the vehicle must fly (and land in) relaxed hover: the
    /// loss is beyond the survivable limit and a relaxed hover exists.
    pub relaxed_hover: bool,
}

/// The emergency logic's state: what every phase shares (the latest
/// report, the plan being flown, the control monitor's clocks), and the
/// phase with what that phase alone needs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Emergency {
    phase: PhaseState,
    reason: TransitionReason,
    /// The latest report received, kept until the next.
    report: Option<LandingReport>,
    /// When and where (estimated position) `report` arrived `[s]`, `[m]`.
    report_received: Option<(f32, Vec3)>,
    /// How many reports have been received; `report` is number this − 1.
    reports_received: u32,
    /// The number of the report `site` was chosen from.
    site_report: u32,
    /// Since when the identified loss has been beyond the limit `[s]`.
    beyond_limit_since_s: Option<f32>,
    /// Since when the estimate has been reported invalid `[s]`.
    estimate_invalid_since_s: Option<f32>,
    /// Since when the mixer has been scaling roll and pitch `[s]`.
    saturated_since_s: Option<f32>,
    /// Whether `report` arrived after the phase it is needed in began.
    report_is_new: bool,
    plan: LandingPlan,
    verdict: Verdict,
    loss: f32,
    phase_since_s: f32,
    /// Time spent searching in earlier searches of this emergency `[s]`;
    /// the current one's is `now − phase_since_s`.
    searched_before_s: f32,
    /// The emptiest area of the reports since the fault with the most
    /// clearance, and that clearance `[m]`.
    emptiest_seen: Option<(Vec3, f32)>,
    /// The reference handed out at the previous step, where re-plans start.
    last_reference: Reference,
    /// Whether the landing is flown in relaxed hover (latched once decided).
    relaxed: bool,
    /// Whether it flies on two rotors: in relaxed hover with two rotors
    /// lost ([`EmergencyInputs::rotors_lost`]).
    two_rotors: bool,
    /// The share of the recent time the identified rotor was at its top
    /// speed, low-passed over [`EmergencyConfig::saturation_window_s`] `[-]`.
    saturated_share: f32,
    /// When that share was last updated `[s]`.
    saturated_share_at_s: f32,
    /// Whether yaw was given up because the faulty rotor stayed at its top
    /// speed (latched): the landing is then flown in relaxed hover.
    yaw_given_up: bool,
    /// Whether the vehicle has spun since the relaxed hover was decided:
    /// only then is the spin's end a touchdown.
    spun: bool,
    /// The room of the relaxed hover flown, and the limits it allows.
    room: Option<(RelaxedHoverRoom, MotionLimits)>,
    /// The horizontal distance between the estimate and the reference in
    /// relaxed hover, its recent peak (decaying over
    /// [`EmergencyConfig::position_error_window_s`]) `[m]`.
    position_error_m: f32,
}

/// A [`Phase`] with what only it needs, tagged with the phase's code. A
/// step changes its variant's fields in place, and a new variant is written
/// only at a transition: the step copies no phase data it does not change.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(u8)]
enum PhaseState {
    #[default]
    Nominal = Phase::Nominal as u8,
    FaultDetected {
        /// Since when rates and tilt have stayed small `[s]`.
        settled_since_s: Option<f32>,
    } = Phase::FaultDetected as u8,
    Stabilised = Phase::Stabilised as u8,
    Searching {
        /// Where this search's square is centred `[m]`.
        centre_world_m: Vec3,
        /// Legs planned so far; the next one to plan is this one.
        legs_planned: u8,
    } = Phase::Searching as u8,
    SiteSelected {
        site: SiteCandidate,
    } = Phase::SiteSelected as u8,
    Approaching {
        site: SiteCandidate,
        /// Reports in a row that found the site blocked.
        blocked_reports: u8,
    } = Phase::Approaching as u8,
    Descending {
        site: SiteCandidate,
        /// Reports in a row that found the site blocked.
        blocked_reports: u8,
        /// Since when the vehicle has been low with little thrust `[s]`.
        landed_since_s: Option<f32>,
        /// Since when the final descent has been waiting low over the site
        /// for the tilt to fall, if it is `[s]`.
        waiting_since_s: Option<f32>,
        /// How long the final descent waited before `waiting_since_s` `[s]`:
        /// the plan is flown that much later.
        waited_s: f32,
    } = Phase::Descending as u8,
    Landed {
        site: SiteCandidate,
    } = Phase::Landed as u8,
    SafeCrash(SafeCrash) = Phase::SafeCrash as u8,
}

impl PhaseState {
    /// The phase's name and telemetry code.
    fn phase(&self) -> Phase {
        match self {
            PhaseState::Nominal => Phase::Nominal,
            PhaseState::FaultDetected { .. } => Phase::FaultDetected,
            PhaseState::Stabilised => Phase::Stabilised,
            PhaseState::Searching { .. } => Phase::Searching,
            PhaseState::SiteSelected { .. } => Phase::SiteSelected,
            PhaseState::Approaching { .. } => Phase::Approaching,
            PhaseState::Descending { .. } => Phase::Descending,
            PhaseState::Landed { .. } => Phase::Landed,
            PhaseState::SafeCrash(_) => Phase::SafeCrash,
        }
    }
}

/// The safe crash: where it comes down, and how far it has got.
#[derive(Clone, Copy, Debug, PartialEq)]
struct SafeCrash {
    /// The point it comes down over: below the vehicle, or the emptiest
    /// area in view `[m]`.
    target_world_m: Option<Vec3>,
    /// The companion's clearance there `[m]`.
    clearance_m: Option<f32>,
    /// Whether the motors have been cut.
    motors_cut: bool,
    /// Whether the way down is planned: it is, once the stop (or the
    /// steering over the target) that begins the crash has ended.
    descent_planned: bool,
}

impl Emergency {
    /// One step.
    pub fn update(&mut self, config: &EmergencyConfig, inputs: &EmergencyInputs<'_>) -> EmergencyOutput {
        let now_s = inputs.time_s;
        if let Some(report) = inputs.report {
            self.report = Some(*report);
            self.report_received = Some((now_s, inputs.position_world_m));
            self.reports_received = self.reports_received.saturating_add(1);
            self.report_is_new = true;
        }
        if let Some(report) = inputs.report
            && !matches!(self.phase, PhaseState::Nominal)
            && let Some(point) = report.emptiest_world_m
            && self.emptiest_seen.is_none_or(|(_, clearance)| report.emptiest_clearance_m > clearance)
        {
            self.emptiest_seen = Some((point, report.emptiest_clearance_m));
        }
        if matches!(self.phase, PhaseState::Nominal) {
            let Some(identification) = inputs.identification else {
                self.last_reference = inputs.nominal;
                return self.output(config, None);
            };
            self.loss = identification.loss;
            self.enter(PhaseState::FaultDetected { settled_since_s: None }, TransitionReason::FaultIdentified, now_s);
            // Stop where the scenario's reference is heading, from its
            // current state, so the hold starts without a jump.
            let start = inputs.nominal;
            let stop = self.stopping_point_m(config, &start);
            self.plan_to(config, &start, now_s, stop, false);
        }
        if let Some(identification) = inputs.identification {
            // The detector refines its estimate over the first periods.
            self.loss = identification.loss;
        }
        self.watch_control(config, inputs);
        match self.phase {
            PhaseState::Nominal | PhaseState::Landed { .. } => {}
            PhaseState::FaultDetected { .. } => self.settle(config, inputs),
            PhaseState::Stabilised => {
                if self.report_is_new {
                    match self.choose_site(config, inputs.position_world_m) {
                        Some(site) => {
                            self.enter(PhaseState::SiteSelected { site }, TransitionReason::SiteChosen, now_s)
                        }
                        None => self.begin_search(config, now_s),
                    }
                }
            }
            PhaseState::Searching { .. } => self.search(config, inputs),
            PhaseState::SiteSelected { site } => {
                let start = self.last_reference;
                // In relaxed hover the trim holds the spin's own lean, not a wind.
                let trim = if self.relaxed { Vec3::zeros() } else { inputs.trim_acceleration_world_mps2 };
                let profile = descent_profile(config, trim);
                self.plan =
                    LandingPlan::new(&start, now_s, site.position_world_m, &self.limits(config), &profile, true);
                let approaching = PhaseState::Approaching { site, blocked_reports: 0 };
                self.enter(approaching, TransitionReason::TrajectoryPlanned, now_s);
            }
            PhaseState::Approaching { .. } | PhaseState::Descending { .. } => self.fly_down(config, inputs),
            PhaseState::SafeCrash(_) => self.crash(config, inputs),
        }
        let reference = match self.phase {
            // At rest on the site where the vehicle touched down: the
            // descent's reference sinks on below the ground after the
            // contact (to −0.75 m in aela-crowded), and so does the
            // estimate for seconds (the sonar is blind below 0.2 m).
            PhaseState::Landed { site } if self.phase_since_s == now_s => Reference {
                position_world_m: Vec3::new(
                    inputs.position_world_m.x,
                    inputs.position_world_m.y,
                    site.position_world_m.z,
                ),
                velocity_world_mps: Vec3::zeros(),
                acceleration_world_mps2: Vec3::zeros(),
                ..self.last_reference
            },
            PhaseState::Landed { .. } => self.last_reference,
            // Waiting for a lull: the plan's time stands still, and so does
            // the reference, at the height where the wait began.
            PhaseState::Descending { waiting_since_s: Some(since_s), waited_s, .. } => Reference {
                velocity_world_mps: Vec3::zeros(),
                acceleration_world_mps2: Vec3::zeros(),
                ..self.plan.reference_at(since_s - waited_s)
            },
            PhaseState::Descending { waited_s, .. } => self.plan.reference_at(now_s - waited_s),
            _ => self.plan.reference_at(now_s),
        };
        self.last_reference = reference;
        self.output(config, Some(reference))
    }

    fn output(&self, config: &EmergencyConfig, reference: Option<Reference>) -> EmergencyOutput {
        let active = !matches!(self.phase, PhaseState::Nominal);
        let limits = self.limits(config);
        let (site, motors_cut) = match self.phase {
            PhaseState::SiteSelected { site }
            | PhaseState::Approaching { site, .. }
            | PhaseState::Descending { site, .. } => (Some(site), false),
            PhaseState::Landed { site } => (Some(site), true),
            _ => (None, false),
        };
        let (site_world_m, site_clearance_m, motors_cut) = match self.phase {
            PhaseState::SafeCrash(crash) => (crash.target_world_m, crash.clearance_m, crash.motors_cut),
            _ => (site.map(|s| s.position_world_m), site.map(|s| s.clearance_m), motors_cut),
        };
        EmergencyOutput {
            phase: self.phase.phase(),
            reason: self.reason,
            reference,
            max_tilt_rad: active.then_some(limits.tilt_rad),
            motors_cut,
            site_world_m,
            site_report: site.map(|_| self.site_report),
            site_clearance_m,
            verdict: self.verdict,
            relaxed_hover: (self.relaxed || self.yaw_given_up)
                && !matches!(self.phase, PhaseState::Landed { .. } | PhaseState::SafeCrash(_)),
        }
    }

    fn limits(&self, config: &EmergencyConfig) -> MotionLimits {
        let limits = match self.room {
            // Flying the equilibrium (spinning), its room is the authority.
            Some((_, limits)) if self.relaxed && self.spun => limits,
            _ => config.limits.for_loss(self.loss, config.max_survivable_loss, config.min_limit_fraction),
        };
        let tilt_rad =
            if self.two_rotors { limits.tilt_rad.min(config.relaxed_two_rotor_tilt_rad) } else { limits.tilt_rad };
        MotionLimits { tilt_rad, ..limits }
    }

    fn enter(&mut self, phase: PhaseState, reason: TransitionReason, now_s: f32) {
        self.phase = phase;
        self.reason = reason;
        self.phase_since_s = now_s;
        self.report_is_new = false;
    }

    /// Where a hold from the reference `start` ends `[m]`: a minimum-jerk
    /// stop from speed v over T = max(1 s, 1.5·v/a) covers v·T/2 and peaks
    /// at the planned acceleration a, so its plan fits the limits at the
    /// first try (a fixed distance made a fast start overshoot and stretch
    /// the plan several times over).
    fn stopping_point_m(&self, config: &EmergencyConfig, start: &Reference) -> Vec3 {
        let v = start.velocity_world_mps;
        let speed_mps = libm::sqrtf(v.x * v.x + v.y * v.y);
        let acceleration_mps2 = self.limits(config).planned_acceleration_mps2(config.profile.gravity_mps2).max(0.05);
        let duration_s = (1.5 * speed_mps / acceleration_mps2).max(1.0);
        start.position_world_m + Vec3::new(v.x, v.y, 0.0) * (0.5 * duration_s)
    }

    fn plan_to(&mut self, config: &EmergencyConfig, start: &Reference, now_s: f32, target: Vec3, descend: bool) {
        self.plan = LandingPlan::new(start, now_s, target, &self.limits(config), &config.profile, descend);
    }

    /// Whether the landing is flown in relaxed hover, as the cascade's
    /// search reports it: latched on once an equilibrium is flyable, off
    /// when there is none, unchanged while it searches.
    fn follow_relaxed_hover(&mut self, status: RelaxedHoverStatus) {
        match status {
            RelaxedHoverStatus::Flyable => self.relaxed = true,
            RelaxedHoverStatus::Off | RelaxedHoverStatus::Infeasible => self.relaxed = false,
            RelaxedHoverStatus::Searching | RelaxedHoverStatus::NotNeeded => {}
        }
    }

    /// The control monitor: lost control, a second fault or a loss beyond
    /// the limit switches any airborne phase to the safe crash.
    fn watch_control(&mut self, config: &EmergencyConfig, inputs: &EmergencyInputs<'_>) {
        if matches!(self.phase, PhaseState::Nominal | PhaseState::Landed { .. } | PhaseState::SafeCrash(_)) {
            return;
        }
        let now_s = inputs.time_s;
        self.saturated_since_s =
            if inputs.roll_pitch_saturated { self.saturated_since_s.or(Some(now_s)) } else { None };
        let saturated_too_long =
            self.saturated_since_s.is_some_and(|since| now_s - since > config.lost_control_saturation_s);
        self.estimate_invalid_since_s =
            if inputs.estimate_valid { None } else { self.estimate_invalid_since_s.or(Some(now_s)) };
        let invalid_too_long =
            self.estimate_invalid_since_s.is_some_and(|since| now_s - since > config.lost_control_estimate_s);
        let tilt = tilt_rad(inputs.euler);
        // Spinning (in relaxed hover, or up to it), the body leans by the
        // equilibrium's tilt and more in the spin-up.
        let spinning =
            self.relaxed || matches!(inputs.relaxed_hover, RelaxedHoverStatus::Searching | RelaxedHoverStatus::Flyable);
        let tilt_limit = if spinning { config.relaxed_lost_control_tilt_rad } else { config.lost_control_tilt_rad };
        self.two_rotors = self.relaxed && inputs.rotors_lost >= 2;
        let control_lost = invalid_too_long || !(tilt < tilt_limit) || saturated_too_long;
        // Near the ground a landing in progress beats a crash: a second
        // fault (or the jolt of the touchdown, which looks like one) there
        // does not turn it back. In the spin the detector's second-fault
        // watch, which assumes the yaw-keeping trim, is no witness. Nor is
        // it beyond the survivable loss while the relaxed hover can be asked:
        // its search, which counts the second rotor, decides (two opposite
        // rotors gone in one period are both identified at once, before the
        // spin).
        let beyond = !(self.loss <= config.max_survivable_loss);
        let relaxed_decides = spinning || (beyond && inputs.relaxed_hover != RelaxedHoverStatus::Off);
        let second_fault =
            inputs.second_fault && !relaxed_decides && inputs.position_world_m.z > config.second_fault_min_altitude_m;
        self.beyond_limit_since_s = if beyond { self.beyond_limit_since_s.or(Some(now_s)) } else { None };
        let lasted = self.beyond_limit_since_s.is_some_and(|since| now_s - since >= config.loss_beyond_limit_s);
        // Until it has lasted, the loss counts as at the limit.
        let judged_loss = if lasted { self.loss } else { self.loss.min(config.max_survivable_loss) };
        self.verdict = decision::verdict(judged_loss, config.max_survivable_loss, second_fault, control_lost);
        // The authority left in flight: a yaw-keeping landing whose faulty
        // rotor stays at its top speed (leaning into a wind) has none to
        // spare, and gives up yaw for the relaxed hover's room. The share
        // is kept only while it can decide (step budget).
        let elapsed_s = (now_s - self.saturated_share_at_s).min(config.saturation_window_s);
        self.saturated_share_at_s = now_s;
        if self.verdict == Verdict::Land && !self.yaw_given_up && inputs.relaxed_hover == RelaxedHoverStatus::NotNeeded
        {
            let saturated = if inputs.faulty_rotor_saturated { 1.0 } else { 0.0 };
            self.saturated_share += (saturated - self.saturated_share) * (elapsed_s / config.saturation_window_s);
            self.yaw_given_up = self.saturated_share > config.saturated_share_for_relaxed
                && inputs.position_world_m.z > config.saturated_relaxed_min_altitude_m;
        } else {
            self.saturated_share = 0.0;
        }
        if spinning && !self.spun {
            self.spun = inputs.angular_velocity_body_radps.norm() > 2.0 * config.relaxed_landed_rate_radps;
        }
        if let Some(room) = inputs.relaxed_room
            && self.room.is_none_or(|(known, _)| known != room)
        {
            let for_loss = config.limits.for_loss(self.loss, config.max_survivable_loss, config.min_limit_fraction);
            self.room = Some((room, room.limits(for_loss, &config.profile)));
        }
        if self.relaxed {
            // The peak of the tracking error, decaying: what the site's
            // clearance must absorb.
            let offset = inputs.position_world_m - self.last_reference.position_world_m;
            let error_m = libm::sqrtf(offset.x * offset.x + offset.y * offset.y);
            let decayed = self.position_error_m * (1.0 - elapsed_s / config.position_error_window_s);
            self.position_error_m = error_m.max(decayed);
        }
        if self.verdict == Verdict::Land && self.yaw_given_up {
            self.follow_relaxed_hover(inputs.relaxed_hover);
            if self.relaxed {
                self.verdict = Verdict::LandInRelaxedHover;
            }
        }
        if self.verdict == Verdict::LossBeyondLimit {
            // Beyond the survivable limit the vehicle lands in relaxed
            // hover when one exists for its figures (while the search runs,
            // the loss counts as at the limit), and keeping yaw while its
            // figures still allow a hover that keeps yaw: both sides of the
            // limit land.
            self.follow_relaxed_hover(inputs.relaxed_hover);
            if self.relaxed {
                self.verdict = Verdict::LandInRelaxedHover;
            } else if matches!(inputs.relaxed_hover, RelaxedHoverStatus::Searching | RelaxedHoverStatus::NotNeeded) {
                self.verdict = Verdict::Land;
            }
        }
        match self.verdict {
            Verdict::Land | Verdict::LandInRelaxedHover => {}
            Verdict::LossBeyondLimit | Verdict::SecondFault => {
                let reason = match self.verdict {
                    Verdict::SecondFault => TransitionReason::SecondFault,
                    _ => TransitionReason::LossBeyondLimit,
                };
                self.begin_safe_crash(config, inputs, reason);
            }
            Verdict::ControlLost => {
                // No control left to steer with: cut at once.
                let crash = SafeCrash {
                    target_world_m: Some(Vec3::new(inputs.position_world_m.x, inputs.position_world_m.y, 0.0)),
                    clearance_m: None,
                    motors_cut: true,
                    descent_planned: false,
                };
                self.enter(PhaseState::SafeCrash(crash), TransitionReason::ControlLost, now_s);
            }
            // Only the search decides it, in `search`.
            Verdict::NoSiteFound => {}
        }
    }

    /// Enters the safe crash for `reason` while the vehicle still flies:
    /// the target is where it is, when a recent frame shows that empty
    /// enough, or else the emptiest area in view.
    fn begin_safe_crash(&mut self, config: &EmergencyConfig, inputs: &EmergencyInputs<'_>, reason: TransitionReason) {
        let now_s = inputs.time_s;
        let below = Vec3::new(inputs.position_world_m.x, inputs.position_world_m.y, 0.0);
        // Only a recent frame, taken about here, tells what is below now.
        let fresh = self.report_received.is_some_and(|(received_s, taken_at)| {
            let d = taken_at - inputs.position_world_m;
            now_s - received_s <= config.nadir_report_max_age_s
                && libm::sqrtf(d.x * d.x + d.y * d.y) <= config.nadir_report_max_offset_m
        });
        let clear_below = self.report.and_then(|r| r.nadir_clearance_m).filter(|_| fresh);
        let (target_world_m, clearance_m) = if clear_below.is_some_and(|c| c >= config.safe_crash_clearance_m) {
            // Empty enough below: every second spent steering a
            // vehicle that cannot hold itself is a second of drift.
            (Some(below), clear_below)
        } else {
            // Still flying: steer over the emptiest area in view first.
            (self.report.and_then(|r| r.emptiest_world_m), self.report.map(|r| r.emptiest_clearance_m))
        };
        // A vehicle that still flies is flown down over the target before
        // the cut, as slowly as its limits allow: never cut at altitude
        // while it can descend under control (the fall from 12 m was
        // 15 m/s, 190 J; from the cut height it is 4.4 m/s). The way down
        // is planned once the steering has ended.
        let crash = SafeCrash { target_world_m, clearance_m, motors_cut: false, descent_planned: false };
        self.enter(PhaseState::SafeCrash(crash), reason, now_s);
        let start = self.last_reference;
        if let Some(target) = target_world_m {
            self.plan_to(config, &start, now_s, target, false);
        }
    }

    /// Starts (or resumes) the search pattern from where the reference is
    /// heading: an expanding square centred there. Its first leg is planned
    /// once the hold being flown has ended, at a later step than this
    /// ranking: one plan per step keeps the step within its time.
    fn begin_search(&mut self, config: &EmergencyConfig, now_s: f32) {
        let start = self.last_reference;
        let centre_world_m = self.stopping_point_m(config, &start);
        self.enter(PhaseState::Searching { centre_world_m, legs_planned: 0 }, TransitionReason::NoSiteInView, now_s);
    }

    /// One step of the search: a new report with a landable site ends it;
    /// at the end of a leg the next is planned; out of time or radius, the
    /// decision is the safe crash. A step that ranks a report does nothing
    /// else, so that no step both ranks and plans.
    fn search(&mut self, config: &EmergencyConfig, inputs: &EmergencyInputs<'_>) {
        let now_s = inputs.time_s;
        if self.report_is_new {
            if let Some(site) = self.choose_site(config, inputs.position_world_m) {
                self.searched_before_s += now_s - self.phase_since_s;
                self.enter(PhaseState::SiteSelected { site }, TransitionReason::SiteChosen, now_s);
            }
            return;
        }
        let out_of_time = self.searched_before_s + (now_s - self.phase_since_s) >= config.search_time_s;
        let mut out_of_radius = false;
        if !out_of_time
            && now_s >= self.plan.approach_end_s()
            && let PhaseState::Searching { centre_world_m, legs_planned } = &mut self.phase
        {
            // The next leg, from the reference being flown, unless its end
            // would be beyond the search radius.
            let corner = search_corner_m(*legs_planned, config.search_leg_m);
            out_of_radius = !(crate::math::hypot(corner[0], corner[1]) <= config.search_radius_m);
            if !out_of_radius {
                *legs_planned = legs_planned.saturating_add(1);
                let target = *centre_world_m + Vec3::new(corner[0], corner[1], 0.0);
                let start = self.last_reference;
                self.plan_to(config, &start, now_s, target, false);
            }
        }
        if out_of_time || out_of_radius {
            self.verdict = Verdict::NoSiteFound;
            // The vehicle flies: go down over the emptiest ground seen
            // since the fault, when it is clearly emptier than the latest
            // frame's (else not worth flying back for), and cut low.
            let latest = self.report.and_then(|r| r.emptiest_world_m.map(|point| (point, r.emptiest_clearance_m)));
            let seen = match (latest, self.emptiest_seen) {
                (Some(latest), Some(best)) if best.1 < latest.1 + CLEARER_BY_M => Some(latest),
                (latest, best) => best.or(latest),
            };
            let seen = seen.or_else(|| {
                let here = Vec3::new(inputs.position_world_m.x, inputs.position_world_m.y, 0.0);
                Some((here, 0.0))
            });
            // First a stop, then (from rest, in a later step) the way down:
            // planned at once, a way down that must first reverse the leg's
            // speed cost the step three times its budget.
            let crash = SafeCrash {
                target_world_m: seen.map(|(point, _)| point),
                clearance_m: seen.map(|(_, clearance)| clearance),
                motors_cut: false,
                descent_planned: false,
            };
            self.enter(PhaseState::SafeCrash(crash), TransitionReason::SearchFailed, now_s);
            let start = self.last_reference;
            let stop = self.stopping_point_m(config, &start);
            self.plan_to(config, &start, now_s, stop, false);
        }
    }

    /// What the decision maker ranks sites against, seen from `position_world_m`.
    pub fn ranking_context(&self, config: &EmergencyConfig, position_world_m: Vec3) -> RankingContext {
        RankingContext {
            position_world_m,
            limits: self.limits(config),
            loss: self.loss,
            max_survivable_loss: config.max_survivable_loss,
            max_reach_m: config.max_reach_m,
            authority: self.room.filter(|_| self.relaxed && self.spun).map(|(room, _)| room.authority()),
            min_clearance_m: if self.relaxed {
                self.report.map_or(0.0, |r| r.required_clearance_m) + self.position_error_m
            } else {
                0.0
            },
            weights: config.weights,
        }
    }

    fn settle(&mut self, config: &EmergencyConfig, inputs: &EmergencyInputs<'_>) {
        let now_s = inputs.time_s;
        let rates = inputs.angular_velocity_body_radps;
        let calm = if self.relaxed {
            // Spinning, the body rates are the spin along the vertical and
            // the body leans by the equilibrium's tilt (8-16° with a
            // propeller gone): what must settle is the vertical's wobble,
            // the world-frame rate about the horizontal axes.
            horizontal_world_rate_radps(inputs.euler, rates) < config.settled_rate_radps
        } else {
            // Holding against a wind is leaning into it (13° for 5 m/s,
            // and gusts on top): measured from level, the tilt stayed
            // beyond 15° for a minute in 10 of the 200 windy worlds, which
            // never landed. What must settle is the departure from the
            // lean the trim asks for; in still air the trim is level.
            let lift = inputs.trim_acceleration_world_mps2 + Vec3::new(0.0, 0.0, config.profile.gravity_mps2);
            libm::fabsf(rates.x) < config.settled_rate_radps
                && libm::fabsf(rates.y) < config.settled_rate_radps
                && angle_from_rad(inputs.attitude, lift) < config.settled_tilt_rad
        };
        let PhaseState::FaultDetected { settled_since_s } = &mut self.phase else { return };
        *settled_since_s = if calm { settled_since_s.or(Some(now_s)) } else { None };
        if settled_since_s.is_some_and(|since| now_s - since >= config.settle_s) {
            self.enter(PhaseState::Stabilised, TransitionReason::AttitudeSettled, now_s);
        }
    }

    /// Ranks the latest report; its best landable site, if it holds one.
    fn choose_site(&mut self, config: &EmergencyConfig, position_world_m: Vec3) -> Option<SiteCandidate> {
        let report = self.report?;
        self.report_is_new = false;
        let context = self.ranking_context(config, position_world_m);
        let candidates = report.candidates();
        let ranking = decision::rank(candidates, &context, position_world_m.z);
        let best = ranking.best?;
        self.site_report = self.reports_received.saturating_sub(1);
        Some(candidates[best])
    }

    /// Approach and descent: re-plan when a newer report no longer shows
    /// the site free, switch to the descent over the site, detect the
    /// touchdown.
    fn fly_down(&mut self, config: &EmergencyConfig, inputs: &EmergencyInputs<'_>) {
        let now_s = inputs.time_s;
        let position = inputs.position_world_m;
        let replan_min_altitude_m =
            if self.relaxed { config.relaxed_replan_min_altitude_m } else { config.replan_min_altitude_m };
        if self.report_is_new && position.z > replan_min_altitude_m {
            self.report_is_new = false;
            // The companion checks the site it was told about; out of its
            // view (or not yet told), the site is kept.
            let still_free =
                self.report.and_then(|r| r.target_clearance_m.map(|clearance| !(clearance < r.required_clearance_m)));
            let still_free = still_free.unwrap_or(true);
            // Two reports in a row must find the site blocked: one noisy
            // frame is not reason enough to turn around.
            let (PhaseState::Approaching { blocked_reports, .. } | PhaseState::Descending { blocked_reports, .. }) =
                &mut self.phase
            else {
                return;
            };
            *blocked_reports = if still_free { 0 } else { blocked_reports.saturating_add(1) };
            if *blocked_reports >= 2 {
                // Re-planned from the reference being flown, at its altitude:
                // the approach to the new site starts where the vehicle is asked to be.
                let start = self.last_reference;
                match self.choose_site(config, position) {
                    // Planned at the next step, as a first choice is: not in
                    // the step that ranked.
                    Some(site) => self.enter(PhaseState::SiteSelected { site }, TransitionReason::SiteChanged, now_s),
                    None => {
                        // Nowhere else to go: never land on a blocked site.
                        // Hold where the reference is heading and look again.
                        let stop = self.stopping_point_m(config, &start);
                        self.plan_to(config, &start, now_s, stop, false);
                        self.enter(PhaseState::Stabilised, TransitionReason::SiteBlocked, now_s);
                    }
                }
                return;
            }
        }
        if let PhaseState::Approaching { site, blocked_reports } = self.phase
            && now_s >= self.plan.approach_end_s()
        {
            let descending = PhaseState::Descending {
                site,
                blocked_reports,
                landed_since_s: None,
                waiting_since_s: None,
                waited_s: 0.0,
            };
            self.enter(descending, TransitionReason::OverSite, now_s);
        }
        let PhaseState::Descending { site, landed_since_s, waiting_since_s, waited_s, .. } = &mut self.phase else {
            return;
        };
        let spinning = self.relaxed && self.spun;
        if !spinning && now_s - *waited_s >= self.plan.flare_s() {
            // The wait for a lull, low over the site: the lean follows the
            // airspeed, so in gusts the tilt at the contact is the gust's.
            // A relaxed hover that never spun (the traded mixer still held
            // yaw) leans like the yaw-keeping landing and waits as it does;
            // a spinning one leans by its equilibrium's tilt.
            let tilt = tilt_rad(inputs.euler);
            let reference_height_m = self.last_reference.position_world_m.z - site.position_world_m.z;
            let low = reference_height_m <= config.lull_height_m;
            let height_m = position.z - site.position_world_m.z;
            let committed = height_m < config.lull_commit_height_m;
            // The final descent's speed, by which a height is a plan time.
            let speed_mps = self.plan.touchdown_speed_mps.max(1e-3);
            let waited_total_s = *waited_s + waiting_since_s.map_or(0.0, |since| now_s - since);
            match *waiting_since_s {
                None if low
                    && !committed
                    && tilt > config.lull_wait_tilt_rad
                    && waited_total_s < config.lull_max_wait_s + config.lull_last_wait_s =>
                {
                    *waiting_since_s = Some(now_s);
                    // Below the floor, the wait holds the plan at the time
                    // it passed the floor.
                    *waited_s += (config.lull_floor_m - reference_height_m).max(0.0) / speed_mps;
                }
                Some(since)
                    if tilt < config.lull_go_tilt_rad
                        || (waited_total_s >= config.lull_max_wait_s && tilt < config.lull_wait_tilt_rad)
                        || waited_total_s >= config.lull_max_wait_s + config.lull_last_wait_s =>
                {
                    *waited_s += now_s - since;
                    *waiting_since_s = None;
                }
                Some(since) if committed => {
                    // Brought down near the ground: the plan goes on from
                    // the vehicle's height, not the wait's.
                    let ahead_s = (reference_height_m - height_m).max(0.0) / speed_mps;
                    *waited_s += now_s - since - ahead_s;
                    *waiting_since_s = None;
                }
                _ => {}
            }
        }
        let waiting = waiting_since_s.is_some();
        let plan_time_s = now_s - *waited_s;
        let landed = if spinning {
            let stopped = inputs.angular_velocity_body_radps.norm() < config.relaxed_landed_rate_radps;
            position.z < config.landed_altitude_m && stopped && now_s >= self.plan.flare_s()
        } else {
            let after_flare = plan_time_s >= self.plan.flare_s() && !waiting;
            // The contact: the estimate has come down through the site's
            // ground, by more than its own error. Waiting for the thrust
            // alone let the detector run on against the ground for 2.5 s
            // in aela-crowded (the estimate sinks on after the contact, so
            // the thrust falls slowly), long enough to latch a second
            // fault of 0.084 on rotor 1. A vertical gust may put the
            // vehicle down while it waits for a lull: that contact is the
            // touchdown too (held up as if still waiting, it lifted off
            // again level, was blown away at 2-3 m/s and crashed).
            let in_final_descent = plan_time_s >= self.plan.flare_s();
            let reached_ground =
                in_final_descent && position.z <= site.position_world_m.z - config.touchdown_below_site_m;
            let resting = position.z < config.landed_altitude_m
                && inputs.thrust_fraction < config.landed_thrust_fraction
                && after_flare;
            *landed_since_s = if resting { landed_since_s.or(Some(now_s)) } else { None };
            reached_ground || landed_since_s.is_some_and(|since| now_s - since >= config.landed_s)
        };
        if landed {
            let site = *site;
            self.enter(PhaseState::Landed { site }, TransitionReason::TouchdownDetected, now_s);
        }
    }

    /// The safe crash: steer toward its target, then go down over it (a
    /// vehicle that still flies is never cut at altitude), and cut low over
    /// it, when the vehicle starts to fall or tumble, or when the steering
    /// time is up.
    fn crash(&mut self, config: &EmergencyConfig, inputs: &EmergencyInputs<'_>) {
        let now_s = inputs.time_s;
        let PhaseState::SafeCrash(crash) = &mut self.phase else { return };
        // Not in the step that decided the crash: that step's telemetry
        // carries why it was decided, the next one the cut.
        if crash.motors_cut || now_s == self.phase_since_s {
            return;
        }
        let over_target = crash.target_world_m.is_none_or(|target| {
            let d = target - inputs.position_world_m;
            libm::sqrtf(d.x * d.x + d.y * d.y) <= config.safe_crash_radius_m
        });
        let falling = !(inputs.velocity_world_mps.z > -config.safe_crash_sink_mps)
            || !(tilt_rad(inputs.euler) < config.lost_control_tilt_rad);
        if !crash.descent_planned && !falling {
            if now_s >= self.plan.approach_end_s() {
                crash.descent_planned = true;
                let start = self.last_reference;
                // With no report (no area to steer for), down where the
                // reference is.
                let here = Vec3::new(start.position_world_m.x, start.position_world_m.y, 0.0);
                let target = crash.target_world_m.unwrap_or(here);
                self.plan_to(config, &start, now_s, target, true);
            }
            return;
        }
        // The cut comes low over the target, and the crash has the time
        // its plan needs to get there.
        let low_enough = inputs.position_world_m.z <= config.search_failed_cut_altitude_m;
        let steer_s =
            config.safe_crash_steer_s.max(self.plan.flare_s() - self.phase_since_s + config.safe_crash_steer_s);
        if (over_target && low_enough) || falling || now_s - self.phase_since_s >= steer_s {
            crash.motors_cut = true;
            self.reason = TransitionReason::MotorsCut;
        }
    }
}

/// How much more clearance an emptiest area seen earlier must have than
/// the latest frame's for a failed search to fly back to it `[m]`: over
/// open ground every frame's is about half the footprint, and flying 20 m
/// back for a few centimetres wastes the battery that is left.
const CLEARER_BY_M: f32 = 2.0;

/// The end of leg `leg` of an expanding square with first leg `leg_m`,
/// from its centre `[m]`: east, north, west twice as far, south twice as
/// far, east three times, and so on, each corner turning left.
fn search_corner_m(leg: u8, leg_m: f32) -> [f32; 2] {
    const HEADINGS: [[f32; 2]; 4] = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]];
    let mut corner = [0.0f32; 2];
    for k in 0..=leg {
        let length = leg_m * f32::from(k / 2 + 1);
        let heading = HEADINGS[usize::from(k % 4)];
        corner[0] += heading[0] * length;
        corner[1] += heading[1] * length;
    }
    corner
}

/// The size of the body's angular velocity about the world's horizontal
/// axes `[rad/s]`: R·ω with R of the Z-Y-X Euler angles, less its vertical
/// part. A vehicle spinning steadily about the vertical has none.
fn horizontal_world_rate_radps(euler: EulerAngles, rates_body_radps: Vec3) -> f32 {
    let (sr, cr) = crate::math::sin_cos(euler.roll_rad);
    let (sp, cp) = crate::math::sin_cos(euler.pitch_rad);
    let (sy, cy) = crate::math::sin_cos(euler.yaw_rad);
    let (p, q, r) = (rates_body_radps.x, rates_body_radps.y, rates_body_radps.z);
    let x = cy * cp * p + (cy * sp * sr - sy * cr) * q + (cy * sp * cr + sy * sr) * r;
    let y = sy * cp * p + (sy * sp * sr + cy * cr) * q + (sy * sp * cr - cy * sr) * r;
    crate::math::hypot(x, y)
}

/// The landing's descent profile: the configured one, with the final
/// descent at `windy_touchdown_speed_mps` when the trim shows a steady
/// horizontal push of `windy_trim_mps2` or more (a wind).
fn descent_profile(config: &EmergencyConfig, trim_world_mps2: Vec3) -> DescentProfile {
    let push_mps2 = libm::sqrtf(trim_world_mps2.x * trim_world_mps2.x + trim_world_mps2.y * trim_world_mps2.y);
    if push_mps2 >= config.windy_trim_mps2 {
        DescentProfile { touchdown_speed_mps: config.windy_touchdown_speed_mps, ..config.profile }
    } else {
        config.profile
    }
}

/// Angle between the body z axis of `attitude` and the direction `world` `[rad]`.
fn angle_from_rad(attitude: Quaternion, world: Vec3) -> f32 {
    let Quaternion { w, x, y, z } = attitude;
    // The third column of the rotation matrix.
    let body_z = Vec3::new(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y));
    libm::acosf((body_z.dot(&world) / world.norm()).clamp(-1.0, 1.0))
}

/// Angle between the body z axis and the vertical `[rad]`.
fn tilt_rad(euler: EulerAngles) -> f32 {
    let cos_tilt = crate::math::sin_cos(euler.roll_rad).1 * crate::math::sin_cos(euler.pitch_rad).1;
    libm::acosf(cos_tilt.clamp(-1.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::emergency::{GroundType, MAX_CANDIDATES};

    /// What the emergency logic is told at `time_s` by a vehicle hovering
    /// level and still at 10 m over the origin, its nominal reference there,
    /// a 0.3 loss identified, its estimate valid and nothing else reported:
    /// each test sets what it studies and takes the rest from here.
    fn hovering<'a>(time_s: f32) -> EmergencyInputs<'a> {
        EmergencyInputs {
            time_s,
            identification: Some(identification(0.3)),
            second_fault: false,
            rotors_lost: 0,
            estimate_valid: true,
            position_world_m: Vec3::new(0.0, 0.0, 10.0),
            velocity_world_mps: Vec3::zeros(),
            euler: EulerAngles::default(),
            attitude: Quaternion::from_euler(EulerAngles::default()),
            trim_acceleration_world_mps2: Vec3::zeros(),
            angular_velocity_body_radps: Vec3::zeros(),
            nominal: Reference { position_world_m: Vec3::new(0.0, 0.0, 10.0), ..Reference::default() },
            roll_pitch_saturated: false,
            thrust_fraction: 1.0,
            report: None,
            relaxed_hover: RelaxedHoverStatus::Off,
            faulty_rotor_saturated: false,
            relaxed_room: None,
        }
    }

    fn identification(loss: f32) -> Identification {
        Identification { rotor: 1, loss, loss_at_detection: loss, samples: 10, detected_at_s: 10.0 }
    }

    fn report(sites: &[(f32, f32)]) -> LandingReport {
        let mut report = LandingReport {
            emptiest_world_m: Some(Vec3::new(4.0, 0.0, 0.0)),
            emptiest_clearance_m: 10.0,
            required_clearance_m: 1.4,
            ..LandingReport::default()
        };
        for (slot, (x, y)) in report.candidates.iter_mut().zip(sites) {
            *slot = SiteCandidate {
                position_world_m: Vec3::new(*x, *y, 0.0),
                clearance_m: 3.0,
                ground: GroundType::Grass,
                detector_score: 0.5,
            };
        }
        report.count = sites.len().min(MAX_CANDIDATES) as u8;
        report
    }

    /// Flies an ideal vehicle (exactly on the reference) through the state
    /// machine, with `report` arriving every second, and returns the
    /// phases entered with their reasons and times, and the last output.
    fn fly(loss: f32, report: &LandingReport, until_s: f32) -> (heapless_log::Log, EmergencyOutput) {
        fly_over(loss, |_| *report, until_s, |_, _, _| {})
    }

    /// [`fly`] with the report a function of where the vehicle is (what its
    /// camera would see there), and each step's time, position and output
    /// handed to `each`.
    fn fly_over(
        loss: f32,
        report_at: impl Fn(Vec3) -> LandingReport,
        until_s: f32,
        each: impl FnMut(f32, &mut Vec3, &EmergencyOutput),
    ) -> (heapless_log::Log, EmergencyOutput) {
        fly_over_with(loss, |_, _| (RelaxedHoverStatus::Off, false), |_, _| 0.0, report_at, until_s, each)
    }

    /// [`fly_over`] with the cascade's relaxed hover status and whether it
    /// left the faulty rotor at its top speed a function of the time and the
    /// previous output (`cascade`), and the vehicle rolled by `roll_rad` of
    /// the time and the position.
    fn fly_over_with(
        loss: f32,
        cascade: impl Fn(f32, &EmergencyOutput) -> (RelaxedHoverStatus, bool),
        roll_rad: impl Fn(f32, Vec3) -> f32,
        report_at: impl Fn(Vec3) -> LandingReport,
        until_s: f32,
        mut each: impl FnMut(f32, &mut Vec3, &EmergencyOutput),
    ) -> (heapless_log::Log, EmergencyOutput) {
        let config = EmergencyConfig { enabled: true, ..EmergencyConfig::default() };
        let mut emergency = Emergency::default();
        let mut log = heapless_log::Log::default();
        let mut position = Vec3::new(0.0, 0.0, 10.0);
        let mut velocity = Vec3::zeros();
        let mut output = EmergencyOutput::default();
        let mut thrust_fraction = 1.0;
        let mut step = 0u32;
        while step as f32 * 0.01 < until_s {
            let time_s = step as f32 * 0.01;
            let report = step.is_multiple_of(100).then(|| report_at(position));
            let (relaxed_hover, faulty_rotor_saturated) = cascade(time_s, &output);
            let roll_rad = roll_rad(time_s, position);
            let euler = EulerAngles { roll_rad, ..EulerAngles::default() };
            let inputs = EmergencyInputs {
                identification: (time_s >= 5.0).then(|| identification(loss)),
                position_world_m: position,
                velocity_world_mps: velocity,
                euler,
                attitude: Quaternion::from_euler(euler),
                thrust_fraction,
                report: report.as_ref(),
                relaxed_hover,
                faulty_rotor_saturated,
                ..hovering(time_s)
            };
            output = emergency.update(&config, &inputs);
            if let Some(reference) = output.reference {
                // The ground stops the ideal vehicle.
                position = reference.position_world_m;
                velocity = reference.velocity_world_mps;
                if position.z <= 0.0 {
                    // The ground carries the ideal vehicle; its loop throttles down.
                    position.z = 0.0;
                    velocity = Vec3::zeros();
                    thrust_fraction = 0.5;
                }
            }
            log.push(output.phase, output.reason, time_s);
            each(time_s, &mut position, &output);
            step += 1;
        }
        (log, output)
    }

    /// A small fixed log of phase changes (the flight code has no Vec).
    mod heapless_log {
        use super::super::{Phase, TransitionReason};

        #[derive(Default)]
        pub struct Log {
            pub entries: [(u8, u8, f32); 16],
            pub count: usize,
        }

        impl Log {
            pub fn push(&mut self, phase: Phase, reason: TransitionReason, time_s: f32) {
                let entry = (phase as u8, reason as u8);
                let last = self.count.checked_sub(1).map(|i| (self.entries[i].0, self.entries[i].1));
                if last != Some(entry) && self.count < self.entries.len() {
                    self.entries[self.count] = (entry.0, entry.1, time_s);
                    self.count += 1;
                }
            }

            pub fn phases(&self) -> impl Iterator<Item = (u8, u8)> + '_ {
                self.entries[..self.count].iter().map(|e| (e.0, e.1))
            }
        }
    }

    #[test]
    fn a_survivable_fault_goes_through_every_landing_phase_in_order() {
        let (log, last) = fly(0.4, &report(&[(3.0, -2.0)]), 60.0);
        use Phase::*;
        use TransitionReason as R;
        let expected = [
            (Nominal, R::None),
            (FaultDetected, R::FaultIdentified),
            (Stabilised, R::AttitudeSettled),
            (SiteSelected, R::SiteChosen),
            (Approaching, R::TrajectoryPlanned),
            (Descending, R::OverSite),
            (Landed, R::TouchdownDetected),
        ];
        let phases: [(u8, u8); 7] = core::array::from_fn(|i| (expected[i].0 as u8, expected[i].1 as u8));
        assert!(log.phases().eq(phases.iter().copied()), "{:?}", &log.entries[..log.count]);
        assert!(last.motors_cut);
        assert_eq!(last.site_world_m, Some(Vec3::new(3.0, -2.0, 0.0)));
    }

    /// Flies the ideal vehicle rolled by `roll_deg` down to the site, with
    /// `each` as in [`fly_over_with`]; returns when it landed and the
    /// lowest height it waited at (infinite if it never waited).
    fn land_rolled(roll_deg: f32, each: impl FnMut(f32, &mut Vec3, &EmergencyOutput)) -> (f32, f32) {
        land_rolled_by(|_, _| roll_deg, each)
    }

    /// [`land_rolled`] with the roll `[°]` a function of the time and the position.
    fn land_rolled_by(
        roll_deg: impl Fn(f32, Vec3) -> f32,
        mut each: impl FnMut(f32, &mut Vec3, &EmergencyOutput),
    ) -> (f32, f32) {
        let mut lowest_waiting_m = f32::INFINITY;
        let (log, last) = fly_over_with(
            0.3,
            |_, _| (RelaxedHoverStatus::Off, false),
            |t, position| roll_deg(t, position).to_radians(),
            |_| report(&[(3.0, -2.0)]),
            90.0,
            |t, position, output| {
                if output.phase == Phase::Descending && waiting(output) {
                    lowest_waiting_m = lowest_waiting_m.min(position.z);
                }
                each(t, position, output);
            },
        );
        assert!(last.motors_cut, "{:?}", &log.entries[..log.count]);
        let landed = log.entries[..log.count].iter().find(|e| e.0 == Phase::Landed as u8).expect("landed");
        (landed.2, lowest_waiting_m)
    }

    /// Whether the reference stands still, as it does while the final
    /// descent waits for a lull.
    fn waiting(output: &EmergencyOutput) -> bool {
        output.reference.is_some_and(|r| r.velocity_world_mps.z == 0.0)
    }

    /// The final descent waits low over the site while the vehicle tilts
    /// beyond 8.5°, at most `lull_max_wait_s` and `lull_last_wait_s`: a
    /// vehicle leaning 10° throughout lands that much later, one leaning 8°
    /// (or level) does not
    /// wait, and the reference stands still at the wait's height meanwhile.
    #[test]
    fn the_final_descent_waits_low_for_a_lull_in_the_tilt() {
        let config = EmergencyConfig::default();
        let (level_s, _) = land_rolled(0.0, |_, _, _| {});
        for (roll_deg, delay_s) in [(8.0, 0.0), (10.0, config.lull_max_wait_s + config.lull_last_wait_s)] {
            let (at_s, lowest_waiting_m) = land_rolled(roll_deg, |_, _, _| {});
            assert!((at_s - level_s - delay_s).abs() < 0.02, "{roll_deg}°: {at_s} against {level_s}");
            if delay_s > 0.0 {
                let height = config.lull_height_m;
                assert!((height - 0.02..=height).contains(&lowest_waiting_m), "{lowest_waiting_m}");
            }
        }
    }

    /// A gust that tilts the vehicle beyond the wait's 8.5° in the last
    /// `lull_floor_m` (here from 0.1 m up, for 3 s) makes it climb back to
    /// that height to wait; one that comes within `lull_commit_height_m` of
    /// the ground does not stop the descent.
    #[test]
    fn a_gust_in_the_last_centimetres_waits_higher_or_not_at_all() {
        let config = EmergencyConfig::default();
        let (level_s, _) = land_rolled(0.0, |_, _, _| {});
        for (from_m, waits) in [(0.1, true), (0.04, false)] {
            let tilted_from_s = core::cell::Cell::new(f32::INFINITY);
            let roll = |t: f32, position: Vec3| {
                if position.z < from_m && t < tilted_from_s.get() {
                    tilted_from_s.set(t);
                }
                if (tilted_from_s.get()..tilted_from_s.get() + 3.0).contains(&t) { 10.0 } else { 0.0 }
            };
            let (at_s, lowest_waiting_m) = land_rolled_by(roll, |_, _, _| {});
            if waits {
                let floor = config.lull_floor_m;
                assert!((floor - 0.02..=floor).contains(&lowest_waiting_m), "from {from_m} m: {lowest_waiting_m}");
                // 3 s of waiting, and the way back down from the floor (in
                // still air at the profile's speed).
                let expected_s = level_s + 3.0 + (floor - from_m) / config.profile.touchdown_speed_mps;
                assert!((at_s - expected_s).abs() < 0.05, "from {from_m} m: {at_s} against {expected_s}");
            } else {
                assert_eq!(lowest_waiting_m, f32::INFINITY, "from {from_m} m");
                assert!((at_s - level_s).abs() < 0.02, "from {from_m} m: {at_s} against {level_s}");
            }
        }
    }

    /// A gust that puts the waiting vehicle on the ground ends the descent
    /// there: the estimate sinks below the site's ground after the contact,
    /// and the touchdown is detected in the next step, not at the wait's end.
    #[test]
    fn a_contact_while_waiting_for_a_lull_is_the_touchdown() {
        let mut waiting_since_s = None;
        let mut put_down_s = None;
        let (landed_s, _) = land_rolled(10.0, |t, position, output| {
            if output.phase == Phase::Descending && waiting(output) {
                let since = *waiting_since_s.get_or_insert(t);
                if t - since >= 2.0 {
                    position.z = -0.05;
                    put_down_s = put_down_s.or(Some(t));
                }
            }
        });
        let put_down_s = put_down_s.expect("waited 2 s");
        assert!((landed_s - put_down_s - 0.01).abs() < 1e-3, "landed at {landed_s} s, put down at {put_down_s} s");
    }

    #[test]
    fn beyond_the_limit_what_the_relaxed_hover_search_found_decides_landing_or_crash() {
        // The same 70 % loss lands in relaxed hover when the vehicle's
        // figures give an equilibrium, and is a safe crash when they give
        // none or the setting is off; a loss read just beyond the limit
        // that still leaves a hover keeping yaw lands keeping yaw.
        let cases = [
            (0.7, RelaxedHoverStatus::Flyable, Phase::Landed, true),
            (0.7, RelaxedHoverStatus::Infeasible, Phase::SafeCrash, false),
            (0.7, RelaxedHoverStatus::Off, Phase::SafeCrash, false),
            (0.5002, RelaxedHoverStatus::NotNeeded, Phase::Landed, false),
        ];
        for (loss, status, expected, spun) in cases {
            let mut relaxed = false;
            let (log, last) = fly_over_with(
                loss,
                |_, _| (status, false),
                |_, _| 0.0,
                |_| report(&[(3.0, -2.0)]),
                90.0,
                |_, _, out| {
                    relaxed |= out.relaxed_hover;
                },
            );
            let entries = &log.entries[..log.count];
            assert_eq!(last.phase, expected, "{loss} with {status:?}: {entries:?}");
            assert_eq!(relaxed, spun, "{loss} with {status:?}: {entries:?}");
            assert_eq!(last.verdict == Verdict::LandInRelaxedHover, spun, "{loss} with {status:?}: {entries:?}");
        }
    }

    /// The relaxed hover's limits from its room: the S500's propeller gone
    /// (0.77 N on three rotors) allows 21° and a 1.5 m/s descent, more than
    /// the loss's 10° and 0.75 m/s, which stand; a small room (0.1 N on two
    /// rotors) allows acos(U/(U + 0.1 N)) = 6.4° and √(0.3² + 2·a·1.5 m)
    /// with a = 0.1 N·g/W, 0.53 m/s, and the speed shrinks with the tilt.
    #[test]
    fn the_relaxed_hover_limits_come_from_its_room() {
        let config = EmergencyConfig::default();
        let for_loss = config.limits.for_loss(1.0, config.max_survivable_loss, config.min_limit_fraction);
        let gone = RelaxedHoverRoom {
            margin_n: 0.77,
            hover_margin_n: 3.92,
            free_rotors: 3,
            total_thrust_n: 15.84,
            weight_n: 15.69,
        };
        assert_eq!(gone.limits(for_loss, &config.profile), for_loss);
        let everything = MotionLimits { horizontal_speed_mps: 10.0, tilt_rad: 1.0, descent_speed_mps: 10.0 };
        let own = gone.limits(everything, &config.profile);
        assert!((own.tilt_rad.to_degrees() - 21.2).abs() < 0.2, "{own:?}");
        assert!((own.descent_speed_mps - 1.50).abs() < 0.01, "{own:?}");
        let small = RelaxedHoverRoom { margin_n: 0.1, free_rotors: 2, total_thrust_n: 15.69, ..gone };
        let limits = small.limits(for_loss, &config.profile);
        assert!((limits.tilt_rad.to_degrees() - 6.45).abs() < 0.05, "{limits:?}");
        assert!((limits.descent_speed_mps - 0.527).abs() < 0.005, "{limits:?}");
        let share = limits.tilt_rad / for_loss.tilt_rad;
        assert!((limits.horizontal_speed_mps - for_loss.horizontal_speed_mps * share).abs() < 1e-5, "{limits:?}");
        assert!((gone.authority() - 0.196).abs() < 1e-3);
    }

    /// A loss within the survivable limit is landed keeping yaw, unless the
    /// faulty rotor stays at its top speed (leaning into a wind): then the
    /// emergency logic asks for the relaxed hover, and lands in it once the
    /// cascade has found the equilibrium. A rotor at its limit now and then
    /// (a share under 0.9) does not give up yaw, nor does a saturation that
    /// begins below 4 m, where the spin-up's height loss is too much.
    #[test]
    fn a_faulty_rotor_held_at_its_top_speed_gives_up_yaw_for_the_relaxed_hover() {
        // (saturated from, until and below a height, landed in relaxed hover)
        let cases = [
            (5.0, f32::INFINITY, f32::INFINITY, true),
            (f32::INFINITY, f32::INFINITY, f32::INFINITY, false),
            // 1.5 s of 2 s: a share of 0.53.
            (5.0, 6.5, f32::INFINITY, false),
            (5.0, f32::INFINITY, 3.5, false),
        ];
        for (from_s, until_s, below_m, expected) in cases {
            let mut asked = None;
            let (log, last) = fly_over_with(
                0.45,
                |time_s, previous| {
                    let status = if previous.relaxed_hover {
                        RelaxedHoverStatus::Flyable
                    } else {
                        RelaxedHoverStatus::NotNeeded
                    };
                    let low = previous.reference.is_some_and(|r| r.position_world_m.z < below_m);
                    (status, previous.phase != Phase::Nominal && (from_s..until_s).contains(&time_s) && low)
                },
                |_, _| 0.0,
                |_| report(&[(3.0, -2.0)]),
                90.0,
                |t, position, out| {
                    if out.relaxed_hover && asked.is_none() {
                        asked = Some((t, position.z));
                    }
                },
            );
            let entries = &log.entries[..log.count];
            assert_eq!(last.phase, Phase::Landed, "{from_s}-{until_s} s: {entries:?}");
            assert_eq!(asked.is_some(), expected, "{from_s}-{until_s} s: asked at {asked:?}");
            assert_eq!(last.verdict == Verdict::LandInRelaxedHover, expected, "{from_s}-{until_s} s: {entries:?}");
            if let Some((at_s, height_m)) = asked {
                // 0.9 of the share is 2.3 time constants of 2 s in.
                assert!((at_s - from_s - 4.6).abs() < 0.1 && height_m > 4.0, "asked at {at_s} s, {height_m} m");
            }
        }
    }

    #[test]
    fn an_unsurvivable_loss_steers_over_the_emptiest_area_goes_down_and_cuts_low() {
        let mut cut_altitude_m = None;
        let (log, last) = fly_over(
            0.7,
            |_| report(&[(3.0, -2.0)]),
            60.0,
            |_, position, out| {
                if out.motors_cut && cut_altitude_m.is_none() {
                    cut_altitude_m = Some(position.z);
                }
            },
        );
        // Never cut at altitude while the vehicle flies: down to the
        // cut height over the target first.
        let cut_altitude_m = cut_altitude_m.expect("cut");
        assert!(cut_altitude_m <= EmergencyConfig::default().search_failed_cut_altitude_m, "{cut_altitude_m} m");
        // The hold lasts until the loss has been beyond the limit for 0.1 s.
        let phases: [(u8, u8); 4] = [
            (Phase::Nominal as u8, 0),
            (Phase::FaultDetected as u8, TransitionReason::FaultIdentified as u8),
            (Phase::SafeCrash as u8, TransitionReason::LossBeyondLimit as u8),
            (Phase::SafeCrash as u8, TransitionReason::MotorsCut as u8),
        ];
        assert!(log.phases().eq(phases.iter().copied()), "{:?}", &log.entries[..log.count]);
        let decided_s = log.entries[2].2;
        assert!((decided_s - 5.1).abs() < 0.015, "decided at {decided_s} s, the fault at 5 s");
        assert!(last.motors_cut);
        assert_eq!(last.site_world_m, Some(Vec3::new(4.0, 0.0, 0.0)));
    }

    /// Steps the logic with the vehicle held at 10 m above the origin, the
    /// fault identified from step `identified_from`, and hands each step's
    /// output to `each`: `report_at(step)` and `estimate_valid_at(step)`
    /// script the other inputs.
    fn hover_through(
        loss: f32,
        identified_from: u32,
        steps: u32,
        report_at: impl Fn(u32) -> Option<LandingReport>,
        estimate_valid_at: impl Fn(u32) -> bool,
        mut each: impl FnMut(u32, &EmergencyOutput),
    ) {
        let config = EmergencyConfig { enabled: true, ..EmergencyConfig::default() };
        let mut emergency = Emergency::default();
        for step in 0..steps {
            let report = report_at(step);
            let inputs = EmergencyInputs {
                identification: (step >= identified_from).then(|| identification(loss)),
                estimate_valid: estimate_valid_at(step),
                report: report.as_ref(),
                ..hovering(step as f32 * 0.01)
            };
            each(step, &emergency.update(&config, &inputs));
        }
    }

    #[test]
    fn a_blocked_site_with_no_other_in_view_is_never_landed_on() {
        let first = report(&[(6.0, 0.0)]);
        // Then the site is reported blocked, and nothing else is free.
        let blocked = LandingReport { target_clearance_m: Some(0.3), ..report(&[]) };
        let mut reasons = [TransitionReason::None; 2];
        let mut phase_at_end = Phase::Nominal;
        hover_through(
            0.3,
            0,
            1000,
            |step| match step {
                150 => Some(first),
                400 | 500 | 600 => Some(blocked),
                _ => None,
            },
            |_| true,
            |step, out| {
                if step == 499 {
                    reasons[0] = out.reason;
                }
                if step == 500 {
                    reasons[1] = out.reason;
                    assert_eq!(out.site_world_m, None, "the blocked site is dropped");
                }
                phase_at_end = out.phase;
            },
        );
        // One blocked report is not enough; the second holds and looks
        // again, and the next, with nothing free either, starts the search.
        assert_eq!(reasons, [TransitionReason::TrajectoryPlanned, TransitionReason::SiteBlocked]);
        assert_eq!(phase_at_end, Phase::Searching);
    }

    #[test]
    fn an_estimate_invalid_for_one_step_does_not_cut_the_motors() {
        let mut cut_at = None;
        hover_through(
            0.3,
            0,
            300,
            |_| None,
            // Invalid for one step at 1 s, then for good from 2 s.
            |step| step != 100 && step < 200,
            |step, out| {
                if out.motors_cut && cut_at.is_none() {
                    cut_at = Some(step);
                    assert_eq!(out.reason, TransitionReason::ControlLost);
                }
            },
        );
        // Cut once the estimate has been invalid for longer than 0.5 s.
        assert_eq!(cut_at, Some(251));
    }

    #[test]
    fn the_safe_crash_trusts_only_a_recent_view_of_the_ground_below() {
        let clear_below = LandingReport { nadir_clearance_m: Some(20.0), ..report(&[]) };
        // A loss beyond the limit is identified at 3 s; the only report came
        // 3 s before that in one case, 0.1 s before in the other.
        for (report_step, trusted) in [(0u32, false), (290, true)] {
            let mut target = None;
            hover_through(
                0.7,
                300,
                320,
                |step| (step == report_step).then_some(clear_below),
                |_| true,
                |_, out| {
                    if out.phase == Phase::SafeCrash && target.is_none() {
                        target = Some(out.site_world_m);
                    }
                },
            );
            let target = target.expect("the safe crash decided");
            // Trusted, it cuts right here; otherwise it steers for the
            // emptiest area the (old) report showed.
            let here = Vec3::new(0.0, 0.0, 0.0);
            let emptiest = clear_below.emptiest_world_m;
            assert_eq!(target, if trusted { Some(here) } else { emptiest }, "report at step {report_step}");
        }
    }

    #[test]
    fn a_site_no_longer_reported_free_is_replaced_and_replanned() {
        let config = EmergencyConfig { enabled: true, ..EmergencyConfig::default() };
        let mut emergency = Emergency::default();
        let first = report(&[(6.0, 0.0)]);
        // The second report finds the first site blocked (a person walked in).
        let second = LandingReport { target_clearance_m: Some(0.3), ..report(&[(-5.0, 1.0)]) };
        // A third still sees the first site free, though it lists others.
        let third = LandingReport { target_clearance_m: Some(2.0), ..report(&[(1.0, 1.0)]) };
        let mut reasons = [TransitionReason::None; 2];
        for step in 0..2000u32 {
            let time_s = step as f32 * 0.01;
            let inputs = EmergencyInputs {
                report: match step {
                    150 => Some(&first),
                    300 => Some(&third),
                    400 | 500 => Some(&second),
                    _ => None,
                },
                ..hovering(time_s)
            };
            let out = emergency.update(&config, &inputs);
            if step == 499 {
                reasons[0] = out.reason;
                assert_eq!(out.site_world_m, Some(Vec3::new(6.0, 0.0, 0.0)));
            }
            if step == 500 {
                reasons[1] = out.reason;
                assert_eq!(out.site_world_m, Some(Vec3::new(-5.0, 1.0, 0.0)));
                assert_eq!(out.phase, Phase::SiteSelected);
            }
            if step == 501 {
                assert_eq!((out.phase, out.reason), (Phase::Approaching, TransitionReason::TrajectoryPlanned));
            }
        }
        assert_eq!(reasons, [TransitionReason::TrajectoryPlanned, TransitionReason::SiteChanged]);
    }

    #[test]
    fn the_step_that_decides_a_crash_reports_why_and_a_vehicle_held_up_is_not_cut() {
        // Empty below, and seen just now: the target is below, but a
        // vehicle that still flies (here held at 10 m) is not cut there.
        let clear_below = LandingReport { nadir_clearance_m: Some(20.0), ..report(&[]) };
        let mut steps = [(TransitionReason::None, false); 2];
        let mut seen = 0;
        hover_through(
            0.7,
            300,
            320,
            |step| (step == 305).then_some(clear_below),
            |_| true,
            |_, out| {
                if out.phase == Phase::SafeCrash && seen < 2 {
                    steps[seen] = (out.reason, out.motors_cut);
                    seen += 1;
                }
            },
        );
        assert_eq!(steps, [(TransitionReason::LossBeyondLimit, false); 2]);
    }

    /// Beyond 1 − (Ω_hover/Ω_max)² the faulty rotor cannot give its share
    /// of the weight: landing is only decided below it.
    #[test]
    fn the_default_survivable_loss_is_below_the_loss_no_allocation_trims() {
        let s500 = crate::vehicle::S500;
        let ratio = s500.hover_rotor_speed_rpm() / s500.rotor_speed_max_rpm;
        let trim_limit = 1.0 - ratio * ratio;
        assert!((trim_limit - 0.524).abs() < 1e-3, "{trim_limit}");
        assert!(EmergencyConfig::default().max_survivable_loss < trim_limit);
    }

    /// The search time counts only the time spent searching: here a first
    /// search of 10 s finds a site, which is then reported blocked with
    /// nothing else in view, and the second search may last the 110 s left.
    #[test]
    fn the_search_time_counts_only_searching() {
        let config = EmergencyConfig::default();
        let blocked = LandingReport { target_clearance_m: Some(0.3), ..report(&[]) };
        let mut failed_at_s = None;
        let mut searches = 0;
        let mut previous = Phase::Nominal;
        hover_through(
            0.3,
            0,
            14_000,
            |step| match step {
                150 | 2200 => Some(report(&[])),
                1150 => Some(report(&[(6.0, 0.0)])),
                2000 | 2100 => Some(blocked),
                _ => None,
            },
            |_| true,
            |step, out| {
                searches += usize::from(out.phase == Phase::Searching && previous != Phase::Searching);
                previous = out.phase;
                if out.reason == TransitionReason::SearchFailed && failed_at_s.is_none() {
                    failed_at_s = Some(step as f32 * 0.01);
                }
            },
        );
        assert_eq!(searches, 2);
        let failed_at_s = failed_at_s.expect("the search failed");
        let expected_s = 22.0 + (config.search_time_s - 10.0);
        assert!((failed_at_s - expected_s).abs() < 0.05, "failed at {failed_at_s} s, not {expected_s} s");
    }

    #[test]
    fn the_search_square_expands_and_turns_left() {
        let corners: [[f32; 2]; 6] = core::array::from_fn(|leg| search_corner_m(leg as u8, 10.0));
        assert_eq!(corners, [[10.0, 0.0], [10.0, 10.0], [-10.0, 10.0], [-10.0, -10.0], [20.0, -10.0], [20.0, 20.0]]);
    }

    /// With no landable site in view the vehicle must search rather than
    /// hover for ever (docs/paper.md, the emergency landing's targets). Here the only free ground is seen from y > 8 m, out of the
    /// first view; the search flies east and then north, and the first
    /// report that sees the site ends it.
    #[test]
    fn with_no_site_in_view_the_search_flies_until_one_is_seen() {
        let site = (12.0, 14.0);
        let sees = |p: Vec3| p.y > 8.0;
        let (log, last) = fly_over(0.3, |p| if sees(p) { report(&[site]) } else { report(&[]) }, 90.0, |_, _, _| {});
        use Phase::*;
        use TransitionReason as R;
        let expected = [
            (Nominal, R::None),
            (FaultDetected, R::FaultIdentified),
            (Stabilised, R::AttitudeSettled),
            (Searching, R::NoSiteInView),
            (SiteSelected, R::SiteChosen),
            (Approaching, R::TrajectoryPlanned),
            (Descending, R::OverSite),
            (Landed, R::TouchdownDetected),
        ];
        let phases: [(u8, u8); 8] = core::array::from_fn(|i| (expected[i].0 as u8, expected[i].1 as u8));
        assert!(log.phases().eq(phases.iter().copied()), "{:?}", &log.entries[..log.count]);
        assert_eq!(last.site_world_m, Some(Vec3::new(site.0, site.1, 0.0)));
    }

    /// Nothing landable anywhere: the search ends after its time, and the
    /// vehicle goes down over the emptiest area it saw and cuts low.
    #[test]
    fn a_search_that_finds_nothing_ends_in_a_low_cut_over_the_emptiest_area_seen() {
        let config = EmergencyConfig { enabled: true, ..EmergencyConfig::default() };
        // The emptiest area is reported where the vehicle is, and is
        // emptiest (most clearance) at the search's second corner.
        let seen_from = |p: Vec3| LandingReport {
            emptiest_world_m: Some(Vec3::new(p.x, p.y, 0.0)),
            emptiest_clearance_m: 10.0 - (p.x - 10.0).abs() - (p.y - 10.0).abs(),
            ..report(&[])
        };
        let mut search_began_s = None;
        let mut cut = None;
        let mut farthest_m = 0.0f32;
        let (log, last) = fly_over(0.3, seen_from, 220.0, |t, p, out| {
            if out.phase == Phase::Searching {
                search_began_s = search_began_s.or(Some(t));
                farthest_m = farthest_m.max(libm::sqrtf(p.x * p.x + p.y * p.y));
            }
            if out.motors_cut && cut.is_none() {
                cut = Some((t, *p));
            }
        });
        let began_s = search_began_s.expect("searched");
        let (cut_s, cut_at) = cut.expect("cut");
        assert!(farthest_m > 2.0 * config.search_leg_m, "the square expanded to {farthest_m} m");
        let reasons: [u8; 2] = core::array::from_fn(|i| log.entries[log.count - 2 + i].1);
        assert_eq!(reasons, [TransitionReason::SearchFailed as u8, TransitionReason::MotorsCut as u8]);
        assert_eq!(last.verdict, Verdict::NoSiteFound);
        let target = last.site_world_m.expect("a target");
        assert!((target.x - 10.0).abs() < 0.01 && (target.y - 10.0).abs() < 0.01, "{target:?}");
        assert!(cut_at.z <= config.search_failed_cut_altitude_m && cut_at.z > 0.5, "cut at {cut_at:?}");
        assert!((cut_at.x - 10.0).abs() < 1.0 && (cut_at.y - 10.0).abs() < 1.0, "cut at {cut_at:?}");
        assert!(cut_s > began_s + config.search_time_s, "cut at {cut_s} s, search from {began_s} s");
    }

    /// Holding against a wind leans the body by the trim's angle (13° for
    /// the S500 in 5 m/s): leaning with the trim the vehicle settles, the
    /// same lean beyond 15° with a level trim does not, nor does the lean
    /// against the trim.
    #[test]
    fn the_vehicle_settles_about_the_lean_its_trim_asks_for() {
        let config = EmergencyConfig { enabled: true, ..EmergencyConfig::default() };
        // Pushed east: the lift leans west, body z toward −x (pitch < 0).
        let into_the_wind = Vec3::new(-2.3, 0.0, 0.0);
        let cases = [
            (-13.0, into_the_wind, true),
            (-16.0, into_the_wind, true),
            (-16.0, Vec3::zeros(), false),
            (13.0, into_the_wind, false),
        ];
        for (pitch_deg, trim, settles) in cases {
            let euler = EulerAngles { pitch_rad: f32::to_radians(pitch_deg), ..EulerAngles::default() };
            let mut emergency = Emergency::default();
            let mut phase = Phase::Nominal;
            for step in 0..150u32 {
                let inputs = EmergencyInputs {
                    euler,
                    attitude: Quaternion::from_euler(euler),
                    trim_acceleration_world_mps2: trim,
                    ..hovering(step as f32 * 0.01)
                };
                phase = emergency.update(&config, &inputs).phase;
            }
            let settled = phase == Phase::Stabilised;
            assert_eq!(settled, settles, "pitch {pitch_deg}°, trim {trim:?}: {phase:?}");
        }
    }

    /// A landing planned against a steady push of 0.5 m/s² or more (a
    /// wind) ends at the windy touchdown speed, in any direction; still
    /// air (the trim near zero) keeps the profile's.
    #[test]
    fn a_landing_planned_in_a_wind_descends_slower() {
        let config = EmergencyConfig::default();
        let cases = [
            (Vec3::zeros(), config.profile.touchdown_speed_mps),
            (Vec3::new(-0.4, 0.0, 0.3), config.profile.touchdown_speed_mps),
            (Vec3::new(-2.3, 0.0, 0.0), config.windy_touchdown_speed_mps),
            (Vec3::new(0.3, 0.45, 0.0), config.windy_touchdown_speed_mps),
        ];
        for (trim, speed_mps) in cases {
            let profile = descent_profile(&config, trim);
            assert_eq!(profile, DescentProfile { touchdown_speed_mps: speed_mps, ..config.profile }, "{trim:?}");
        }
        assert!(config.windy_touchdown_speed_mps < config.profile.touchdown_speed_mps);
    }

    #[test]
    fn lost_control_cuts_the_motors_at_once() {
        let config = EmergencyConfig { enabled: true, ..EmergencyConfig::default() };
        let mut emergency = Emergency::default();
        let mut inputs = EmergencyInputs {
            position_world_m: Vec3::new(2.0, 1.0, 10.0),
            nominal: Reference::default(),
            ..hovering(1.0)
        };
        assert_eq!(emergency.update(&config, &inputs).phase, Phase::FaultDetected);
        inputs.time_s = 1.01;
        inputs.euler = EulerAngles { roll_rad: 0.8, pitch_rad: 0.0, yaw_rad: 0.0 };
        let out = emergency.update(&config, &inputs);
        assert_eq!(
            (out.phase, out.reason, out.verdict),
            (Phase::SafeCrash, TransitionReason::ControlLost, Verdict::ControlLost)
        );
        assert!(out.motors_cut);
    }
}
