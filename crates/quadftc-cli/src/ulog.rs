//! One run as a ULog file (`quadftc run --ulog PATH`), PX4's log format, so
//! PlotJuggler, Flight Review and pyulog open it. The topics PX4 users know
//! carry the flight code's estimates in PX4's frames (local NED, body FRD,
//! f32 as PX4 logs them); `_groundtruth` topics carry the truth as PX4's
//! simulation does; `quadftc_fdi` the detector and emergency logic, and
//! `quadftc_telemetry` every CSV column unchanged (f64), under its CSV name.
//!
//! The format (ULog version 1): a 16-byte header (magic, version, start
//! time), a flag-bits message, then messages of `u16 size, u8 type,
//! payload`: `I` information, `F` a topic's format (`name:type field;...`,
//! the first field `uint64_t timestamp [µs]`), `A` subscribing a message id
//! to a topic, and `D` one sample (the id, then the fields packed little
//! endian without padding).

use std::io::Write;

use anyhow::Context;
use quadftc_sim::telemetry::{COLUMNS, Record};
use quadftc_sim::{Scenario, Simulation};

/// The header's magic bytes (`ULog`, then 0x01 0x12 0x35) and the version.
const HEADER: [u8; 8] = [b'U', b'L', b'o', b'g', 0x01, 0x12, 0x35, 1];

/// A field's type in a format message, and how a value is packed.
#[derive(Clone, Copy)]
enum FieldType {
    F32,
    F64,
    U8,
}

impl FieldType {
    fn name(self) -> &'static str {
        match self {
            FieldType::F32 => "float",
            FieldType::F64 => "double",
            FieldType::U8 => "uint8_t",
        }
    }

    fn pack(self, value: f64, out: &mut Vec<u8>) {
        match self {
            FieldType::F32 => out.extend_from_slice(&(value as f32).to_le_bytes()),
            FieldType::F64 => out.extend_from_slice(&value.to_le_bytes()),
            // A code (emergency phase); NaN (no emergency logic) as 255.
            FieldType::U8 => out.push(if value.is_finite() { value as u8 } else { u8::MAX }),
        }
    }
}

/// One field of a topic: its name, type, and how it is read from a record.
struct Field {
    name: String,
    kind: FieldType,
    value: Box<dyn Fn(&Record) -> f64>,
}

fn field(name: &str, kind: FieldType, value: impl Fn(&Record) -> f64 + 'static) -> Field {
    Field { name: name.to_string(), kind, value: Box::new(value) }
}

/// The four `f32` components of PX4's attitude quaternion (body FRD to
/// local NED, Hamilton, scalar first) from our ZYX Euler angles (body FLU
/// to world ENU, `[roll, pitch, yaw]`): roll is the same, pitch changes
/// sign, and the heading is measured from north clockwise.
pub fn px4_quaternion(euler_rad: [f64; 3]) -> [f64; 4] {
    let (roll, pitch, yaw) = (euler_rad[0], -euler_rad[1], std::f64::consts::FRAC_PI_2 - euler_rad[2]);
    let (sr, cr) = (roll / 2.0).sin_cos();
    let (sp, cp) = (pitch / 2.0).sin_cos();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]
}

/// Local NED `[north, east, down]` from world ENU `[east, north, up]`.
fn ned(v: [f64; 3]) -> [f64; 3] {
    [v[1], v[0], -v[2]]
}

/// Body FRD from body FLU.
fn frd(v: [f64; 3]) -> [f64; 3] {
    [v[0], -v[1], -v[2]]
}

/// The topics: name and fields after the timestamp.
fn topics() -> Vec<(&'static str, Vec<Field>)> {
    use FieldType::{F32, F64, U8};
    let quaternion = |euler: fn(&Record) -> [f64; 3]| -> Vec<Field> {
        (0..4).map(|i| field(&format!("q[{i}]"), F32, move |r| px4_quaternion(euler(r))[i])).collect()
    };
    let position = |position: fn(&Record) -> [f64; 3], velocity: fn(&Record) -> [f64; 3]| -> Vec<Field> {
        let mut fields: Vec<Field> =
            ["x", "y", "z"].iter().enumerate().map(|(i, n)| field(n, F32, move |r| ned(position(r))[i])).collect();
        fields.extend(["vx", "vy", "vz"].iter().enumerate().map(|(i, n)| field(n, F32, move |r| ned(velocity(r))[i])));
        fields
    };
    let mut telemetry: Vec<Field> = COLUMNS.iter().map(|c| field(c.name, F64, c.value)).collect();
    telemetry.retain(|f| f.name != "t_s");
    vec![
        ("vehicle_attitude", quaternion(|r| r.flight.est_euler_rad)),
        ("vehicle_attitude_groundtruth", quaternion(|r| r.truth.euler_rad)),
        ("vehicle_local_position", position(|r| r.flight.est_position_m, |r| r.flight.est_velocity_mps)),
        ("vehicle_local_position_groundtruth", position(|r| r.truth.position_m, |r| r.truth.velocity_mps)),
        ("vehicle_local_position_setpoint", {
            ["x", "y", "z"]
                .iter()
                .enumerate()
                .map(|(i, n)| field(n, F32, move |r| ned(r.flight.ref_position_m)[i]))
                .collect()
        }),
        ("vehicle_angular_velocity", {
            (0..3).map(|i| field(&format!("xyz[{i}]"), F32, move |r| frd(r.flight.est_body_rates_radps)[i])).collect()
        }),
        ("vehicle_rates_setpoint", {
            ["roll", "pitch", "yaw"]
                .iter()
                .enumerate()
                .map(|(i, n)| field(n, F32, move |r| frd(r.flight.ref_body_rates_radps)[i]))
                .collect()
        }),
        ("actuator_outputs", {
            // PX4's outputs are PWM; ours are the rotor speed commands [rpm].
            let mut fields: Vec<Field> =
                (0..4).map(|i| field(&format!("output[{i}]"), F32, move |r| r.flight.rotor_cmd_rpm[i])).collect();
            fields.push(field("noutputs", U8, |_| 4.0));
            fields
        }),
        ("quadftc_fdi", {
            let mut fields: Vec<Field> = (0..4)
                .map(|i| field(&format!("loss_estimate[{i}]"), F64, move |r| r.flight.loss_estimate[i]))
                .collect();
            fields.extend((0..4).map(|i| field(&format!("true_loss[{i}]"), F64, move |r| r.rotor_losses[i])));
            fields.push(field("jump_dp_degps", F64, |r| r.flight.fdi_jump_degps[0]));
            fields.push(field("jump_dq_degps", F64, |r| r.flight.fdi_jump_degps[1]));
            fields.push(field("emergency_phase", U8, |r| r.flight.emergency_phase));
            fields.push(field("emergency_reason", U8, |r| r.flight.emergency_reason));
            fields
        }),
        ("quadftc_telemetry", telemetry),
    ]
}

fn message(out: &mut Vec<u8>, kind: u8, payload: &[u8]) {
    // Every payload here is far below 64 KiB (the largest, a telemetry sample, is 560 bytes).
    out.extend_from_slice(&(payload.len() as u16).to_le_bytes());
    out.push(kind);
    out.extend_from_slice(payload);
}

/// An `I` message: `char[len] key` and its text.
fn info(out: &mut Vec<u8>, key: &str, value: &str) {
    let key = format!("char[{}] {key}", value.len());
    let mut payload = vec![key.len() as u8];
    payload.extend_from_slice(key.as_bytes());
    payload.extend_from_slice(value.as_bytes());
    message(out, b'I', &payload);
}

/// A ULog file being written, one sample of every topic per record.
struct Writer<W: Write> {
    out: W,
    topics: Vec<(&'static str, Vec<Field>)>,
    sample: Vec<u8>,
    message: Vec<u8>,
}

impl<W: Write> Writer<W> {
    /// Writes the header, the information, the formats and the subscriptions.
    fn new(mut out: W, description: &str) -> std::io::Result<Self> {
        let topics = topics();
        let mut head = Vec::new();
        head.extend_from_slice(&HEADER);
        head.extend_from_slice(&0u64.to_le_bytes());
        // Flag bits: no compatible or incompatible flags, no appended data.
        message(&mut head, b'B', &[0u8; 40]);
        info(&mut head, "sys_name", "quadftc");
        info(&mut head, "ver_hw", "SITL");
        info(&mut head, "ver_sw", env!("CARGO_PKG_VERSION"));
        info(&mut head, "quadftc_scenario", description);
        for (name, fields) in &topics {
            message(&mut head, b'F', format_of(name, fields).as_bytes());
        }
        for (id, (name, _)) in topics.iter().enumerate() {
            let mut payload = vec![0u8];
            payload.extend_from_slice(&(id as u16).to_le_bytes());
            payload.extend_from_slice(name.as_bytes());
            message(&mut head, b'A', &payload);
        }
        out.write_all(&head)?;
        Ok(Writer { out, topics, sample: Vec::new(), message: Vec::new() })
    }

    /// Writes one sample of every topic.
    fn push(&mut self, record: &Record) -> std::io::Result<()> {
        let timestamp_us = (record.truth.t_s * 1e6).round() as u64;
        for (id, (_, fields)) in self.topics.iter().enumerate() {
            self.sample.clear();
            self.sample.extend_from_slice(&(id as u16).to_le_bytes());
            self.sample.extend_from_slice(&timestamp_us.to_le_bytes());
            for f in fields {
                f.kind.pack((f.value)(record), &mut self.sample);
            }
            self.message.clear();
            message(&mut self.message, b'D', &self.sample);
            self.out.write_all(&self.message)?;
        }
        Ok(())
    }
}

/// A topic's `F` message text: `name:uint64_t timestamp;type field;...`,
/// an array declared once (`float[4] q;`) at its first element.
fn format_of(name: &str, fields: &[Field]) -> String {
    let mut format = format!("{name}:uint64_t timestamp;");
    for f in fields {
        let (base, index) = f.name.split_once('[').map_or((f.name.as_str(), None), |(b, i)| (b, Some(i)));
        match index {
            Some("0]") => {
                let len = fields.iter().filter(|g| g.name.starts_with(&format!("{base}["))).count();
                format.push_str(&format!("{}[{len}] {base};", f.kind.name()));
            }
            Some(_) => {}
            None => format.push_str(&format!("{} {base};", f.kind.name())),
        }
    }
    format
}

/// Runs `scenario` and writes it as a ULog file at `path`, sample by sample
/// (the same run, bit for bit, as the one `--out` writes).
pub fn write(path: &std::path::Path, scenario: &Scenario) -> anyhow::Result<()> {
    let context = || format!("cannot write {}", path.display());
    let file = std::fs::File::create(path).with_context(context)?;
    let mut writer = Writer::new(std::io::BufWriter::new(file), &scenario.description).with_context(context)?;
    Simulation::new(scenario.clone())?.run_to_end(|record| writer.push(record)).with_context(context)?;
    writer.out.flush().with_context(context)?;
    Ok(())
}
