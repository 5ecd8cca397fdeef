//! MAVLink 2 framing of the three messages the firmware sends on its
//! telemetry port: HEARTBEAT (#0), ATTITUDE (#30) and STATUSTEXT (#253).
//!
//! Hand-rolled rather than generated: three messages do not need a code
//! generator, and each is checked against the common.xml definition it
//! comes from (the CRC_EXTRA byte is recomputed from the field list in the
//! tests, and the checksum from the CRC's published check value).

/// The MAVLink 2 start-of-frame marker.
pub const STX_V2: u8 = 0xFD;

/// Header bytes before the payload: STX, length, incompatibility and
/// compatibility flags, sequence, system id, component id, 3-byte message id.
pub const HEADER_LEN: usize = 10;

/// Largest MAVLink 2 frame without a signature: header, 255 payload bytes, checksum.
pub const MAX_FRAME_LEN: usize = HEADER_LEN + 255 + 2;

/// MAV_TYPE_QUADROTOR.
pub const MAV_TYPE_QUADROTOR: u8 = 2;
/// MAV_AUTOPILOT_GENERIC: not PX4 or ArduPilot, so ground stations use no
/// autopilot-specific mode names.
pub const MAV_AUTOPILOT_GENERIC: u8 = 0;
/// MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV_MODE_FLAG_SAFETY_ARMED.
pub const BASE_MODE_ARMED: u8 = 0x01 | 0x80;
/// MAV_STATE_ACTIVE.
pub const MAV_STATE_ACTIVE: u8 = 4;
/// MAV_STATE_CRITICAL: flying with a fault.
pub const MAV_STATE_CRITICAL: u8 = 5;
/// MAV_SEVERITY_CRITICAL, for the fault report.
pub const MAV_SEVERITY_CRITICAL: u8 = 2;
/// The MAVLink version HEARTBEAT carries (3 for MAVLink 2 capable systems).
pub const MAVLINK_VERSION: u8 = 3;

/// Length of STATUSTEXT's `text` field.
pub const STATUSTEXT_LEN: usize = 50;

/// One message definition: its id, its CRC_EXTRA and its full payload length.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MessageSpec {
    /// Message id.
    pub id: u32,
    /// The seed byte appended to the checksum, from the message's definition.
    pub crc_extra: u8,
    /// Payload length before MAVLink 2 trims trailing zeros `[bytes]`.
    pub payload_len: usize,
}

/// HEARTBEAT.
pub const HEARTBEAT: MessageSpec = MessageSpec { id: 0, crc_extra: 50, payload_len: 9 };
/// ATTITUDE.
pub const ATTITUDE: MessageSpec = MessageSpec { id: 30, crc_extra: 39, payload_len: 28 };
/// STATUSTEXT, with its MAVLink 2 extension fields `id` and `chunk_seq`.
pub const STATUSTEXT: MessageSpec = MessageSpec { id: 253, crc_extra: 83, payload_len: 54 };

/// CRC-16/MCRF4XX (the X.25 CRC MAVLink uses): adds one byte.
pub const fn crc_accumulate(crc: u16, byte: u8) -> u16 {
    let mut tmp = byte ^ (crc as u8);
    tmp ^= tmp << 4;
    (crc >> 8) ^ ((tmp as u16) << 8) ^ ((tmp as u16) << 3) ^ ((tmp as u16) >> 4)
}

/// CRC-16/MCRF4XX of `bytes`, from its initial value 0xFFFF.
pub fn crc16(bytes: &[u8]) -> u16 {
    bytes.iter().fold(0xFFFF, |crc, &b| crc_accumulate(crc, b))
}

/// Who is talking and how many frames it has sent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sender {
    /// MAVLink system id.
    pub system_id: u8,
    /// MAVLink component id (1: the autopilot).
    pub component_id: u8,
    /// Sequence number of the next frame; wraps at 256.
    pub sequence: u8,
}

impl Sender {
    /// A sender for this system, component 1 (MAV_COMP_ID_AUTOPILOT1).
    pub const fn new(system_id: u8) -> Self {
        Sender { system_id, component_id: 1, sequence: 0 }
    }

    /// Frames `payload` (at most the spec's length; shorter is zero-filled)
    /// into `out` and returns the frame's length.
    pub fn frame(&mut self, spec: MessageSpec, payload: &[u8], out: &mut [u8; MAX_FRAME_LEN]) -> usize {
        let mut full = [0u8; 255];
        let used = payload.len().min(spec.payload_len);
        full[..used].copy_from_slice(&payload[..used]);
        // MAVLink 2 drops trailing zero bytes of the payload, keeping at least one.
        let mut len = spec.payload_len;
        while len > 1 && full[len - 1] == 0 {
            len -= 1;
        }
        let id = spec.id.to_le_bytes();
        let header = [STX_V2, len as u8, 0, 0, self.sequence, self.system_id, self.component_id, id[0], id[1], id[2]];
        out[..HEADER_LEN].copy_from_slice(&header);
        out[HEADER_LEN..HEADER_LEN + len].copy_from_slice(&full[..len]);
        let crc = crc_accumulate(crc16(&out[1..HEADER_LEN + len]), spec.crc_extra);
        out[HEADER_LEN + len..HEADER_LEN + len + 2].copy_from_slice(&crc.to_le_bytes());
        self.sequence = self.sequence.wrapping_add(1);
        HEADER_LEN + len + 2
    }
}

/// HEARTBEAT's payload in wire order: custom_mode, type, autopilot,
/// base_mode, system_status, mavlink_version.
pub fn heartbeat_payload(system_status: u8) -> [u8; 9] {
    let mut p = [0u8; 9];
    p[4] = MAV_TYPE_QUADROTOR;
    p[5] = MAV_AUTOPILOT_GENERIC;
    p[6] = BASE_MODE_ARMED;
    p[7] = system_status;
    p[8] = MAVLINK_VERSION;
    p
}

/// ATTITUDE's fields, in MAVLink's frame (NED: roll right, pitch up, yaw
/// clockwise from north).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Attitude {
    /// Time since boot `[ms]`.
    pub time_boot_ms: u32,
    /// Roll `[rad]`.
    pub roll_rad: f32,
    /// Pitch `[rad]`.
    pub pitch_rad: f32,
    /// Yaw `[rad]`.
    pub yaw_rad: f32,
    /// Roll rate `[rad/s]`.
    pub roll_rate_radps: f32,
    /// Pitch rate `[rad/s]`.
    pub pitch_rate_radps: f32,
    /// Yaw rate `[rad/s]`.
    pub yaw_rate_radps: f32,
}

/// ATTITUDE's payload in wire order (all fields four bytes, as declared).
pub fn attitude_payload(a: &Attitude) -> [u8; 28] {
    let mut p = [0u8; 28];
    p[0..4].copy_from_slice(&a.time_boot_ms.to_le_bytes());
    let fields = [a.roll_rad, a.pitch_rad, a.yaw_rad, a.roll_rate_radps, a.pitch_rate_radps, a.yaw_rate_radps];
    for (i, value) in fields.iter().enumerate() {
        p[4 + 4 * i..8 + 4 * i].copy_from_slice(&value.to_le_bytes());
    }
    p
}

/// STATUSTEXT's payload: severity, the text (cut at 50 bytes, zero-padded),
/// then id 0 and chunk_seq 0 (a single-chunk message).
pub fn statustext_payload(severity: u8, text: &str) -> [u8; 54] {
    let mut p = [0u8; 54];
    p[0] = severity;
    let bytes = text.as_bytes();
    let n = bytes.len().min(STATUSTEXT_LEN);
    p[1..1 + n].copy_from_slice(&bytes[..n]);
    p
}

/// A fixed-capacity text buffer for composing a STATUSTEXT without allocating.
#[derive(Clone, Copy, Debug)]
pub struct TextBuffer {
    bytes: [u8; STATUSTEXT_LEN],
    len: usize,
}

impl TextBuffer {
    /// An empty buffer.
    pub const fn new() -> Self {
        TextBuffer { bytes: [0; STATUSTEXT_LEN], len: 0 }
    }

    /// The text written so far (cut at 50 bytes, on a character boundary).
    pub fn as_str(&self) -> &str {
        // Only whole characters are ever copied in, so this cannot fail.
        core::str::from_utf8(&self.bytes[..self.len]).unwrap_or("")
    }
}

impl Default for TextBuffer {
    fn default() -> Self {
        Self::new()
    }
}

impl core::fmt::Write for TextBuffer {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for c in s.chars() {
            let mut utf8 = [0u8; 4];
            let encoded = c.encode_utf8(&mut utf8).as_bytes();
            if self.len + encoded.len() > STATUSTEXT_LEN {
                break;
            }
            self.bytes[self.len..self.len + encoded.len()].copy_from_slice(encoded);
            self.len += encoded.len();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::fmt::Write;

    /// CRC_EXTRA as MAVLink's generator computes it: the CRC of the
    /// message name and of each non-extension field's type and name in
    /// wire order, each followed by a space, an array's length after its
    /// name; the two bytes of the CRC folded into one.
    fn crc_extra(name: &str, fields: &[(&str, &str, u8)]) -> u8 {
        let with_space = |crc: u16, s: &str| s.bytes().chain([b' ']).fold(crc, crc_accumulate);
        let mut crc = with_space(0xFFFF, name);
        for &(ty, field, array_len) in fields {
            crc = with_space(with_space(crc, ty), field);
            if array_len > 0 {
                crc = crc_accumulate(crc, array_len);
            }
        }
        ((crc & 0xFF) ^ (crc >> 8)) as u8
    }

    #[test]
    fn the_checksum_is_crc16_mcrf4xx() {
        // The catalogue check value of CRC-16/MCRF4XX.
        assert_eq!(crc16(b"123456789"), 0x6F91);
    }

    #[test]
    fn crc_extras_follow_from_the_definitions_in_common_xml() {
        let heartbeat = [
            ("uint32_t", "custom_mode", 0),
            ("uint8_t", "type", 0),
            ("uint8_t", "autopilot", 0),
            ("uint8_t", "base_mode", 0),
            ("uint8_t", "system_status", 0),
            ("uint8_t", "mavlink_version", 0),
        ];
        assert_eq!(crc_extra("HEARTBEAT", &heartbeat), HEARTBEAT.crc_extra);
        let attitude = [
            ("uint32_t", "time_boot_ms", 0),
            ("float", "roll", 0),
            ("float", "pitch", 0),
            ("float", "yaw", 0),
            ("float", "rollspeed", 0),
            ("float", "pitchspeed", 0),
            ("float", "yawspeed", 0),
        ];
        assert_eq!(crc_extra("ATTITUDE", &attitude), ATTITUDE.crc_extra);
        let statustext = [("uint8_t", "severity", 0), ("char", "text", 50)];
        assert_eq!(crc_extra("STATUSTEXT", &statustext), STATUSTEXT.crc_extra);
    }

    #[test]
    fn a_heartbeat_frame_has_the_mavlink2_layout() {
        let mut sender = Sender::new(1);
        let mut out = [0u8; MAX_FRAME_LEN];
        let n = sender.frame(HEARTBEAT, &heartbeat_payload(MAV_STATE_ACTIVE), &mut out);
        assert_eq!(n, HEADER_LEN + 9 + 2);
        assert_eq!(&out[..HEADER_LEN], &[0xFD, 9, 0, 0, 0, 1, 1, 0, 0, 0]);
        assert_eq!(&out[HEADER_LEN..HEADER_LEN + 9], &[0, 0, 0, 0, 2, 0, 0x81, 4, 3]);
        let crc = crc_accumulate(crc16(&out[1..HEADER_LEN + 9]), 50);
        assert_eq!(&out[HEADER_LEN + 9..n], &crc.to_le_bytes());
        // The sequence counts frames.
        sender.frame(HEARTBEAT, &heartbeat_payload(MAV_STATE_ACTIVE), &mut out);
        assert_eq!(out[4], 1);
    }

    #[test]
    fn trailing_zeros_are_trimmed_but_one_byte_stays() {
        let mut sender = Sender::new(1);
        let mut out = [0u8; MAX_FRAME_LEN];
        let n = sender.frame(STATUSTEXT, &statustext_payload(MAV_SEVERITY_CRITICAL, "rotor 2"), &mut out);
        assert_eq!(out[1], 8, "severity and seven characters; the zero padding and extensions are trimmed");
        assert_eq!(&out[HEADER_LEN..HEADER_LEN + 8], b"\x02rotor 2");
        assert_eq!(n, HEADER_LEN + 8 + 2);
        let n = sender.frame(ATTITUDE, &attitude_payload(&Attitude::default()), &mut out);
        assert_eq!((out[1], n), (1, HEADER_LEN + 1 + 2));
    }

    #[test]
    fn attitude_fields_are_little_endian_in_declaration_order() {
        let a = Attitude { time_boot_ms: 0x0102_0304, roll_rad: 1.0, yaw_rate_radps: -2.0, ..Attitude::default() };
        let p = attitude_payload(&a);
        assert_eq!(&p[0..4], &[4, 3, 2, 1]);
        assert_eq!(&p[4..8], &1.0f32.to_le_bytes());
        assert_eq!(&p[24..28], &(-2.0f32).to_le_bytes());
    }

    #[test]
    fn status_text_is_cut_at_fifty_bytes_on_a_character_boundary() {
        let mut text = TextBuffer::new();
        write!(text, "{}", "é".repeat(30)).unwrap();
        assert_eq!(text.as_str().len(), 50);
        assert_eq!(text.as_str().chars().count(), 25);
        let p = statustext_payload(MAV_SEVERITY_CRITICAL, &"x".repeat(60));
        assert_eq!(&p[1..51], "x".repeat(50).as_bytes());
        assert_eq!(&p[51..], &[0, 0, 0]);
    }
}
