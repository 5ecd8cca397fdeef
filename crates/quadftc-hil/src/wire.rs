//! What each message of the exchange carries, both ways, and its framing.
//!
//! Simulator to flight computer, one burst per control period, all with
//! the period's `time_usec`: a float array (see [`FloatArray`]) for each of the GPS fix,
//! the sonar range and the companion's landing report that this period
//! has, then `HIL_SENSOR` (the IMU, magnetometer and barometer, PX4's FRD
//! body frame), whose `fields_updated` also announces those arrays.
//! Flight computer to simulator: the flight code's telemetry as a
//! float array, then `HIL_ACTUATOR_CONTROLS` with the rotor speed
//! commands (in rpm, not PX4's normalised throttle: the flight code
//! commands speeds) and the lockstep flag.

use mavlink::dialects::common::{
    ATTITUDE_DATA, COMMAND_ACK_DATA, COMMAND_LONG_DATA, DISTANCE_SENSOR_DATA, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA,
    HIL_ACTUATOR_CONTROLS_DATA, HIL_GPS_DATA, HIL_SENSOR_DATA, HilActuatorControlsFlags, HilSensorUpdatedFlags,
    LOCAL_POSITION_NED_DATA, MavDistanceSensor, MavMessage, MavModeFlag, MavSensorOrientation, PARAM_REQUEST_LIST_DATA,
    PARAM_REQUEST_READ_DATA, PARAM_SET_DATA, PARAM_VALUE_DATA, STATUSTEXT_DATA, SYS_STATUS_DATA, V2_EXTENSION_DATA,
};
use mavlink::{MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, MessageData};
use quadftc_flight::CascadeOutput;
use quadftc_flight::emergency::{GroundType, LandingReport, MAX_CANDIDATES, SiteCandidate};
use quadftc_flight::math::Vec3;
use quadftc_flight::measurements::{GpsMeasurement, ImuMeasurement, SensorInputs};

/// [`FloatArray`] kind of the GPS fix: position then velocity, the flight
/// code's world frame (x east, y north, z up) `[m, m/s]`.
pub const GPS_ARRAY: u16 = 0x8000;
/// [`FloatArray`] kind of the sonar's slant range `[m]`.
pub const SONAR_ARRAY: u16 = 0x8001;
/// [`FloatArray`] kind of the companion's landing report (layout: [`report_values`]).
pub const REPORT_ARRAY: u16 = 0x8002;
/// [`FloatArray`] kind of the flight code's telemetry (layout: [`FlightValues`]).
pub const FLIGHT_ARRAY: u16 = 0x8003;

/// Values a [`FloatArray`] holds.
pub const ARRAY_LEN: usize = 60;

/// Up to 60 f32 values of one period, in a `V2_EXTENSION` whose
/// `message_type` (32768 and up: MAVLink's local experiments) says what
/// they are, its payload the period's `time_usec` then the values, little
/// endian. `DEBUG_FLOAT_ARRAY` would say it plainly, but its values are a
/// MAVLink 2 extension field, and the mavlink crate's extension feature
/// builds its XML code generator for the target as well, which no_std
/// cannot (quick-xml needs std); `TUNNEL`'s payload type is an enum that
/// the crate's parser refuses outside its registered values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloatArray {
    /// What the values are: [`GPS_ARRAY`] and the others.
    pub kind: u16,
    /// The period's `time_usec`.
    pub time_usec: u64,
    /// The values; those a kind does not use are zero.
    pub data: [f32; ARRAY_LEN],
}

impl FloatArray {
    /// The message carrying it.
    pub fn to_message(&self) -> MavMessage {
        let mut payload = [0u8; 249];
        payload[..8].copy_from_slice(&self.time_usec.to_le_bytes());
        for (slot, value) in payload[8..].chunks_exact_mut(4).zip(&self.data) {
            slot.copy_from_slice(&value.to_le_bytes());
        }
        MavMessage::V2_EXTENSION(V2_EXTENSION_DATA {
            message_type: self.kind,
            target_network: 0,
            target_system: 0,
            target_component: 0,
            payload,
        })
    }

    /// The array a message carries, if it is one of quadftc's.
    pub fn from_message(message: &MavMessage) -> Option<Self> {
        let MavMessage::V2_EXTENSION(extension) = message else { return None };
        if extension.message_type < GPS_ARRAY {
            return None;
        }
        let mut time = [0u8; 8];
        time.copy_from_slice(&extension.payload[..8]);
        let mut data = [0.0; ARRAY_LEN];
        for (value, bytes) in data.iter_mut().zip(extension.payload[8..].chunks_exact(4)) {
            *value = f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
        }
        Some(FloatArray { kind: extension.message_type, time_usec: u64::from_le_bytes(time), data })
    }
}

/// `HIL_SENSOR.fields_updated` bits of quadftc's own (PX4 uses bits 0-12
/// and 31): this period's burst has the GPS fix array.
pub const UPDATED_GPS: u32 = 1 << 16;
/// This period's burst has the sonar array.
pub const UPDATED_SONAR: u32 = 1 << 17;
/// This period's burst has the landing report array.
pub const UPDATED_REPORT: u32 = 1 << 18;

/// The IMU's six `fields_updated` bits.
fn imu_flags() -> HilSensorUpdatedFlags {
    HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_XACC
        | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_YACC
        | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_ZACC
        | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_XGYRO
        | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_YGYRO
        | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_ZGYRO
}

/// The magnetometer's three `fields_updated` bits.
fn magnetometer_flags() -> HilSensorUpdatedFlags {
    HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_XMAG
        | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_YMAG
        | HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_ZMAG
}

/// The flight code's body frame (x forward, y left, z up) to PX4's FRD and
/// back: a negation, exact for every f32.
fn flu_frd(v: Vec3) -> [f32; 3] {
    [v.x, -v.y, -v.z]
}

/// PX4's FRD to the flight code's body frame.
fn frd_flu(x: f32, y: f32, z: f32) -> Vec3 {
    Vec3::new(x, -y, -z)
}

/// MAVLink 2 framing: the header of each frame this side sends.
#[derive(Clone, Copy, Debug)]
pub struct Framer {
    header: MavHeader,
}

impl Framer {
    /// Frames from system `system_id`, component `component_id`.
    pub fn new(system_id: u8, component_id: u8) -> Self {
        Framer { header: MavHeader { system_id: system_id.into(), component_id, sequence: 0 } }
    }

    /// One frame of `message`, if it is one of [`USED_MESSAGES`]; the
    /// sequence counts frames.
    pub fn frame(&mut self, message: &MavMessage) -> Option<MAVLinkV2MessageRaw> {
        let mut raw = MAVLinkV2MessageRaw::new();
        serialize_used(&mut raw, self.header, message)?;
        self.header.sequence = self.header.sequence.wrapping_add(1);
        Some(raw)
    }
}

/// Declares the messages quadftc sends and receives, once, and the two
/// functions that serialise and parse exactly those. Framing a `MavMessage`
/// through the mavlink crate's enum (`serialize_message`, `read_message`)
/// matches every common.xml message and so links every one's serialiser
/// and parser into the firmware; one `MessageData` at a time links only
/// these.
macro_rules! used_messages {
    ($($variant:ident: $data:ident),+ $(,)?) => {
        /// The messages quadftc's exchange, telemetry and protocols use, both ways.
        pub const USED_MESSAGES: &[&str] = &[$(stringify!($variant)),+];

        /// Serialises `message` into `raw`, if it is one of [`USED_MESSAGES`].
        fn serialize_used(raw: &mut MAVLinkV2MessageRaw, header: MavHeader, message: &MavMessage) -> Option<()> {
            match message {
                $(MavMessage::$variant(data) => raw.serialize_message_data(header, data),)+
                _ => return None,
            }
            Some(())
        }

        /// The message of a frame whose checksum was checked, if it is one of
        /// [`USED_MESSAGES`] and its payload parses.
        pub fn parse_used(message_id: u32, payload: &[u8]) -> Option<MavMessage> {
            match message_id {
                $(<$data as MessageData>::ID => {
                    <$data as MessageData>::deser(MavlinkVersion::V2, payload).ok().map(MavMessage::$variant)
                })+
                _ => None,
            }
        }
    };
}

used_messages! {
    HIL_SENSOR: HIL_SENSOR_DATA,
    HIL_GPS: HIL_GPS_DATA,
    DISTANCE_SENSOR: DISTANCE_SENSOR_DATA,
    V2_EXTENSION: V2_EXTENSION_DATA,
    HIL_ACTUATOR_CONTROLS: HIL_ACTUATOR_CONTROLS_DATA,
    HEARTBEAT: HEARTBEAT_DATA,
    SYS_STATUS: SYS_STATUS_DATA,
    ATTITUDE: ATTITUDE_DATA,
    LOCAL_POSITION_NED: LOCAL_POSITION_NED_DATA,
    GLOBAL_POSITION_INT: GLOBAL_POSITION_INT_DATA,
    STATUSTEXT: STATUSTEXT_DATA,
    COMMAND_LONG: COMMAND_LONG_DATA,
    COMMAND_ACK: COMMAND_ACK_DATA,
    PARAM_REQUEST_LIST: PARAM_REQUEST_LIST_DATA,
    PARAM_REQUEST_READ: PARAM_REQUEST_READ_DATA,
    PARAM_SET: PARAM_SET_DATA,
    PARAM_VALUE: PARAM_VALUE_DATA,
}

/// The float array of `kind` of the period at `time_usec`.
fn array(time_usec: u64, kind: u16, values: &[f32]) -> MavMessage {
    let mut data = [0.0; ARRAY_LEN];
    data[..values.len()].copy_from_slice(values);
    FloatArray { kind, time_usec, data }.to_message()
}

/// An `Option<f32>` as one value: `None` is NaN (the values it carries,
/// clearances and losses, are finite whenever they are there).
fn optional(value: Option<f32>) -> f32 {
    value.unwrap_or(f32::NAN)
}

/// The inverse of [`optional`].
fn present(value: f32) -> Option<f32> {
    (!value.is_nan()).then_some(value)
}

/// The landing report as 56 values: the candidates (x, y, z, clearance,
/// ground code, detector score each), then the count, the emptiest point
/// (x, y, z; NaN when none), its clearance, the target's, the required and
/// the nadir clearance (NaN when none).
pub fn report_values(report: &LandingReport) -> [f32; 6 * MAX_CANDIDATES + 8] {
    let mut values = [0.0; 6 * MAX_CANDIDATES + 8];
    for (slot, candidate) in values.chunks_exact_mut(6).zip(&report.candidates) {
        let p = candidate.position_world_m;
        slot.copy_from_slice(&[
            p.x,
            p.y,
            p.z,
            candidate.clearance_m,
            f32::from(candidate.ground as u8),
            candidate.detector_score,
        ]);
    }
    let emptiest = report.emptiest_world_m.map_or([f32::NAN; 3], |p| [p.x, p.y, p.z]);
    let tail = &mut values[6 * MAX_CANDIDATES..];
    tail[0] = f32::from(report.count);
    tail[1..4].copy_from_slice(&emptiest);
    tail[4] = report.emptiest_clearance_m;
    tail[5] = optional(report.target_clearance_m);
    tail[6] = report.required_clearance_m;
    tail[7] = optional(report.nadir_clearance_m);
    values
}

/// The landing report back from [`report_values`]; `None` if a count or a
/// ground code is not one the flight code knows.
pub fn report_from_values(values: &[f32]) -> Option<LandingReport> {
    let mut report = LandingReport::default();
    for (candidate, slot) in report.candidates.iter_mut().zip(values.chunks_exact(6)) {
        *candidate = SiteCandidate {
            position_world_m: Vec3::new(slot[0], slot[1], slot[2]),
            clearance_m: slot[3],
            ground: GroundType::from_code(code(slot[4])?)?,
            detector_score: slot[5],
        };
    }
    let tail = values.get(6 * MAX_CANDIDATES..6 * MAX_CANDIDATES + 8)?;
    report.count = code(tail[0]).filter(|&count| usize::from(count) <= MAX_CANDIDATES)?;
    report.emptiest_world_m = present(tail[1]).map(|x| Vec3::new(x, tail[2], tail[3]));
    report.emptiest_clearance_m = tail[4];
    report.target_clearance_m = present(tail[5]);
    report.required_clearance_m = tail[6];
    report.nadir_clearance_m = present(tail[7]);
    Some(report)
}

/// A code (a count, a rotor, a phase) carried as an f32, back; `None` if
/// the value is not a whole number from 0 to 255.
pub fn code(value: f32) -> Option<u8> {
    ((0.0..=255.0).contains(&value) && value == f32::from(value as u8)).then_some(value as u8)
}

/// Latitude of the world frame's origin: PX4's simulators' default home
/// (`PX4_HOME_LAT`), so that a ground station shows the vehicle where PX4
/// users expect a simulated one `[°]`.
pub const HOME_LATITUDE_DEG: f64 = 47.397742;
/// Longitude of the origin (`PX4_HOME_LON`) `[°]`.
pub const HOME_LONGITUDE_DEG: f64 = 8.545594;
/// Altitude of the origin above mean sea level (`PX4_HOME_ALT`) `[m]`.
pub const HOME_ALTITUDE_M: f64 = 488.0;
/// WGS-84 equatorial radius, for the local-to-geodetic step `[m]`.
const EARTH_RADIUS_M: f64 = 6_378_137.0;

/// A world-frame position (x east, y north, z up) as MAVLink's latitude,
/// longitude `[1e-7 °]` and altitude above mean sea level `[mm]`, the
/// origin at the home position, on a flat earth about it (1 km away the
/// error is 0.1 m).
pub fn geodetic(position_world_m: Vec3) -> (i32, i32, i32) {
    let north_rad = f64::from(position_world_m.y) / EARTH_RADIUS_M;
    let east_rad = f64::from(position_world_m.x) / (EARTH_RADIUS_M * libm::cos(HOME_LATITUDE_DEG.to_radians()));
    (
        libm::round((HOME_LATITUDE_DEG + north_rad.to_degrees()) * 1e7) as i32,
        libm::round((HOME_LONGITUDE_DEG + east_rad.to_degrees()) * 1e7) as i32,
        libm::round((HOME_ALTITUDE_M + f64::from(position_world_m.z)) * 1e3) as i32,
    )
}

/// A speed in MAVLink's cm/s, saturated to an i16.
pub fn centimetres_per_second(speed_mps: f32) -> i16 {
    libm::roundf(speed_mps * 100.0).clamp(f32::from(i16::MIN), f32::from(i16::MAX)) as i16
}

/// The GPS fix as PX4's `HIL_GPS`, for flight computers that read it (the
/// flight code reads the exact float array): a 3-D fix, NED velocities.
fn hil_gps(time_usec: u64, gps: &GpsMeasurement) -> MavMessage {
    let (lat, lon, alt) = geodetic(gps.position_world_m);
    let v = gps.velocity_world_mps;
    let ground_speed_mps = libm::sqrtf(v.x * v.x + v.y * v.y);
    let course_deg = libm::atan2f(v.x, v.y).to_degrees();
    let course_deg = if course_deg < 0.0 { course_deg + 360.0 } else { course_deg };
    MavMessage::HIL_GPS(HIL_GPS_DATA {
        time_usec,
        lat,
        lon,
        alt,
        eph: u16::MAX,
        epv: u16::MAX,
        vel: centimetres_per_second(ground_speed_mps).unsigned_abs(),
        vn: centimetres_per_second(v.y),
        ve: centimetres_per_second(v.x),
        vd: centimetres_per_second(-v.z),
        cog: libm::roundf(course_deg * 100.0) as u16 % 36_000,
        fix_type: 3,
        satellites_visible: u8::MAX,
    })
}

/// The sonar's range as `DISTANCE_SENSOR`, pointing down, in whole
/// centimetres (the flight code reads the exact float array); its limits
/// are the estimator's.
fn distance_sensor(time_usec: u64, range_m: f32) -> MavMessage {
    let limits = quadftc_flight::estimator::EstimatorConfig::default();
    let centimetres = |m: f32| libm::roundf(m * 100.0).clamp(0.0, f32::from(u16::MAX)) as u16;
    MavMessage::DISTANCE_SENSOR(DISTANCE_SENSOR_DATA {
        time_boot_ms: (time_usec / 1000) as u32,
        min_distance: centimetres(limits.sonar_min_range_m),
        max_distance: centimetres(limits.sonar_max_range_m),
        current_distance: centimetres(range_m),
        mavtype: MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND,
        id: 0,
        orientation: MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270,
        covariance: u8::MAX,
    })
}

/// The simulator's burst for one period: up to three arrays (the GPS fix
/// and the sonar also as PX4's `HIL_GPS` and `DISTANCE_SENSOR`), then `HIL_SENSOR`.
#[derive(Clone, Debug)]
pub struct SensorBurst {
    messages: [Option<MavMessage>; 6],
}

impl SensorBurst {
    /// The messages carrying `inputs` and the companion's `report` at `time_usec`.
    pub fn new(time_usec: u64, inputs: &SensorInputs, report: Option<&LandingReport>) -> Self {
        let mut updated = HilSensorUpdatedFlags::empty();
        let gps = inputs.gps.map(|gps| {
            updated |= HilSensorUpdatedFlags::from_bits_retain(UPDATED_GPS);
            let (p, v) = (gps.position_world_m, gps.velocity_world_mps);
            array(time_usec, GPS_ARRAY, &[p.x, p.y, p.z, v.x, v.y, v.z])
        });
        let sonar = inputs.sonar_range_m.map(|range| {
            updated |= HilSensorUpdatedFlags::from_bits_retain(UPDATED_SONAR);
            array(time_usec, SONAR_ARRAY, &[range])
        });
        let report = report.map(|report| {
            updated |= HilSensorUpdatedFlags::from_bits_retain(UPDATED_REPORT);
            array(time_usec, REPORT_ARRAY, &report_values(report))
        });
        let imu = inputs.imu.unwrap_or_default();
        let [xacc, yacc, zacc] = flu_frd(imu.specific_force_body_mps2);
        let [xgyro, ygyro, zgyro] = flu_frd(imu.angular_velocity_body_radps);
        if inputs.imu.is_some() {
            updated |= imu_flags();
        }
        let [xmag, ymag, zmag] = flu_frd(inputs.magnetic_field_body_ut.unwrap_or_default());
        if inputs.magnetic_field_body_ut.is_some() {
            updated |= magnetometer_flags();
        }
        if inputs.barometer_altitude_m.is_some() {
            updated |= HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_PRESSURE_ALT;
        }
        let sensor = MavMessage::HIL_SENSOR(HIL_SENSOR_DATA {
            time_usec,
            xacc,
            yacc,
            zacc,
            xgyro,
            ygyro,
            zgyro,
            xmag,
            ymag,
            zmag,
            pressure_alt: inputs.barometer_altitude_m.unwrap_or_default(),
            fields_updated: updated,
            ..HIL_SENSOR_DATA::DEFAULT
        });
        let px4_gps = inputs.gps.map(|gps| hil_gps(time_usec, &gps));
        let px4_sonar = inputs.sonar_range_m.map(|range| distance_sensor(time_usec, range));
        SensorBurst { messages: [gps, px4_gps, sonar, px4_sonar, report, Some(sensor)] }
    }

    /// The messages in the order they are sent.
    pub fn messages(&self) -> impl Iterator<Item = &MavMessage> {
        self.messages.iter().flatten()
    }
}

/// One period's sensors as the flight computer gathered them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorPeriod {
    /// The period's `time_usec`.
    pub time_usec: u64,
    /// What the sensors read.
    pub inputs: SensorInputs,
    /// The companion's report, at a camera instant.
    pub report: Option<LandingReport>,
}

/// Gathers a burst on the flight computer's side.
#[derive(Clone, Copy, Debug, Default)]
pub struct SensorCollector {
    period: Option<SensorPeriod>,
    /// The `fields_updated` of the period's `HIL_SENSOR`, once it came.
    announced: Option<u32>,
    /// Which arrays came ([`UPDATED_GPS`] and the others).
    arrived: u32,
    /// Whether the period was handed out already since its last `HIL_SENSOR`.
    handed_out: bool,
}

impl SensorCollector {
    /// Takes one message; returns the period once its burst is complete:
    /// at its `HIL_SENSOR` (again at each resent one, so that a flight
    /// computer whose answer was lost answers again), or at the last
    /// announced array if that came later. A message of an earlier period
    /// than the one gathered (a delayed frame) is ignored; one of a later
    /// period starts gathering that one.
    pub fn accept(&mut self, message: &MavMessage) -> Option<SensorPeriod> {
        let array = FloatArray::from_message(message).filter(|array| array.kind != FLIGHT_ARRAY);
        let time_usec = match (message, &array) {
            (MavMessage::HIL_SENSOR(sensor), _) => sensor.time_usec,
            (_, Some(array)) => array.time_usec,
            _ => return None,
        };
        match self.period.map(|p| p.time_usec) {
            Some(current) if time_usec < current => return None,
            Some(current) if time_usec == current => {}
            _ => {
                *self = SensorCollector::default();
                self.period = Some(SensorPeriod { time_usec, inputs: SensorInputs::default(), report: None });
            }
        }
        let period = self.period.as_mut()?;
        match (message, array) {
            (MavMessage::HIL_SENSOR(sensor), _) => {
                let flags = sensor.fields_updated;
                let has = |bits: HilSensorUpdatedFlags| flags.contains(bits);
                period.inputs.imu = has(imu_flags()).then(|| ImuMeasurement {
                    angular_velocity_body_radps: frd_flu(sensor.xgyro, sensor.ygyro, sensor.zgyro),
                    specific_force_body_mps2: frd_flu(sensor.xacc, sensor.yacc, sensor.zacc),
                });
                period.inputs.magnetic_field_body_ut =
                    has(magnetometer_flags()).then(|| frd_flu(sensor.xmag, sensor.ymag, sensor.zmag));
                period.inputs.barometer_altitude_m =
                    has(HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_PRESSURE_ALT).then_some(sensor.pressure_alt);
                self.announced = Some(flags.bits() & (UPDATED_GPS | UPDATED_SONAR | UPDATED_REPORT));
                self.handed_out = false;
            }
            (_, Some(array)) => {
                let d = &array.data;
                let bit = match array.kind {
                    GPS_ARRAY => {
                        period.inputs.gps = Some(GpsMeasurement {
                            position_world_m: Vec3::new(d[0], d[1], d[2]),
                            velocity_world_mps: Vec3::new(d[3], d[4], d[5]),
                        });
                        UPDATED_GPS
                    }
                    SONAR_ARRAY => {
                        period.inputs.sonar_range_m = Some(d[0]);
                        UPDATED_SONAR
                    }
                    REPORT_ARRAY => {
                        period.report = Some(report_from_values(d)?);
                        UPDATED_REPORT
                    }
                    _ => return None,
                };
                self.arrived |= bit;
            }
            _ => return None,
        }
        let announced = self.announced?;
        if self.handed_out || announced & !self.arrived != 0 {
            return None;
        }
        self.handed_out = true;
        // Arrays a `HIL_SENSOR` did not announce belong to no reading.
        let mut complete = *period;
        if announced & UPDATED_GPS == 0 {
            complete.inputs.gps = None;
        }
        if announced & UPDATED_SONAR == 0 {
            complete.inputs.sonar_range_m = None;
        }
        if announced & UPDATED_REPORT == 0 {
            complete.report = None;
        }
        Some(complete)
    }
}

/// The flight code's telemetry of one step as f32 values, in the order of
/// the simulator's record (the record's flight columns, then what its
/// summary counts):
///
/// | index | what |
/// |---|---|
/// | 0-11 | estimated position, velocity, Euler angles, body rates |
/// | 12-15 | the motor model's rotor speeds `[rpm]` |
/// | 16-19 | demanded thrust and torques |
/// | 20-28 | reference position; roll and pitch setpoints and reference yaw; rate setpoint |
/// | 29-32 | compensated losses |
/// | 33-34 | the detector's tested jump `[°/s]` |
/// | 35-36 | emergency phase and reason codes |
/// | 37-39 | the site (x, y) and its clearance (NaN when none) |
/// | 40-44 | identification: rotor (NaN when none), loss, loss at detection, samples, time `[s]` |
/// | 45-47 | second fault confirmed (0 or 1), second rotor (NaN when none), its loss |
/// | 48-51 | rotors at a limit (0 or 1) |
/// | 52 | the number of the report the site was chosen from (NaN when none; exact in f32 up to 2^24 reports) |
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlightValues(pub [f32; FLIGHT_VALUES]);

/// How many values [`FlightValues`] has.
pub const FLIGHT_VALUES: usize = 53;

impl FlightValues {
    /// The values of a flight-code step.
    pub fn of(out: &CascadeOutput) -> Self {
        let e = &out.estimate;
        let d = &out.demand;
        let id = out.fdi.identification;
        let second = out.fdi.second_rotor;
        let site = out.emergency.site_world_m;
        let mut v = [0.0; FLIGHT_VALUES];
        let columns: [&[f32]; 17] = [
            e.position_world_m.as_slice(),
            e.velocity_world_mps.as_slice(),
            &e.euler.to_array(),
            e.angular_velocity_body_radps.as_slice(),
            &out.rotor_speed_model_rpm,
            &[d.thrust_n, d.torque_body_nm.x, d.torque_body_nm.y, d.torque_body_nm.z],
            out.reference.position_world_m.as_slice(),
            &[out.attitude_setpoint.roll_rad, out.attitude_setpoint.pitch_rad, out.reference.yaw_rad],
            out.rate_setpoint.angular_velocity_body_radps.as_slice(),
            &out.loss_estimate,
            &out.fdi.rate_jump_radps.map(f32::to_degrees),
            &[f32::from(out.emergency.phase as u8), f32::from(out.emergency.reason as u8)],
            &[site.map_or(f32::NAN, |p| p.x), site.map_or(f32::NAN, |p| p.y), optional(out.emergency.site_clearance_m)],
            &[
                id.map_or(f32::NAN, |i| f32::from(i.rotor)),
                id.map_or(0.0, |i| i.loss),
                id.map_or(0.0, |i| i.loss_at_detection),
                id.map_or(0.0, |i| i.samples as f32),
                id.map_or(0.0, |i| i.detected_at_s),
            ],
            &[
                f32::from(u8::from(out.fdi.second_fault)),
                second.map_or(f32::NAN, |s| f32::from(s.rotor)),
                second.map_or(0.0, |s| s.loss),
            ],
            &out.mixer.saturation.rotor_at_limit.map(|at| f32::from(u8::from(at))),
            &[out.emergency.site_report.map_or(f32::NAN, |n| n as f32)],
        ];
        let mut at = 0;
        for column in columns {
            v[at..at + column.len()].copy_from_slice(column);
            at += column.len();
        }
        FlightValues(v)
    }
}

/// The flight computer's answer to one period: its telemetry, then the commands.
pub fn answer(time_usec: u64, out: &CascadeOutput, armed: bool) -> [MavMessage; 2] {
    let values = FlightValues::of(out);
    let mut controls = [0.0; 16];
    controls[..4].copy_from_slice(&out.rotor_speed_cmd_rpm);
    let mode = if armed { MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED } else { MavModeFlag::empty() }
        | MavModeFlag::MAV_MODE_FLAG_HIL_ENABLED;
    [
        array(time_usec, FLIGHT_ARRAY, &values.0),
        MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
            time_usec,
            controls,
            mode,
            flags: HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
        }),
    ]
}

/// One period's answer as the simulator gathered it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Answer {
    /// The period's `time_usec`.
    pub time_usec: u64,
    /// Rotor speed commands `[rpm]`.
    pub rotor_speed_cmd_rpm: [f32; 4],
    /// The flight code's telemetry.
    pub values: FlightValues,
}

/// Gathers the answer of one period on the simulator's side.
#[derive(Clone, Copy, Debug)]
pub struct AnswerCollector {
    time_usec: u64,
    values: Option<FlightValues>,
}

impl AnswerCollector {
    /// Waits for the answer to the period at `time_usec`.
    pub fn new(time_usec: u64) -> Self {
        AnswerCollector { time_usec, values: None }
    }

    /// Takes one message; returns the answer once both its messages came.
    /// Messages of other periods (a late answer to an earlier one) are ignored.
    pub fn accept(&mut self, message: &MavMessage) -> Option<Answer> {
        if let Some(array) = FloatArray::from_message(message) {
            if array.kind == FLIGHT_ARRAY && array.time_usec == self.time_usec {
                let mut values = [0.0; FLIGHT_VALUES];
                values.copy_from_slice(&array.data[..FLIGHT_VALUES]);
                self.values = Some(FlightValues(values));
            }
            return None;
        }
        match message {
            MavMessage::HIL_ACTUATOR_CONTROLS(controls) if controls.time_usec == self.time_usec => {
                let mut rotor_speed_cmd_rpm = [0.0; 4];
                rotor_speed_cmd_rpm.copy_from_slice(&controls.controls[..4]);
                Some(Answer { time_usec: self.time_usec, rotor_speed_cmd_rpm, values: self.values? })
            }
            _ => None,
        }
    }
}

/// The messages in `bytes`, one after the other, through the mavlink
/// crate's reader: frames with a bad checksum or an unknown message are
/// skipped, and the end of the bytes ends the iteration.
pub fn messages_in(bytes: &[u8]) -> impl Iterator<Item = MavMessage> + '_ {
    let mut reader = mavlink::MavlinkReader::new(bytes);
    core::iter::from_fn(move || reader.read_message::<MavMessage>(mavlink::MavlinkVersion::V2).ok().map(|(_, m)| m))
}

/// The messages of [`USED_MESSAGES`] in `bytes`, read as the firmware reads
/// them: checksummed raw frames, then [`parse_used`]; other frames are skipped.
pub fn used_messages_in(bytes: &[u8]) -> impl Iterator<Item = MavMessage> + '_ {
    let mut reader = mavlink::MavlinkReader::new(bytes);
    core::iter::from_fn(move || {
        loop {
            match reader.read_raw_message::<MavMessage>(mavlink::MavlinkVersion::V2) {
                Ok(raw) => match parse_used(raw.message_id(), raw.payload()) {
                    Some(message) => return Some(message),
                    None => continue,
                },
                Err(_) => return None,
            }
        }
    })
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::vec::Vec;

    use super::*;

    /// Values whose bits must survive: signed zeros, subnormals, extremes.
    const AWKWARD: [f32; 8] = [-0.0, 0.0, 1.0e-40, -3.4e38, 9.806_65, 57.3, -1.0 / 3.0, 49_999.996];

    fn inputs(i: usize) -> SensorInputs {
        let v = |k: usize| Vec3::new(AWKWARD[(i + k) % 8], AWKWARD[(i + k + 1) % 8], AWKWARD[(i + k + 2) % 8]);
        SensorInputs {
            imu: Some(ImuMeasurement { angular_velocity_body_radps: v(0), specific_force_body_mps2: v(3) }),
            magnetic_field_body_ut: i.is_multiple_of(2).then(|| v(1)),
            gps: i.is_multiple_of(3).then(|| GpsMeasurement { position_world_m: v(2), velocity_world_mps: v(5) }),
            sonar_range_m: i.is_multiple_of(4).then_some(AWKWARD[i % 8]),
            barometer_altitude_m: (!i.is_multiple_of(5)).then_some(AWKWARD[(i + 4) % 8]),
        }
    }

    fn bits(inputs: &SensorInputs) -> Vec<u32> {
        let mut out = Vec::new();
        let mut push = |v: Option<Vec3>| out.extend(v.map_or([u32::MAX; 3], |v| <[f32; 3]>::from(v).map(f32::to_bits)));
        push(inputs.imu.map(|i| i.angular_velocity_body_radps));
        push(inputs.imu.map(|i| i.specific_force_body_mps2));
        push(inputs.magnetic_field_body_ut);
        push(inputs.gps.map(|g| g.position_world_m));
        push(inputs.gps.map(|g| g.velocity_world_mps));
        out.push(inputs.sonar_range_m.map_or(u32::MAX, f32::to_bits));
        out.push(inputs.barometer_altitude_m.map_or(u32::MAX, f32::to_bits));
        out
    }

    fn report() -> LandingReport {
        let mut report = LandingReport {
            count: 2,
            emptiest_clearance_m: 4.5,
            required_clearance_m: 3.0,
            ..LandingReport::default()
        };
        report.candidates[0] = SiteCandidate {
            position_world_m: Vec3::new(12.25, -3.5, 0.0),
            clearance_m: 5.0,
            ground: GroundType::Road,
            detector_score: 0.75,
        };
        report.emptiest_world_m = Some(Vec3::new(-1.0, 2.0, -0.0));
        report.nadir_clearance_m = Some(0.125);
        report
    }

    /// Frames a burst and parses it back through the mavlink crate.
    fn through_the_wire(burst: &SensorBurst) -> Vec<MavMessage> {
        let mut framer = Framer::new(1, 200);
        let bytes: Vec<u8> =
            burst.messages().flat_map(|m| framer.frame(m).expect("used").raw_bytes().to_vec()).collect();
        messages_in(&bytes).collect()
    }

    #[test]
    fn sensor_bursts_arrive_bit_for_bit() {
        for i in 0..24 {
            let sent = inputs(i);
            let with_report = (i % 6 == 0).then(report);
            let messages = through_the_wire(&SensorBurst::new(10_000 * i as u64, &sent, with_report.as_ref()));
            let mut collector = SensorCollector::default();
            let periods: Vec<SensorPeriod> = messages.iter().filter_map(|m| collector.accept(m)).collect();
            assert_eq!(periods.len(), 1, "case {i}: one period, at its HIL_SENSOR");
            assert_eq!(bits(&periods[0].inputs), bits(&sent), "case {i}");
            assert_eq!(periods[0].report, with_report, "case {i}");
            assert_eq!(periods[0].time_usec, 10_000 * i as u64);
        }
    }

    #[test]
    fn a_burst_missing_an_announced_array_waits_for_it() {
        let sent = inputs(0);
        let messages = through_the_wire(&SensorBurst::new(50_000, &sent, Some(&report())));
        assert_eq!(messages.len(), 6, "GPS (twice), sonar (twice), report, HIL_SENSOR");
        let mut collector = SensorCollector::default();
        // The GPS array is lost: the HIL_SENSOR announces it, so no period yet.
        assert!(messages[1..].iter().all(|m| collector.accept(m).is_none()));
        // The burst again: complete at the GPS array it lacked, and again at
        // the resent HIL_SENSOR (which a flight computer answers from its cache).
        let again: Vec<_> = messages.iter().filter_map(|m| collector.accept(m)).collect();
        assert_eq!(again.len(), 2);
        assert_eq!(again[0], again[1]);
        assert_eq!(bits(&again[0].inputs), bits(&sent));
        // A delayed frame of an earlier period is ignored; a later period starts afresh.
        let earlier = through_the_wire(&SensorBurst::new(40_000, &sent, None));
        assert!(earlier.iter().all(|m| collector.accept(m).is_none()));
        let later = through_the_wire(&SensorBurst::new(60_000, &inputs(1), None));
        let next: Vec<_> = later.iter().filter_map(|m| collector.accept(m)).collect();
        assert_eq!((next.len(), next[0].time_usec), (1, 60_000));
    }

    #[test]
    fn the_used_messages_frame_and_parse_back_and_no_other_frames() {
        use mavlink::Message;
        use mavlink::dialects::common::TIMESYNC_DATA;
        let mut framer = Framer::new(1, 1);
        let mut sent = Vec::new();
        for name in USED_MESSAGES {
            let id = MavMessage::message_id_from_name(name).expect("a common.xml message");
            let message = MavMessage::default_message_from_id(id).expect("a common.xml message");
            let raw = framer.frame(&message).expect("framed");
            // Parsed back both ways: by the crate's whole-dialect reader and by ours.
            assert_eq!(messages_in(raw.raw_bytes()).collect::<Vec<_>>(), core::slice::from_ref(&message), "{name}");
            assert_eq!(parse_used(raw.message_id(), raw.payload()), Some(message.clone()), "{name}");
            sent.push(message);
        }
        assert_eq!(sent.len(), 17);
        assert!(framer.frame(&MavMessage::TIMESYNC(TIMESYNC_DATA::default())).is_none());
        assert_eq!(parse_used(TIMESYNC_DATA::ID, &[0; 16]), None);
    }

    #[test]
    fn px4s_gps_and_distance_messages_carry_the_fix_and_the_range_rounded() {
        let inputs = SensorInputs {
            gps: Some(GpsMeasurement {
                position_world_m: Vec3::new(100.0, 200.0, 10.0),
                velocity_world_mps: Vec3::new(-1.0, 0.0, -0.5),
            }),
            sonar_range_m: Some(1.234),
            ..SensorInputs::default()
        };
        let messages = through_the_wire(&SensorBurst::new(2_500_000, &inputs, None));
        let Some(MavMessage::HIL_GPS(gps)) = messages.iter().find(|m| matches!(m, MavMessage::HIL_GPS(_))) else {
            panic!("a HIL_GPS")
        };
        // 200 m north, 100 m east of home at 47.4° N (as GLOBAL_POSITION_INT).
        assert_eq!((gps.lat, gps.lon, gps.alt), (473_995_386, 85_469_211, 498_000));
        assert_eq!((gps.vn, gps.ve, gps.vd, gps.vel, gps.cog), (0, -100, 50, 100, 27_000), "heading west");
        assert_eq!((gps.time_usec, gps.fix_type), (2_500_000, 3));
        let Some(MavMessage::DISTANCE_SENSOR(sonar)) =
            messages.iter().find(|m| matches!(m, MavMessage::DISTANCE_SENSOR(_)))
        else {
            panic!("a DISTANCE_SENSOR")
        };
        assert_eq!((sonar.current_distance, sonar.time_boot_ms), (123, 2500));
        assert_eq!(sonar.orientation, MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270);
    }

    #[test]
    fn the_report_keeps_every_field() {
        let sent = report();
        assert_eq!(report_from_values(&report_values(&sent)), Some(sent));
        let mut bad = report_values(&sent);
        bad[4] = 99.0;
        assert_eq!(report_from_values(&bad), None, "no such ground type");
        bad = report_values(&sent);
        bad[6 * MAX_CANDIDATES] = 9.0;
        assert_eq!(report_from_values(&bad), None, "more candidates than a report holds");
    }
}

#[cfg(test)]
mod fuzz {
    extern crate std;
    use std::vec::Vec;

    use super::*;
    use crate::lockstep::Responder;

    /// Frames received per run of the property: random bytes and valid
    /// frames of every message the exchange uses with random bytes changed,
    /// cut or repeated. `QUADFTC_FUZZ_FRAMES` raises it (10^6 for the figure
    /// in the firmware's README).
    fn frames() -> u64 {
        std::env::var("QUADFTC_FUZZ_FRAMES").ok().and_then(|n| n.parse().ok()).unwrap_or(20_000)
    }

    #[test]
    fn the_receive_path_survives_random_and_mutated_frames() {
        // The simulator's seeded generator: the same stream on every run.
        let mut rng = quadftc_sim::rng::Rng::new(0x9e37_79b9_7f4a_7c15, 0);
        let mut framer = Framer::new(1, 200);
        let inputs = SensorInputs {
            imu: Some(ImuMeasurement::default()),
            gps: Some(GpsMeasurement::default()),
            sonar_range_m: Some(1.0),
            ..SensorInputs::default()
        };
        // The burst's frames, and one of every message quadftc uses (commands, parameters).
        let burst = SensorBurst::new(10_000, &inputs, Some(&LandingReport::default()));
        let others = USED_MESSAGES.iter().filter_map(|name| {
            let id = <MavMessage as mavlink::Message>::message_id_from_name(name)?;
            <MavMessage as mavlink::Message>::default_message_from_id(id)
        });
        let messages: Vec<MavMessage> = burst.messages().cloned().chain(others).collect();
        let valid: Vec<Vec<u8>> =
            messages.iter().map(|m| framer.frame(m).expect("used").raw_bytes().to_vec()).collect();
        let mut responder = Responder::new();
        let mut answers = AnswerCollector::new(10_000);
        let (mut parsed, mut periods) = (0u64, 0u64);
        for _ in 0..frames() {
            let mut frame = match rng.next_u64() % 3 {
                0 => (0..rng.next_u64() % 300).map(|_| rng.next_u64() as u8).collect(),
                _ => valid[(rng.next_u64() % valid.len() as u64) as usize].clone(),
            };
            for _ in 0..rng.next_u64() % 4 {
                if !frame.is_empty() {
                    let at = (rng.next_u64() % frame.len() as u64) as usize;
                    frame[at] = rng.next_u64() as u8;
                }
            }
            if rng.next_u64().is_multiple_of(8) {
                frame.truncate((rng.next_u64() % (frame.len() as u64 + 1)) as usize);
            }
            // The firmware's reader (raw frames, then only the used messages)
            // reads what the crate's whole-dialect reader reads of them.
            let used = |m: &MavMessage| USED_MESSAGES.contains(&<MavMessage as mavlink::Message>::message_name(m));
            let ours: Vec<MavMessage> = used_messages_in(&frame).collect();
            assert_eq!(ours, messages_in(&frame).filter(used).collect::<Vec<_>>());
            for message in messages_in(&frame) {
                parsed += 1;
                answers.accept(&message);
                if responder.accept(&message, |period| [period_answer(period), period_answer(period)]).is_some() {
                    periods += 1;
                }
            }
        }
        // The valid frames left unchanged (2/3 chosen valid, 1/4 of them with
        // no byte changed, 7/8 of those whole: one in seven) were read.
        assert!(parsed > frames() / 10, "{parsed} messages parsed");
        assert!(periods > 0, "complete periods were found among them");
        std::println!("{} frames: {parsed} messages parsed, {periods} periods complete", frames());
    }

    fn period_answer(period: &SensorPeriod) -> MavMessage {
        FloatArray { kind: FLIGHT_ARRAY, time_usec: period.time_usec, data: [0.0; ARRAY_LEN] }.to_message()
    }
}
