//! The flight code's tunable values as MAVLink parameters: their names,
//! ranges, and how they are read from and written into a
//! [`CascadeConfig`]. The firmware answers the parameter protocol with them
//! (and saves them in flash); the simulator's side sets them before a run
//! (`HilComputer::configure`, with the `plant` feature), so that a board in the loop
//! flies the scenario's settings rather than its own.
//!
//! Every value travels as MAVLink's REAL32, switches as 0 or 1 and the
//! rate loop as its code, so that no ground station has to know how an
//! autopilot packs integers into the float.

use mavlink::dialects::common::{MavParamType, PARAM_SET_DATA, PARAM_VALUE_DATA};
use quadftc_flight::CascadeConfig;
use quadftc_flight::rate_loop::RateLoopKind;

use crate::MavMessage;

/// Length of a parameter's name on the wire `[bytes]`.
pub const NAME_LEN: usize = 16;

/// One parameter: its MAVLink name and range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamSpec {
    /// Its name, at most 16 characters.
    pub name: &'static str,
    /// Smallest value accepted.
    pub min: f32,
    /// Largest value accepted.
    pub max: f32,
    /// Only whole numbers (switches, codes).
    pub whole: bool,
}

/// The parameters, in the order of their index.
pub const PARAMS: [ParamSpec; 5] = [
    // FdiConfig::enabled.
    ParamSpec { name: "FDI_ENABLE", min: 0.0, max: 1.0, whole: true },
    // FdiConfig::rate_jump_threshold_radps (both axes), in °/s as section 4.4 gives it.
    ParamSpec { name: "FDI_THRESH_DPS", min: 0.5, max: 20.0, whole: false },
    // FdiConfig::identification_hold_s: detection to the loss being used.
    ParamSpec { name: "FDI_DELAY_S", min: 0.0, max: 1.0, whole: false },
    // CascadeConfig::rate_loop: 0 the sliding mode of eqs. (14)-(19), 1 the PID.
    ParamSpec { name: "RATE_LOOP", min: 0.0, max: 1.0, whole: true },
    // EmergencyConfig::enabled: section 2's emergency landing logic.
    ParamSpec { name: "EMERG_ENABLE", min: 0.0, max: 1.0, whole: true },
];

/// How many parameters there are.
pub const PARAM_COUNT: usize = PARAMS.len();

/// Why a parameter was not set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamError {
    /// No parameter has this name.
    Unknown,
    /// The value is outside the parameter's range, not whole where it
    /// must be, or not finite.
    OutOfRange,
}

/// The values of [`PARAMS`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    values: [f32; PARAM_COUNT],
}

impl Params {
    /// The values `config` flies with.
    pub fn of(config: &CascadeConfig) -> Self {
        let switch = |on: bool| if on { 1.0 } else { 0.0 };
        let rate_loop = match config.rate_loop {
            RateLoopKind::SlidingMode => 0.0,
            RateLoopKind::Pid => 1.0,
        };
        Params {
            values: [
                switch(config.fdi.enabled),
                config.fdi.rate_jump_threshold_radps[0].to_degrees(),
                config.fdi.identification_hold_s,
                rate_loop,
                switch(config.emergency.enabled),
            ],
        }
    }

    /// The values in index order, each checked against its range.
    pub fn from_values(values: [f32; PARAM_COUNT]) -> Result<Self, ParamError> {
        let mut params = Params { values };
        for (spec, value) in PARAMS.iter().zip(values) {
            params.set(spec.name, value)?;
        }
        Ok(params)
    }

    /// The values in index order.
    pub fn values(&self) -> [f32; PARAM_COUNT] {
        self.values
    }

    /// Writes the values into `config`.
    pub fn apply(&self, config: &mut CascadeConfig) {
        let [fdi, threshold_dps, delay_s, rate_loop, emergency] = self.values;
        config.fdi.enabled = fdi != 0.0;
        config.fdi.rate_jump_threshold_radps = [threshold_dps.to_radians(); 2];
        config.fdi.identification_hold_s = delay_s;
        config.rate_loop = if rate_loop == 0.0 { RateLoopKind::SlidingMode } else { RateLoopKind::Pid };
        config.emergency.enabled = emergency != 0.0;
    }

    /// The value of parameter `index`.
    pub fn get(&self, index: usize) -> Option<f32> {
        self.values.get(index).copied()
    }

    /// The index of the parameter named `name`.
    pub fn index_of(name: &str) -> Option<usize> {
        PARAMS.iter().position(|spec| spec.name == name)
    }

    /// Sets parameter `name` to `value`; returns its index.
    pub fn set(&mut self, name: &str, value: f32) -> Result<usize, ParamError> {
        let index = Self::index_of(name).ok_or(ParamError::Unknown)?;
        let spec = &PARAMS[index];
        let whole = !spec.whole || libm::roundf(value) == value;
        if !(spec.min..=spec.max).contains(&value) || !whole {
            return Err(ParamError::OutOfRange);
        }
        self.values[index] = value;
        Ok(index)
    }

    /// PARAM_VALUE of parameter `index`.
    pub fn value_message(&self, index: usize) -> Option<MavMessage> {
        let spec = PARAMS.get(index)?;
        Some(MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: self.values[index],
            param_count: PARAM_COUNT as u16,
            param_index: index as u16,
            param_id: name_field(spec.name).into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        }))
    }

    /// PARAM_SET of parameter `index` to this value, for system `target_system` (0: every system).
    pub fn set_message(&self, index: usize, target_system: u8) -> Option<MavMessage> {
        let spec = PARAMS.get(index)?;
        Some(MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: self.values[index],
            target_system,
            target_component: 0,
            param_id: name_field(spec.name).into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        }))
    }
}

/// A parameter's name as its 16-byte field, NUL-padded.
fn name_field(name: &str) -> [u8; NAME_LEN] {
    let mut field = [0u8; NAME_LEN];
    field[..name.len()].copy_from_slice(name.as_bytes());
    field
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadftc_flight::math::Vec3;
    use quadftc_flight::trajectory::Trajectory;
    use quadftc_flight::vehicle::S500;

    fn config() -> CascadeConfig {
        CascadeConfig::new(S500, Trajectory::Hover { position_world_m: Vec3::zeros(), yaw_rad: 0.0 })
    }

    #[test]
    fn the_parameters_are_the_configs_values_and_write_them_back() {
        let mut config = config();
        let mut params = Params::of(&config);
        assert_eq!(params.get(1).map(|dps| (dps - 2.0).abs() < 1e-5), Some(true), "the paper's 2 °/s");
        assert_eq!(params.set("RATE_LOOP", 1.0), Ok(3));
        assert_eq!(params.set("FDI_THRESH_DPS", 3.5), Ok(1));
        assert_eq!(params.set("EMERG_ENABLE", 0.0), Ok(4));
        params.apply(&mut config);
        assert_eq!(config.rate_loop, RateLoopKind::Pid);
        assert_eq!(config.fdi.rate_jump_threshold_radps, [3.5f32.to_radians(); 2]);
        assert!(!config.emergency.enabled);
        assert_eq!(Params::of(&config), params);
        assert_eq!(Params::from_values(params.values()), Ok(params));
    }

    #[test]
    fn a_value_outside_its_range_or_an_unknown_name_is_refused() {
        let mut params = Params::of(&config());
        let before = params;
        let cases = [
            ("FDI_THRESH_DPS", 0.1, ParamError::OutOfRange),
            ("FDI_DELAY_S", f32::NAN, ParamError::OutOfRange),
            ("RATE_LOOP", 0.5, ParamError::OutOfRange),
            ("FDI_ENABLE", 2.0, ParamError::OutOfRange),
            ("NO_SUCH_PARAM", 1.0, ParamError::Unknown),
        ];
        for (name, value, error) in cases {
            assert_eq!(params.set(name, value), Err(error), "{name} = {value}");
        }
        assert_eq!(params, before);
        assert_eq!(Params::from_values([0.0, 30.0, 0.0, 0.0, 0.0]), Err(ParamError::OutOfRange));
        assert!(PARAMS.iter().all(|spec| spec.name.len() <= NAME_LEN));
    }

    #[test]
    fn param_value_and_param_set_name_and_count_each_parameter() {
        let params = Params::of(&config());
        let Some(MavMessage::PARAM_VALUE(value)) = params.value_message(2) else { panic!("a PARAM_VALUE") };
        assert_eq!(value.param_id.to_str().ok(), Some("FDI_DELAY_S"));
        assert_eq!((value.param_index, value.param_count), (2, 5));
        assert_eq!(value.param_type, MavParamType::MAV_PARAM_TYPE_REAL32);
        assert!(params.value_message(PARAM_COUNT).is_none());
        let Some(MavMessage::PARAM_SET(set)) = params.set_message(1, 0) else { panic!("a PARAM_SET") };
        assert_eq!((set.param_id.to_str().ok(), set.param_value), (Some("FDI_THRESH_DPS"), params.get(1).unwrap()));
        assert_eq!((set.target_system, set.param_type), (0, MavParamType::MAV_PARAM_TYPE_REAL32));
        assert!(params.set_message(PARAM_COUNT, 0).is_none());
    }
}
