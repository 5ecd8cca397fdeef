//! What a run leaves behind: one [`Record`] per control period (true state
//! and the inertial sensors' readings), the CSV
//! they are written as (a column table shared by every consumer), and the
//! run's [`Summary`].

use alloc::string::String;
use alloc::vec::Vec;
use core::fmt::Write;

use serde::Serialize;

/// The vehicle's true state at one instant, in the scenario's units.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct TrueState {
    /// Time `[s]`.
    pub t_s: f64,
    /// Position in the world frame (x east, y north, z up) `[m]`.
    pub position_m: [f64; 3],
    /// Velocity in the world frame `[m/s]`.
    pub velocity_mps: [f64; 3],
    /// ZYX Euler angles `[roll, pitch, yaw]` `[rad]`.
    pub euler_rad: [f64; 3],
    /// Body rates `[p, q, r]` `[rad/s]`.
    pub body_rates_radps: [f64; 3],
    /// Rotor speeds `[rpm]`.
    pub rotor_speeds_rpm: [f64; 4],
}

/// One telemetry row: the true state at a control instant, the faults in
/// force and the inertial sensors' readings.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Record {
    /// The true state.
    pub truth: TrueState,
    /// True loss of each rotor, f_i of eq. (10).
    pub rotor_losses: [f64; 4],
    /// The latest gyroscope sample, body rates as measured `[rad/s]`.
    pub gyro_radps: [f64; 3],
    /// The latest accelerometer sample, specific force in the body frame `[m/s²]`.
    pub accel_mps2: [f64; 3],
}

/// One CSV column: its header (name and SI unit suffix) and its value.
pub struct Column {
    /// Header text.
    pub name: &'static str,
    /// Reads the column's value from a record.
    pub value: fn(&Record) -> f64,
}

macro_rules! columns {
    ($($name:literal => |$r:ident| $value:expr),* $(,)?) => {
        &[$(Column { name: $name, value: |$r: &Record| $value }),*]
    };
}

/// The telemetry columns, in CSV order.
pub const COLUMNS: &[Column] = columns![
    "t_s" => |r| r.truth.t_s,
    "x_m" => |r| r.truth.position_m[0],
    "y_m" => |r| r.truth.position_m[1],
    "z_m" => |r| r.truth.position_m[2],
    "vx_mps" => |r| r.truth.velocity_mps[0],
    "vy_mps" => |r| r.truth.velocity_mps[1],
    "vz_mps" => |r| r.truth.velocity_mps[2],
    "roll_rad" => |r| r.truth.euler_rad[0],
    "pitch_rad" => |r| r.truth.euler_rad[1],
    "yaw_rad" => |r| r.truth.euler_rad[2],
    "p_radps" => |r| r.truth.body_rates_radps[0],
    "q_radps" => |r| r.truth.body_rates_radps[1],
    "r_radps" => |r| r.truth.body_rates_radps[2],
    "rotor1_rpm" => |r| r.truth.rotor_speeds_rpm[0],
    "rotor2_rpm" => |r| r.truth.rotor_speeds_rpm[1],
    "rotor3_rpm" => |r| r.truth.rotor_speeds_rpm[2],
    "rotor4_rpm" => |r| r.truth.rotor_speeds_rpm[3],
    "loss1" => |r| r.rotor_losses[0],
    "loss2" => |r| r.rotor_losses[1],
    "loss3" => |r| r.rotor_losses[2],
    "loss4" => |r| r.rotor_losses[3],
    "gyro_p_radps" => |r| r.gyro_radps[0],
    "gyro_q_radps" => |r| r.gyro_radps[1],
    "gyro_r_radps" => |r| r.gyro_radps[2],
    "accel_x_mps2" => |r| r.accel_mps2[0],
    "accel_y_mps2" => |r| r.accel_mps2[1],
    "accel_z_mps2" => |r| r.accel_mps2[2],
];

/// The CSV header line, with its newline.
pub fn csv_header() -> String {
    let mut line = String::new();
    for (i, column) in COLUMNS.iter().enumerate() {
        if i > 0 {
            line.push(',');
        }
        line.push_str(column.name);
    }
    line.push('\n');
    line
}

/// Appends one record as a CSV line. Floats are written in Rust's shortest
/// round-trip form, so the same run gives byte-identical files everywhere;
/// the `Debug` flavour of it switches to exponent notation for tiny and huge
/// magnitudes (`1.7e-17`) instead of writing dozens of zeros.
pub fn push_csv_row(out: &mut String, record: &Record) {
    for (i, column) in COLUMNS.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        // Writing into a String cannot fail.
        let _ = write!(out, "{:?}", (column.value)(record));
    }
    out.push('\n');
}

/// The whole CSV of a run.
pub fn to_csv(records: &[Record]) -> String {
    let mut out = csv_header();
    for record in records {
        push_csv_row(&mut out, record);
    }
    out
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// The run has not reached its end yet (a summary taken while it streams).
    Running,
    /// The scenario's whole duration was simulated.
    Completed,
    /// The vehicle hit the ground too fast or too tilted.
    Crashed,
}

/// One contact with the ground coming from the air.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Touchdown {
    /// Time of contact `[s]`.
    pub t_s: f64,
    /// Speed at contact `[m/s]`.
    pub speed_mps: f64,
    /// Vertical speed at contact, downward positive `[m/s]`.
    pub vertical_speed_mps: f64,
    /// Tilt of the body z axis from the vertical at contact `[deg]`.
    pub tilt_deg: f64,
    /// Whether the gear survived it (within the vehicle's safe speed and tilt).
    pub safe: bool,
}

/// The state at the end of a run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FinalState {
    /// The true state.
    #[serde(flatten)]
    pub truth: TrueState,
    /// Resting on the ground.
    pub on_ground: bool,
}

/// The run in one JSON object (`quadftc run --summary`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// True when the run ended in a crash.
    pub crashed: bool,
    /// How the run ended, or `running` while it goes on.
    pub end_reason: EndReason,
    /// Simulated time actually run `[s]` (shorter than the scenario's on a crash).
    pub duration_s: f64,
    /// The final state.
    #[serde(rename = "final")]
    pub final_state: FinalState,
    /// Every touchdown, the crash included.
    pub touchdowns: Vec<Touchdown>,
    /// Time each rotor's command was clamped to its speed limits `[s]`.
    pub saturated_s: [f64; 4],
}
