//! The scenario's `[controller] kind = "cascade"` section: which rate loop,
//! fault detection on or off and its delay, the trajectory and the
//! emergency landing logic, as serde
//! types; and their translation into the flight code's own configuration
//! (f32, no allocation), the only place the simulator speaks to
//! quadftc-flight's setup.

use alloc::vec::Vec;

use quadftc_flight::CascadeConfig;
use quadftc_flight::emergency::{EmergencyConfig, MotionLimits};
use quadftc_flight::math::Vec3 as FlightVec3;
use quadftc_flight::rate_loop::RateLoopKind;
use quadftc_flight::trajectory::{MAX_WAYPOINTS, Trajectory, Waypoint, WaypointPath};
use quadftc_flight::vehicle::{Rotor, VehicleModel};
use serde::{Deserialize, Serialize};

use crate::scenario::InitialState;
use crate::vehicle::VehicleParams;

/// The rate controller of the cascade.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RateLoopChoice {
    /// The paper's adaptive sliding mode, eqs. (14)-(19).
    #[default]
    SlidingMode,
    /// The PX4-style PID baseline.
    Pid,
}

/// The three-loop fault-tolerant controller of section 4.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CascadeSettings {
    /// `"sliding_mode"` (default) or `"pid"`.
    pub rate_loop: RateLoopChoice,
    /// Fault detection and identification (section 4.4) on or off.
    pub fdi: bool,
    /// Time from the fault to its identification being used, as in Fig. 8
    /// `[s]`. The detector needs one control period, so the smallest value
    /// (and the default) is the control period, 0.01 s.
    pub fdi_delay_s: f64,
    /// The rate-jump threshold of section 4.4, both axes `[°/s]`.
    pub fdi_threshold_degps: f64,
    /// What to fly.
    pub trajectory: TrajectoryConfig,
    /// The emergency landing logic of section 2; absent, it is off and the
    /// flight code flies the trajectory whatever happens.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub emergency: Option<EmergencySettings>,
    /// Fly a relaxed hover (docs/paper.md, "Relaxed hover") when the
    /// identified losses leave no hover that keeps yaw; off by default.
    #[serde(skip_serializing_if = "core::ops::Not::not")]
    pub relaxed_hover: bool,
}

/// `[controller.emergency]`: after an identified fault, find a site, fly
/// there and land, or crash safely (section 2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EmergencySettings {
    /// Largest identified loss flown down to a landing; above it, the safe
    /// crash `[-]`.
    pub max_survivable_loss: f64,
    /// Peak horizontal speed of the healthy vehicle `[m/s]`.
    pub horizontal_speed_mps: f64,
    /// Largest tilt of the healthy vehicle `[deg]`.
    pub tilt_deg: f64,
    /// Peak descent rate of the healthy vehicle `[m/s]`.
    pub descent_speed_mps: f64,
    /// Share of those limits left at the survivable loss `[-]`.
    pub min_limit_fraction: f64,
    /// Height where the constant final descent begins `[m]`.
    pub flare_altitude_m: f64,
    /// Speed of the final descent `[m/s]`.
    pub touchdown_speed_mps: f64,
    /// How long the attitude must stay calm after the fault `[s]`.
    pub settle_s: f64,
    /// Farthest site the healthy vehicle may fly to `[m]`.
    pub max_reach_m: f64,
    /// Longest steer toward the emptiest area before the motors are cut `[s]`.
    pub safe_crash_steer_s: f64,
    /// First leg of the expanding-square search flown while no landable
    /// site is in view `[m]`; each pair of legs is one leg longer.
    pub search_leg_m: f64,
    /// Longest time spent searching before the safe crash `[s]`.
    pub search_time_s: f64,
    /// The search's corners stay within this distance of where it began `[m]`.
    pub search_radius_m: f64,
}

impl Default for EmergencySettings {
    fn default() -> Self {
        let config = EmergencyConfig::default();
        let limits = config.limits;
        EmergencySettings {
            max_survivable_loss: f64::from(config.max_survivable_loss),
            horizontal_speed_mps: f64::from(limits.horizontal_speed_mps),
            tilt_deg: libm::round(f64::from(limits.tilt_rad.to_degrees())),
            descent_speed_mps: f64::from(limits.descent_speed_mps),
            min_limit_fraction: f64::from(config.min_limit_fraction),
            flare_altitude_m: f64::from(config.profile.flare_altitude_m),
            touchdown_speed_mps: f64::from(config.profile.touchdown_speed_mps),
            settle_s: f64::from(config.settle_s),
            max_reach_m: f64::from(config.max_reach_m),
            safe_crash_steer_s: f64::from(config.safe_crash_steer_s),
            search_leg_m: f64::from(config.search_leg_m),
            search_time_s: f64::from(config.search_time_s),
            search_radius_m: f64::from(config.search_radius_m),
        }
    }
}

impl EmergencySettings {
    /// The flight code's configuration, enabled.
    pub fn to_flight(&self, gravity_mps2: f64) -> EmergencyConfig {
        let mut config = EmergencyConfig { enabled: true, ..EmergencyConfig::default() };
        config.max_survivable_loss = self.max_survivable_loss as f32;
        config.limits = MotionLimits {
            horizontal_speed_mps: self.horizontal_speed_mps as f32,
            tilt_rad: (self.tilt_deg as f32).to_radians(),
            descent_speed_mps: self.descent_speed_mps as f32,
        };
        config.min_limit_fraction = self.min_limit_fraction as f32;
        config.profile.flare_altitude_m = self.flare_altitude_m as f32;
        config.profile.touchdown_speed_mps = self.touchdown_speed_mps as f32;
        config.profile.gravity_mps2 = gravity_mps2 as f32;
        config.settle_s = self.settle_s as f32;
        config.max_reach_m = self.max_reach_m as f32;
        config.safe_crash_steer_s = self.safe_crash_steer_s as f32;
        config.search_leg_m = self.search_leg_m as f32;
        config.search_time_s = self.search_time_s as f32;
        config.search_radius_m = self.search_radius_m as f32;
        config
    }
}

impl Default for CascadeSettings {
    fn default() -> Self {
        CascadeSettings {
            rate_loop: RateLoopChoice::SlidingMode,
            fdi: true,
            fdi_delay_s: 0.01,
            fdi_threshold_degps: 2.0,
            trajectory: TrajectoryConfig::default(),
            emergency: None,
            relaxed_hover: false,
        }
    }
}

/// One waypoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointConfig {
    /// Position `[x, y, z]` `[m]`.
    pub position_m: [f64; 3],
    /// Heading on arrival `[rad]`.
    #[serde(default)]
    pub yaw_rad: f64,
}

/// What the vehicle flies; every kind starts at the initial position.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TrajectoryConfig {
    /// Hold a point: the initial position and heading unless given.
    Hover {
        /// The point `[m]`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        position_m: Option<[f64; 3]>,
        /// The heading `[rad]`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        yaw_rad: Option<f64>,
    },
    /// Section 5: go to a position (x, y, h) in one smooth move while the
    /// heading turns at a constant rate.
    HeadingRate {
        /// Target `[x, y, h]` `[m]`.
        target_m: [f64; 3],
        /// When the move starts `[s]`.
        #[serde(default)]
        move_start_s: f64,
        /// How long the move takes `[s]`.
        move_duration_s: f64,
        /// The constant heading rate `[rad/s]`.
        yaw_rate_radps: f64,
    },
    /// Fly through waypoints, minimum-jerk legs with a hold at each.
    Waypoints {
        /// The points, at most 16.
        points: Vec<WaypointConfig>,
        /// Peak speed on a leg `[m/s]`.
        #[serde(default = "default_cruise_speed_mps")]
        cruise_speed_mps: f64,
        /// Hover time at each point `[s]`.
        #[serde(default = "default_hold_s")]
        hold_s: f64,
    },
    /// A helix about a vertical axis through `center_m`, heading along the
    /// direction of travel.
    Helix {
        /// Axis position `[x, y]` `[m]`; the radius is the initial distance to it.
        center_m: [f64; 2],
        /// Angular rate, counter-clockwise seen from above positive `[rad/s]`.
        angular_rate_radps: f64,
        /// Climb rate `[m/s]`.
        #[serde(default)]
        climb_rate_mps: f64,
        /// Time to reach the full rates from rest `[s]`.
        #[serde(default = "default_ramp_s")]
        ramp_s: f64,
    },
}

impl Default for TrajectoryConfig {
    fn default() -> Self {
        TrajectoryConfig::Hover { position_m: None, yaw_rad: None }
    }
}

fn default_cruise_speed_mps() -> f64 {
    1.0
}

fn default_hold_s() -> f64 {
    2.0
}

fn default_ramp_s() -> f64 {
    3.0
}

fn vec3(a: [f64; 3]) -> FlightVec3 {
    FlightVec3::new(a[0] as f32, a[1] as f32, a[2] as f32)
}

/// The flight code's view of the scenario's vehicle.
pub fn vehicle_model(v: &VehicleParams) -> VehicleModel {
    let rotors = v.rotors().map(|r| Rotor { x_m: r.x_m as f32, y_m: r.y_m as f32, spin: r.spin as f32 });
    VehicleModel {
        mass_kg: v.mass_kg as f32,
        gravity_mps2: v.gravity_mps2 as f32,
        inertia_kgm2: vec3(v.inertia_kgm2),
        thrust_coefficient: v.thrust_coefficient as f32,
        drag_coefficient: v.drag_coefficient as f32,
        rotors,
        rotor_speed_min_rpm: v.rotor_speed_min_rpm as f32,
        rotor_speed_max_rpm: v.rotor_speed_max_rpm as f32,
        motor_time_constant_s: v.motor_time_constant_s as f32,
        rotor_inertia_kgm2: v.rotor_inertia_kgm2 as f32,
        rotational_drag_nmsprad2: vec3(v.rotational_drag_nmsprad2),
    }
}

impl TrajectoryConfig {
    /// The flight code's trajectory, starting from the initial state.
    pub fn to_flight(&self, initial: &InitialState) -> Trajectory {
        let start = vec3(initial.position_m);
        let start_yaw = initial.euler_rad[2] as f32;
        match self {
            TrajectoryConfig::Hover { position_m, yaw_rad } => Trajectory::Hover {
                position_world_m: position_m.map_or(start, vec3),
                yaw_rad: yaw_rad.map_or(start_yaw, |y| y as f32),
            },
            TrajectoryConfig::HeadingRate { target_m, move_start_s, move_duration_s, yaw_rate_radps } => {
                Trajectory::HeadingRate {
                    start_world_m: start,
                    target_world_m: vec3(*target_m),
                    move_start_s: *move_start_s as f32,
                    move_duration_s: *move_duration_s as f32,
                    initial_yaw_rad: start_yaw,
                    yaw_rate_radps: *yaw_rate_radps as f32,
                }
            }
            TrajectoryConfig::Waypoints { points, cruise_speed_mps, hold_s } => {
                let mut path = WaypointPath {
                    points: [Waypoint::default(); MAX_WAYPOINTS],
                    count: points.len().min(MAX_WAYPOINTS),
                    cruise_speed_mps: *cruise_speed_mps as f32,
                    hold_s: *hold_s as f32,
                };
                for (slot, point) in path.points.iter_mut().zip(points) {
                    *slot = Waypoint { position_world_m: vec3(point.position_m), yaw_rad: point.yaw_rad as f32 };
                }
                Trajectory::Waypoints { start_world_m: start, start_yaw_rad: start_yaw, path }
            }
            TrajectoryConfig::Helix { center_m, angular_rate_radps, climb_rate_mps, ramp_s } => Trajectory::Helix {
                start_world_m: start,
                center_world_m: FlightVec3::new(center_m[0] as f32, center_m[1] as f32, start.z),
                angular_rate_radps: *angular_rate_radps as f32,
                climb_rate_mps: *climb_rate_mps as f32,
                ramp_s: *ramp_s as f32,
            },
        }
    }
}

impl CascadeSettings {
    /// The flight code's configuration for this scenario.
    pub fn to_flight(&self, vehicle: &VehicleParams, initial: &InitialState, control_period_s: f64) -> CascadeConfig {
        let mut config = CascadeConfig::new(vehicle_model(vehicle), self.trajectory.to_flight(initial));
        config.rate_loop = match self.rate_loop {
            RateLoopChoice::SlidingMode => RateLoopKind::SlidingMode,
            RateLoopChoice::Pid => RateLoopKind::Pid,
        };
        config.fdi.enabled = self.fdi;
        config.fdi.identification_hold_s = (self.fdi_delay_s - control_period_s).max(0.0) as f32;
        let threshold = (self.fdi_threshold_degps as f32).to_radians();
        config.fdi.rate_jump_threshold_radps = [threshold, threshold];
        config.estimator.gravity_mps2 = vehicle.gravity_mps2 as f32;
        if let Some(emergency) = &self.emergency {
            config.emergency = emergency.to_flight(vehicle.gravity_mps2);
        }
        config.relaxed_hover.enabled = self.relaxed_hover;
        config
    }
}
