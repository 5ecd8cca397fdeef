//! What a run leaves behind: one [`Record`] per control period (true state,
//! the inertial sensors' readings and what the flight code computed), the
//! CSV they are written as (a column table shared by every consumer), and
//! the run's [`Summary`].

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
/// force, the inertial sensors' readings and the flight code's view.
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
    /// The wind at the vehicle, world frame (east, north, up) `[m/s]`; zero
    /// without a `[wind]`.
    pub wind_mps: [f64; 3],
    /// What the controller computed at this instant.
    pub flight: FlightRecord,
}

impl Record {
    /// The airspeed's magnitude, |v − w| `[m/s]`.
    pub fn airspeed_mps(&self) -> f64 {
        let [vx, vy, vz] = self.truth.velocity_mps;
        let [wx, wy, wz] = self.wind_mps;
        libm::sqrt((vx - wx) * (vx - wx) + (vy - wy) * (vy - wy) + (vz - wz) * (vz - wz))
    }
}

/// What the controller computed at one instant, widened to f64. Fields a
/// controller does not compute (the open loop estimates nothing) are NaN,
/// which the CSV writes as `NaN`, the spelling pandas, NumPy and
/// JavaScript's `parseFloat` all read as "no value".
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlightRecord {
    /// Estimated position `[m]`.
    pub est_position_m: [f64; 3],
    /// Estimated velocity `[m/s]`.
    pub est_velocity_mps: [f64; 3],
    /// Estimated ZYX Euler angles `[rad]`.
    pub est_euler_rad: [f64; 3],
    /// Estimated body rates `[rad/s]`.
    pub est_body_rates_radps: [f64; 3],
    /// The flight code's model of the rotor speeds `[rpm]`.
    pub est_rotor_speeds_rpm: [f64; 4],
    /// Demanded virtual inputs `[u_z N, u_φ N·m, u_θ N·m, u_ψ N·m]` (eq. 7).
    pub virtual_inputs: [f64; 4],
    /// Rotor speed commands sent `[rpm]`.
    pub rotor_cmd_rpm: [f64; 4],
    /// Reference position `[m]`.
    pub ref_position_m: [f64; 3],
    /// Commanded Euler angles: roll and pitch from the position loop, yaw
    /// from the trajectory `[rad]`.
    pub ref_euler_rad: [f64; 3],
    /// Body-rate command of the attitude loop `[rad/s]`.
    pub ref_body_rates_radps: [f64; 3],
    /// Loss per rotor the mixer compensates (f̂_i).
    pub loss_estimate: [f64; 4],
    /// The detector's tested jump `[Δp, Δq]` `[°/s]`.
    pub fdi_jump_degps: [f64; 2],
    /// The emergency phase's code (`quadftc_flight::emergency::Phase`,
    /// 0 nominal to 8 safe crash).
    pub emergency_phase: f64,
    /// The code of the reason of its latest transition
    /// (`quadftc_flight::emergency::TransitionReason`).
    pub emergency_reason: f64,
    /// The chosen site, or the safe crash's target `[x, y]` `[m]`.
    pub site_m: [f64; 2],
    /// The number of the camera report the chosen site was taken from
    /// (`EmergencyOutput::site_report`, the run's frames counted from 0).
    pub site_report: f64,
}

impl Default for FlightRecord {
    fn default() -> Self {
        FlightRecord {
            est_position_m: [f64::NAN; 3],
            est_velocity_mps: [f64::NAN; 3],
            est_euler_rad: [f64::NAN; 3],
            est_body_rates_radps: [f64::NAN; 3],
            est_rotor_speeds_rpm: [f64::NAN; 4],
            virtual_inputs: [f64::NAN; 4],
            rotor_cmd_rpm: [f64::NAN; 4],
            ref_position_m: [f64::NAN; 3],
            ref_euler_rad: [f64::NAN; 3],
            ref_body_rates_radps: [f64::NAN; 3],
            loss_estimate: [f64::NAN; 4],
            fdi_jump_degps: [f64::NAN; 2],
            emergency_phase: f64::NAN,
            emergency_reason: f64::NAN,
            site_m: [f64::NAN; 2],
            site_report: f64::NAN,
        }
    }
}

/// One CSV column: its header (name and SI unit suffix) and its value.
pub struct Column {
    /// Header text.
    pub name: &'static str,
    /// Reads the column's value from a record.
    pub value: fn(&Record) -> f64,
}

/// Declares [`COLUMNS`] and [`push_row_values`] from one list, so the two
/// can never disagree on a column or its order.
macro_rules! columns {
    ($($name:literal => |$r:ident| $value:expr),* $(,)?) => {
        /// The telemetry columns, in CSV order.
        pub const COLUMNS: &[Column] = &[$(Column { name: $name, value: |$r: &Record| $value }),*];

        /// A record's values in [`COLUMNS`] order. Equal to calling each
        /// column's `value`, but inlined: the browser's worker hands out
        /// every value of every record, and one indirect call per value was
        /// a fifth of its time.
        fn row_values(record: &Record) -> [f64; COLUMN_COUNT] {
            [$({
                let $r = record;
                $value
            }),*]
        }
    };
}

/// How many columns a record has.
const COLUMN_COUNT: usize = COLUMNS.len();

/// Appends a record's values in [`COLUMNS`] order (the same values as each column's `value`).
pub fn push_row_values(record: &Record, out: &mut Vec<f64>) {
    out.extend_from_slice(&row_values(record));
}

columns! {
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
    "est_x_m" => |r| r.flight.est_position_m[0],
    "est_y_m" => |r| r.flight.est_position_m[1],
    "est_z_m" => |r| r.flight.est_position_m[2],
    "est_vx_mps" => |r| r.flight.est_velocity_mps[0],
    "est_vy_mps" => |r| r.flight.est_velocity_mps[1],
    "est_vz_mps" => |r| r.flight.est_velocity_mps[2],
    "est_roll_rad" => |r| r.flight.est_euler_rad[0],
    "est_pitch_rad" => |r| r.flight.est_euler_rad[1],
    "est_yaw_rad" => |r| r.flight.est_euler_rad[2],
    "est_p_radps" => |r| r.flight.est_body_rates_radps[0],
    "est_q_radps" => |r| r.flight.est_body_rates_radps[1],
    "est_r_radps" => |r| r.flight.est_body_rates_radps[2],
    "est_rotor1_rpm" => |r| r.flight.est_rotor_speeds_rpm[0],
    "est_rotor2_rpm" => |r| r.flight.est_rotor_speeds_rpm[1],
    "est_rotor3_rpm" => |r| r.flight.est_rotor_speeds_rpm[2],
    "est_rotor4_rpm" => |r| r.flight.est_rotor_speeds_rpm[3],
    "uz_N" => |r| r.flight.virtual_inputs[0],
    "uroll_Nm" => |r| r.flight.virtual_inputs[1],
    "upitch_Nm" => |r| r.flight.virtual_inputs[2],
    "uyaw_Nm" => |r| r.flight.virtual_inputs[3],
    "rotor1_cmd_rpm" => |r| r.flight.rotor_cmd_rpm[0],
    "rotor2_cmd_rpm" => |r| r.flight.rotor_cmd_rpm[1],
    "rotor3_cmd_rpm" => |r| r.flight.rotor_cmd_rpm[2],
    "rotor4_cmd_rpm" => |r| r.flight.rotor_cmd_rpm[3],
    "ref_x_m" => |r| r.flight.ref_position_m[0],
    "ref_y_m" => |r| r.flight.ref_position_m[1],
    "ref_z_m" => |r| r.flight.ref_position_m[2],
    "ref_roll_rad" => |r| r.flight.ref_euler_rad[0],
    "ref_pitch_rad" => |r| r.flight.ref_euler_rad[1],
    "ref_yaw_rad" => |r| r.flight.ref_euler_rad[2],
    "ref_p_radps" => |r| r.flight.ref_body_rates_radps[0],
    "ref_q_radps" => |r| r.flight.ref_body_rates_radps[1],
    "ref_r_radps" => |r| r.flight.ref_body_rates_radps[2],
    "loss_est1" => |r| r.flight.loss_estimate[0],
    "loss_est2" => |r| r.flight.loss_estimate[1],
    "loss_est3" => |r| r.flight.loss_estimate[2],
    "loss_est4" => |r| r.flight.loss_estimate[3],
    "fdi_dp_degps" => |r| r.flight.fdi_jump_degps[0],
    "fdi_dq_degps" => |r| r.flight.fdi_jump_degps[1],
    "emergency_state" => |r| r.flight.emergency_phase,
    "emergency_reason" => |r| r.flight.emergency_reason,
    "site_x_m" => |r| r.flight.site_m[0],
    "site_y_m" => |r| r.flight.site_m[1],
    "site_report" => |r| r.flight.site_report,
    "wind_east_mps" => |r| r.wind_mps[0],
    "wind_north_mps" => |r| r.wind_mps[1],
    "wind_up_mps" => |r| r.wind_mps[2],
    "airspeed_mps" => |r| r.airspeed_mps(),
}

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

/// The longest text of a double (`-2.2250738585072014e-308`) `[bytes]`.
const MAX_FLOAT_TEXT: usize = 24;

/// Bytes a line can take, a comma or the newline after each value, and
/// room for [`put`]'s last 16-byte copy `[bytes]`.
const LINE_BUFFER: usize = COLUMN_COUNT * (MAX_FLOAT_TEXT + 1) + 16;

/// Writes records as CSV lines, one after another. Floats are written in
/// Rust's shortest round-trip form, so the same run gives byte-identical
/// files everywhere; the `Debug` flavour of it switches to exponent
/// notation for tiny and huge magnitudes (`1.7e-17`) instead of writing
/// dozens of zeros. A line is made in a buffer of its own and appended
/// whole, each text put there by two fixed-size copies rather than a
/// `memcpy` call a value; a value with the bits of the same column in the
/// line before is copied from that line's text of it (the faults' losses,
/// the reference's position while it holds and the idle emergency logic's
/// columns repeat: a quarter of paper-fig6's values). The CSV of
/// paper-fig6 flown 60 s took 117 M instructions with a `String` push a
/// value and `Debug` for its ties, and takes 97 M so (`cargo xtask bench
/// -- --cli-only` prints the totals, with the flight's alone).
#[derive(Clone, Debug)]
pub struct CsvRows {
    /// This line and the previous one, alternately.
    lines: [[u8; LINE_BUFFER]; 2],
    /// Which of `lines` holds the previous line.
    previous: usize,
    /// Whether a line was written.
    has_previous: bool,
    /// Each value's bits in the previous line.
    previous_bits: [u64; COLUMN_COUNT],
    /// Where each value's text ends in the previous line (a comma follows).
    previous_ends: [usize; COLUMN_COUNT],
}

impl CsvRows {
    /// A writer with no line written.
    pub fn new() -> Self {
        CsvRows {
            lines: [[0; LINE_BUFFER]; 2],
            previous: 0,
            has_previous: false,
            previous_bits: [0; COLUMN_COUNT],
            previous_ends: [0; COLUMN_COUNT],
        }
    }

    /// Appends one record as a CSV line.
    pub fn push(&mut self, out: &mut Vec<u8>, record: &Record) {
        let values = row_values(record);
        let [first, second] = &mut self.lines;
        let (line, previous) = if self.previous == 0 { (second, &*first) } else { (first, &*second) };
        let mut buffer = zmij::Buffer::new();
        let mut at = 0;
        let mut previous_start = 0;
        for (i, &value) in values.iter().enumerate() {
            let bits = value.to_bits();
            let previous_end = self.previous_ends[i];
            let repeated = self.has_previous && bits == self.previous_bits[i];
            at = match previous.get(previous_start..previous_end) {
                Some(text) if repeated => put(line, at, text),
                _ => put_float(line, at, &mut buffer, value),
            };
            previous_start = previous_end + 1;
            self.previous_ends[i] = at;
            self.previous_bits[i] = bits;
            line[at] = b',';
            at += 1;
        }
        line[at - 1] = b'\n';
        out.extend_from_slice(&line[..at]);
        self.previous = 1 - self.previous;
        self.has_previous = true;
    }
}

impl Default for CsvRows {
    fn default() -> Self {
        Self::new()
    }
}

/// Puts `text` (at most 32 bytes) into `line` at `at` and returns where
/// it ends: two overlapping copies of a fixed size the compiler writes as
/// a load and a store each (three bytes for up to three), where
/// `copy_from_slice` of a length known only at run time calls `memcpy`.
#[inline(always)]
fn put(line: &mut [u8; LINE_BUFFER], at: usize, text: &[u8]) -> usize {
    let n = text.len();
    match n {
        16..=32 => {
            line[at..at + 16].copy_from_slice(&text[..16]);
            line[at + n - 16..at + n].copy_from_slice(&text[n - 16..]);
        }
        8..=15 => {
            line[at..at + 8].copy_from_slice(&text[..8]);
            line[at + n - 8..at + n].copy_from_slice(&text[n - 8..]);
        }
        4..=7 => {
            line[at..at + 4].copy_from_slice(&text[..4]);
            line[at + n - 4..at + n].copy_from_slice(&text[n - 4..]);
        }
        1..=3 => {
            line[at] = text[0];
            line[at + n / 2] = text[n / 2];
            line[at + n - 1] = text[n - 1];
        }
        _ => line[at..at + n].copy_from_slice(text),
    }
    at + n
}

/// Puts `value` into `line` at `at` as `{:?}` writes it, through `zmij`
/// when that gives the same text, and returns where it ends: the same
/// shortest digits (zmij's text is ryu's), several times faster than
/// `core::fmt` (the CSV took twice as long as the flight; zmij writes a
/// value in about a third of ryu's instructions). They differ in two places:
/// - magnitudes in [1e-5, 1e-4) and from 1e16, which zmij writes as
///   decimals (`0.00002`) and `Debug` with an exponent (`2e-5`): below
///   1e-4 zmij's digits are rewritten with the exponent
///   ([`put_exponent_form`]); from 1e15 up `Debug` writes them;
/// - a tie, a double exactly halfway between its two nearest shortest
///   decimals: zmij rounds to even, `Debug` up (away from zero). A tie
///   needs the exact decimal expansion of m·2^-f (m odd, b bits) to have
///   one digit more than the shortest text (the halfway point of two
///   S-digit decimals has S+1 significant digits, the last a 5); it has at
///   least (b-1)·log10 2 + f·log10 5 + 1, so only doubles with few
///   fraction bits (large magnitudes, or few significant bits: 57·2^-22)
///   can tie. There zmij's last digit is raised by one when it rounded
///   down ([`round_tie_up`]).
fn put_float(line: &mut [u8; LINE_BUFFER], at: usize, buffer: &mut zmij::Buffer, value: f64) -> usize {
    if value.is_nan() {
        // The open loop's and the idle emergency logic's columns: many per row.
        return put(line, at, b"NaN");
    }
    if value == 0.0 {
        // Healthy rotors' losses and estimates, still air, the idle emergency
        // logic: a sixth of paper-fig6's values, each a zmij call otherwise.
        return put(line, at, if value.is_sign_negative() { b"-0.0" } else { b"0.0" });
    }
    let text = match shortest_agreement(value) {
        Agreement::Always => buffer.format_finite(value).as_bytes(),
        Agreement::UnlessTie(exact) => {
            let text = buffer.format_finite(value).as_bytes();
            // A tie's expansion has exactly one digit more than the text: 10^S ≤ exact < 10^(S+1).
            let digits = significant_digits(text);
            if (POWERS_OF_TEN[digits]..POWERS_OF_TEN[digits + 1]).contains(&exact) {
                let mut tie = [0u8; MAX_FLOAT_TEXT];
                return match round_tie_up(text, exact, &mut tie) {
                    Some(rounded) => put_text(line, at, rounded, value),
                    None => put_debug(line, at, value),
                };
            }
            text
        }
        Agreement::Never => return put_debug(line, at, value),
    };
    put_text(line, at, text, value)
}

/// Puts zmij's text of `value`, or `Debug`'s digits as zmij writes them,
/// as `Debug` writes it.
#[inline(always)]
fn put_text(line: &mut [u8; LINE_BUFFER], at: usize, text: &[u8], value: f64) -> usize {
    if libm::fabs(value) < 1e-4 && libm::fabs(value) >= 1e-5 {
        put_exponent_form(line, at, text, value)
    } else {
        put(line, at, text)
    }
}

/// zmij's text of a tie as `Debug` writes it, in `rounded`: zmij's digits
/// D against the exact expansion E (one digit more, ending in 5): D·10 + 5
/// = E when zmij rounded down, and the last digit, even, is raised by one
/// (no carry); D·10 − 5 = E when it rounded up, as `Debug` does. `None`
/// for anything else (not expected), which `Debug` then writes.
fn round_tie_up<'a>(text: &[u8], exact: u128, rounded: &'a mut [u8; MAX_FLOAT_TEXT]) -> Option<&'a [u8]> {
    let mantissa_end = text.iter().position(|&b| b == b'e').unwrap_or(text.len());
    let digits = text[..mantissa_end]
        .iter()
        .filter(|b| b.is_ascii_digit())
        .fold(0u128, |digits, &b| digits * 10 + u128::from(b - b'0'));
    let copy = rounded.get_mut(..text.len())?;
    copy.copy_from_slice(text);
    if digits * 10 + 5 == exact {
        let last = copy[..mantissa_end].iter_mut().rev().find(|b| b.is_ascii_digit())?;
        if !matches!(*last, b'0' | b'2' | b'4' | b'6' | b'8') {
            return None;
        }
        *last += 1;
    } else if digits * 10 != exact + 5 {
        return None;
    }
    Some(copy)
}

/// Puts `value` as `Debug` writes it, at some 3,800 instructions a number
/// against zmij's 150: the numbers zmij's text is not known to match.
fn put_debug(line: &mut [u8; LINE_BUFFER], at: usize, value: f64) -> usize {
    let mut text = DebugText { bytes: [0; MAX_FLOAT_TEXT], len: 0 };
    // A double's text fits in MAX_FLOAT_TEXT bytes; a longer one (none) would be cut.
    let _ = write!(text, "{value:?}");
    put(line, at, &text.bytes[..text.len])
}

/// A double's `Debug` text, written into a fixed buffer.
struct DebugText {
    bytes: [u8; MAX_FLOAT_TEXT],
    len: usize,
}

impl Write for DebugText {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let end = self.len + s.len();
        self.bytes.get_mut(self.len..end).ok_or(core::fmt::Error)?.copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

/// Puts a number of magnitude in [1e-5, 1e-4) that is not a tie as
/// `Debug` writes it, from zmij's decimal text of it: the same shortest
/// digits with an exponent, `0.0000123` as `1.23e-5` and `0.00002` as
/// `2e-5`. Any other text (not expected from zmij) takes `Debug`'s own path.
fn put_exponent_form(line: &mut [u8; LINE_BUFFER], at: usize, text: &[u8], value: f64) -> usize {
    let (sign, unsigned): (&[u8], &[u8]) = match text.strip_prefix(b"-") {
        Some(unsigned) => (b"-", unsigned),
        None => (b"", text),
    };
    match unsigned.strip_prefix(b"0.0000").map(|digits| digits.split_at_checked(1)) {
        Some(Some((first, rest))) if first != b"0" && rest.iter().all(u8::is_ascii_digit) => {
            let mut end = put(line, at, sign);
            end = put(line, end, first);
            if !rest.is_empty() {
                end = put(line, end, b".");
                end = put(line, end, rest);
            }
            put(line, end, b"e-5")
        }
        _ => put_debug(line, at, value),
    }
}

/// When zmij's text of a number is `Debug`'s (see [`put_float`]).
enum Agreement {
    /// Always: no tie is possible.
    Always,
    /// Unless the shortest text has one digit less than this, the number's
    /// exact decimal expansion (its digits as a whole number): only then can
    /// the number lie halfway between two shortest decimals.
    UnlessTie(u128),
    /// Never sure: `Debug` writes it.
    Never,
}

/// Whether zmij's text of `value` is `Debug`'s. A value in float32's
/// precision (the flight code's estimates and commands, some 5000 rpm) has
/// few fraction bits, so the tie bound does not clear it; its exact
/// expansion, `m·5^f` digits for `m·2^-f`, is short enough to count in a
/// `u128`.
fn shortest_agreement(value: f64) -> Agreement {
    let bits = value.to_bits();
    // A double is m·2^-f with f = 1075 − its biased exponent − the trailing
    // zeros of m (hidden bit included; a subnormal's f is larger still). 26
    // fraction bits alone make the expansion m·5^f at least 5^26, 19 digits,
    // which cannot tie (below): most doubles of a run. And m < 2^53 makes
    // the double below 2^27.
    if ((bits >> 52) & 0x7ff) + u64::from((bits | (1 << 52)).trailing_zeros()) <= 1075 - 26 {
        return Agreement::Always;
    }
    let magnitude = libm::fabs(value);
    if !value.is_finite() || magnitude >= 1e15 {
        return Agreement::Never;
    }
    if magnitude == 0.0 {
        return Agreement::Always;
    }
    let exponent = ((bits >> 52) & 0x7ff) as i64;
    let (mantissa, power) = if exponent == 0 {
        (bits & ((1 << 52) - 1), -1074)
    } else {
        ((bits & ((1 << 52) - 1)) | (1 << 52), exponent - 1075)
    };
    // value = mantissa · 2^power, mantissa ≠ 0.
    let zeros = i64::from(mantissa.trailing_zeros());
    let fraction_bits = -(power + zeros);
    if fraction_bits <= 0 {
        // A whole number below 1e15 is its own shortest text.
        return Agreement::Always;
    }
    // Here fraction_bits ≤ 25 (26 and more returned above), so m · 5^f < 2^53 · 5^25 < 2^112.
    let Some(&power_of_five) = usize::try_from(fraction_bits).ok().and_then(|f| POWERS_OF_FIVE.get(f)) else {
        return Agreement::Never;
    };
    // m is odd, 5^f is odd: the expansion ends in a non-zero digit.
    let exact = u128::from(mantissa >> zeros) * u128::from(power_of_five);
    // A tie of a shortest text of S ≤ 17 digits has S+1; and an expansion of
    // D ≤ 16 digits is the shortest text itself, so no tie: a decimal of
    // fewer digits is a multiple of ten units of the expansion's last digit,
    // which is a 5, so at least 5 units away, beyond the double's half ulp
    // (below 1.2e-16 · 10^D units). The float32 rotor speeds are such.
    if exact < POWERS_OF_TEN[16] || exact >= POWERS_OF_TEN[18] {
        return Agreement::Always;
    }
    Agreement::UnlessTie(exact)
}

/// 5^f for the fraction bits f an exact expansion is counted for (5^27 < 2^63).
const POWERS_OF_FIVE: [u64; 28] = {
    let mut powers = [1u64; 28];
    let mut f = 1;
    while f < powers.len() {
        powers[f] = powers[f - 1] * 5;
        f += 1;
    }
    powers
};

/// 10^S for a shortest text's digit count S (at most 17) and one more, up
/// to the largest in a `u128`, so no text can index past it.
const POWERS_OF_TEN: [u128; 39] = {
    let mut powers = [1u128; 39];
    let mut s = 1;
    while s < powers.len() {
        powers[s] = powers[s - 1] * 10;
        s += 1;
    }
    powers
};

/// The significant digits of a number's text (`-0.00125` has 3, `5000.5` 5),
/// its exponent (`e-7`) aside.
fn significant_digits(text: &[u8]) -> usize {
    let unsigned = text.strip_prefix(b"-").unwrap_or(text);
    // A number from 1 up, written as a decimal (`5000.5`, no exponent in
    // its last five bytes): every byte but the point is a significant digit.
    let from_one = unsigned.first().is_some_and(|b| (b'1'..=b'9').contains(b));
    if from_one && unsigned.contains(&b'.') && !unsigned.iter().rev().take(5).any(|&b| b == b'e') {
        return unsigned.len() - 1;
    }
    let mut digits = 0;
    for &byte in text {
        match byte {
            b'e' => break,
            // Leading zeros do not count.
            b'0' if digits == 0 => {}
            b'0'..=b'9' => digits += 1,
            _ => {}
        }
    }
    digits
}

/// The whole CSV of a run.
pub fn to_csv(records: &[Record]) -> String {
    let mut out = csv_header().into_bytes();
    let mut rows = CsvRows::new();
    for record in records {
        rows.push(&mut out, record);
    }
    // Every byte written is ASCII.
    String::from_utf8(out).unwrap_or_else(|error| String::from_utf8_lossy(error.as_bytes()).into_owned())
}

/// A fingerprint of a whole run: FNV-1a 64 over the little-endian bits of
/// every [`COLUMNS`] value of every record, in order, with every NaN taken as
/// the one quiet NaN (the CSV cannot tell NaN payloads apart, and a copy of
/// the digest computed from the CSV must agree). Two targets that give the
/// same digest computed the same bits, which is how the firmware under QEMU
/// is compared with the native run without shipping its telemetry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TelemetryDigest {
    hash: u64,
}

impl TelemetryDigest {
    /// FNV-1a's 64-bit offset basis.
    const OFFSET_BASIS: u64 = 0xcbf2_9ce4_8422_2325;
    /// FNV-1a's 64-bit prime.
    const PRIME: u64 = 0x0000_0100_0000_01b3;

    /// The digest of no records.
    pub const fn new() -> Self {
        TelemetryDigest { hash: Self::OFFSET_BASIS }
    }

    /// Adds one value.
    pub fn push_value(&mut self, value: f64) {
        let bits = if value.is_nan() { f64::NAN.to_bits() } else { value.to_bits() };
        for byte in bits.to_le_bytes() {
            self.hash = (self.hash ^ u64::from(byte)).wrapping_mul(Self::PRIME);
        }
    }

    /// Adds every column of one record.
    pub fn push(&mut self, record: &Record) {
        for value in row_values(record) {
            self.push_value(value);
        }
    }

    /// The digest so far.
    pub const fn value(&self) -> u64 {
        self.hash
    }
}

impl Default for TelemetryDigest {
    fn default() -> Self {
        Self::new()
    }
}

/// The [`TelemetryDigest`] of a run's records.
pub fn telemetry_digest(records: &[Record]) -> u64 {
    let mut digest = TelemetryDigest::new();
    for record in records {
        digest.push(record);
    }
    digest.value()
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
    /// The plant's state, the controller's command or the flight code's
    /// estimate stopped being finite (inputs the model cannot carry): the
    /// run ends at its last finite record rather than write NaN.
    NumericalFailure,
}

/// One contact with the ground coming from the air.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Touchdown {
    /// Time of contact `[s]`.
    pub t_s: f64,
    /// Where the vehicle touched the ground, `[x, y]` in the world frame `[m]`.
    pub position_m: [f64; 2],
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
    /// Time each rotor spent at its speed limits, commanded at or beyond
    /// them `[s]`.
    pub saturated_s: [f64; 4],
    /// What fault detection found.
    pub fdi: FdiSummary,
    /// How well the reference was followed; `null` for a controller without
    /// a reference (the open loop).
    pub tracking: Option<Tracking>,
    /// How the emergency landing logic (section 2) ended.
    pub landing: LandingSummary,
    /// The wind the vehicle met, over the control instants.
    pub wind: WindSummary,
}

/// The wind at the vehicle over a run (all zero without a `[wind]`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct WindSummary {
    /// Mean horizontal wind speed `[m/s]`.
    pub mean_speed_mps: f64,
    /// Largest horizontal wind speed, gusts and turbulence included `[m/s]`.
    pub max_speed_mps: f64,
    /// Largest airspeed |v − w| `[m/s]`.
    pub max_airspeed_mps: f64,
}

/// What the emergency logic achieved.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LandingOutcome {
    /// It landed on its chosen site (touchdown detected, no crash).
    Landed,
    /// It decided on the safe crash.
    SafeCrash,
    /// Neither: no fault, logic off, or still on the way.
    #[default]
    None,
}

/// The emergency landing's result; fields are `null` where they do not
/// apply (no site chosen, no touchdown after the fault, no map).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LandingSummary {
    /// `landed`, `safe_crash` or `none`.
    pub outcome: LandingOutcome,
    /// The chosen site, or the safe crash's target, x `[m]`.
    pub site_x_m: Option<f64>,
    /// Its y `[m]`.
    pub site_y_m: Option<f64>,
    /// The clearance the companion reported there `[m]`.
    pub clearance_m: Option<f64>,
    /// Speed at the first touchdown after the fault `[m/s]`.
    pub touchdown_speed_mps: Option<f64>,
    /// Tilt at that touchdown `[deg]`.
    pub touchdown_tilt_deg: Option<f64>,
    /// Kinetic energy at that touchdown, ½·m·v² `[J]`: what a safe crash
    /// delivers to the ground (190 J from a cut at 12 m, 16 J from 1 m).
    pub touchdown_energy_j: Option<f64>,
    /// Distance from the point of that touchdown to the nearest obstacle
    /// or person of the true map `[m]`.
    pub nearest_obstacle_m: Option<f64>,
}

/// The first (latched) identification, and a second faulty rotor; the
/// fields are `null` (and the flags false) when nothing was detected.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct FdiSummary {
    /// True once a fault was detected.
    pub detected: bool,
    /// The rotor identified, 1 to 4.
    pub rotor: Option<u8>,
    /// Its estimated loss f̂: eq. (27) on the detecting jump, refined over
    /// the next periods (see `quadftc_flight::fdi::FdiConfig`).
    pub loss: Option<f64>,
    /// The loss eq. (27) gave from the detecting jump alone.
    pub loss_at_detection: Option<f64>,
    /// Simulated time of the detection `[s]`.
    pub time_s: Option<f64>,
    /// True once a second faulty rotor was confirmed (the emergency logic
    /// then decides the safe crash).
    pub second_fault: bool,
    /// The second rotor, when the detector named it.
    pub second_rotor: Option<u8>,
    /// Its estimated loss.
    pub second_loss: Option<f64>,
}

/// Position tracking of the true state against the reference, over every
/// record of the run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Tracking {
    /// Root-mean-square distance from the reference position `[m]`.
    pub rms_position_error_m: f64,
    /// Largest distance `[m]`.
    pub max_position_error_m: f64,
    /// Largest tilt of the body z axis from the vertical `[deg]`.
    pub max_tilt_deg: f64,
    /// Distance at the last record `[m]`.
    pub final_position_error_m: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_digest_is_fnv1a_over_the_bits_of_every_column() {
        // FNV-1a of no bytes is its offset basis; a zero byte only multiplies
        // by the prime, and 0.0 is eight zero bytes.
        assert_eq!(telemetry_digest(&[]), 0xcbf2_9ce4_8422_2325);
        let mut zero = TelemetryDigest::new();
        zero.push_value(0.0);
        let mut by_hand = 0xcbf2_9ce4_8422_2325_u64;
        for _ in 0..8 {
            by_hand = by_hand.wrapping_mul(0x0000_0100_0000_01b3);
        }
        assert_eq!(zero.value(), by_hand);
        // The published FNV-1a 64 of the one byte "a".
        let mut a = TelemetryDigest::new();
        a.hash = (a.hash ^ u64::from(b'a')).wrapping_mul(TelemetryDigest::PRIME);
        assert_eq!(a.value(), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn row_values_are_the_columns_values_in_order() {
        let mut scenario = crate::preset("paper-fig6").expect("preset");
        scenario.duration_s = 10.5;
        let output = crate::run(&scenario).expect("valid");
        // A record after the fault and its identification.
        let record = output.records.last().expect("records");
        let mut row = Vec::new();
        push_row_values(record, &mut row);
        let expected: Vec<u64> = COLUMNS.iter().map(|column| (column.value)(record).to_bits()).collect();
        assert_eq!(row.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), expected);
        assert_eq!(row.len(), COLUMNS.len());
    }

    #[test]
    fn the_fast_float_text_is_debug_text() {
        let mut values =
            vec![0.0, -0.0, 1.0, -1.5, 0.1, 1e-4, 9.99e-5, 2e-5, 1e-5, 9.9e-6, -3e-5, 1.7e-17, 1e15, 1.5e15];
        // Ties: exactly halfway between two shortest decimals.
        values.extend([
            244_422_119_807_664.0 + 0.125,
            -(244_422_119_807_664.0 + 0.125),
            0.125,
            1.5625,
            2_251_799_813_685_248.5,
        ]);
        values.extend([1e16, 1.2345e16, 123456.789, f64::MAX, f64::MIN_POSITIVE, 5e-324, f64::NAN, f64::INFINITY]);
        values.push(f64::NEG_INFINITY);
        // And a spread of magnitudes from one seeded stream.
        let mut rng = crate::rng::Rng::new(1, 0);
        values.extend(
            (0..200_000).map(|_| libm::exp(rng.normal(20.0)) * if rng.uniform_open() < 0.5 { -1.0 } else { 1.0 }),
        );
        // Float32 values, as the flight code's estimates and commands are (few
        // fraction bits at thousands of rpm), and halves and quarters.
        values.extend((0..200_000).map(|_| f64::from((libm::exp(rng.normal(6.0)) * rng.normal(1.0)) as f32)));
        values.extend([
            5000.5,
            5000.25,
            10.5,
            0.75,
            f64::from(5000.123_f32),
            f64::from(1e-3_f32),
            f64::from(7.629_394_5e-6_f32),
        ]);
        // Magnitudes in [1e-5, 1e-4), written from zmij's digits with an
        // exponent, as doubles and as float32 values, and their ends.
        values.extend((0..50_000).map(|i| (1e-5 + 9e-5 * rng.uniform_open()) * if i % 2 == 0 { 1.0 } else { -1.0 }));
        values.extend((0..50_000).map(|_| f64::from((1e-5 + 9e-5 * rng.uniform_open()) as f32)));
        values.extend([1e-5, -1e-5, 1e-4_f64.next_down(), 1e-5_f64.next_down(), 1e-5_f64.next_up(), 5e-5, 1.25e-5]);
        // There, numbers of few significant bits tie (1.35898590087890625e-5
        // is halfway between two 17-digit decimals): every k·2^-n of k below
        // 2^12 in the range.
        values.extend(
            (17..=30)
                .flat_map(|n| (1..4096).map(move |k| f64::from(k) * libm::exp2(-f64::from(n))))
                .filter(|v| (1e-5..1e-4).contains(v)),
        );
        // Every 29th float32 of the binades of rotor speeds, [4096, 16384) rpm,
        // where the exact expansion is a few digits longer than the shortest
        // text and ties are possible.
        values.extend((4096.0_f32.to_bits()..16384.0_f32.to_bits()).step_by(29).map(|b| f64::from(f32::from_bits(b))));
        let (mut buffer, mut line) = (zmij::Buffer::new(), [0u8; LINE_BUFFER]);
        let mut ties_rounded_up = 0;
        for value in values {
            let end = put_float(&mut line, 0, &mut buffer, value);
            let debug = format!("{value:?}");
            assert_eq!(core::str::from_utf8(&line[..end]), Ok(debug.as_str()));
            // zmij's own text differs from Debug's outside [1e-5, 1e-4) and
            // below 1e15 only at a tie it rounded down.
            let magnitude = libm::fabs(value);
            if value.is_finite() && !(1e-5..1e-4).contains(&magnitude) && magnitude < 1e15 {
                ties_rounded_up += usize::from(buffer.format_finite(value) != debug);
            }
        }
        std::println!("{ties_rounded_up} ties rounded up from zmij's text");
        assert!(ties_rounded_up > 100, "{ties_rounded_up}");
    }

    #[test]
    fn one_changed_bit_changes_the_digest_and_nan_payloads_do_not() {
        let record = Record::default();
        let base = telemetry_digest(&[record]);
        let mut nudged = record;
        nudged.truth.position_m[2] = f64::from_bits(nudged.truth.position_m[2].to_bits() ^ 1);
        assert_ne!(telemetry_digest(&[nudged]), base);
        let mut other_nan = record;
        other_nan.flight.est_position_m[0] = f64::from_bits(f64::NAN.to_bits() | 1);
        assert_eq!(telemetry_digest(&[other_nan]), base);
        assert_eq!(telemetry_digest(&[record, record]), {
            let mut digest = TelemetryDigest::new();
            digest.push(&record);
            digest.push(&record);
            digest.value()
        });
    }
}
