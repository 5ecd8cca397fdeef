//! The u-blox GPS (the Pixhawk 4's GPS module, a NEO-M8N, on GPS1 =
//! USART1): its start-up configuration, the UBX NAV-PVT solutions it then
//! sends, and their conversion to the flight code's GPS measurement in the
//! local world frame (x east, y north, z up) about the first good fix.
//!
//! Framing, checksums and field decoding are the `ublox` crate's (no_std,
//! protocol 23 for the M8 generation, a fixed 256-byte buffer); this module
//! only chooses what to configure and what a usable fix is.

use quadftc_flight::math::Vec3;
use quadftc_flight::measurements::GpsMeasurement;
use ublox::cfg_msg::CfgMsgSinglePortBuilder;
use ublox::cfg_nav5::{CfgNav5Builder, CfgNav5Params, NavDynamicModel};
use ublox::cfg_prt::{CfgPrtUartBuilder, DataBits, InProtoMask, OutProtoMask, Parity, StopBits, UartMode, UartPortId};
use ublox::cfg_rate::{AlignmentToReferenceTime, CfgRateBuilder};
use ublox::nav_pvt::common::NavPvtFlags;
use ublox::nav_pvt::proto23::NavPvt;
use ublox::proto23::{PacketRef, Proto23};
use ublox::{FixedBuffer, GnssFixType, Parser, ParserBuilder, UbxPacket};

/// The bit rate the firmware moves the receiver to: a 100-byte NAV-PVT at
/// 5 Hz needs 5,000 bit/s, and 115200 leaves the line idle 96 % of the
/// time (the receiver starts at 9600 or 38400, by its firmware) `[bit/s]`.
pub const BAUD_RATE: u32 = 115_200;
/// The bit rates a receiver starts at, tried in turn for the port
/// configuration, as PX4's GPS driver does `[bit/s]`.
pub const START_BAUD_RATES: [u32; 2] = [38_400, 9_600];
/// Navigation period: 5 Hz, the simulator's GPS rate `[ms]`.
pub const MEASUREMENT_PERIOD_MS: u16 = 200;
/// A fix whose horizontal accuracy estimate is worse than this is not used
/// (PX4's EKF2_REQ_EPH default is 3 m; 5 m leaves margin for the M8N's
/// estimate under a frame's clutter) `[m]`.
pub const MAX_HORIZONTAL_ACCURACY_M: f32 = 5.0;
/// The UBX classes and ids of the configuration messages, as the
/// acknowledgements name them.
pub const CFG_CLASS: u8 = 0x06;

/// WGS-84 semi-major axis `[m]`.
const WGS84_A_M: f64 = 6_378_137.0;
/// WGS-84 first eccentricity squared, f (2 − f) with f = 1 / 298.257223563.
const WGS84_E2: f64 = 6.694_379_990_14e-3;

/// The four configuration frames the firmware sends at start-up, each
/// acknowledged by the receiver with ACK-ACK.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StartUp {
    /// CFG-PRT: UART1 at [`BAUD_RATE`], 8N1, UBX in and out (NMEA off).
    pub port: [u8; 28],
    /// CFG-RATE: one solution every [`MEASUREMENT_PERIOD_MS`], GPS time.
    pub rate: [u8; 14],
    /// CFG-NAV5: the airborne < 4 g dynamic model (what PX4 sets for a
    /// multicopter: the default "portable" model filters out a vehicle's
    /// accelerations).
    pub navigation: [u8; 44],
    /// CFG-MSG: NAV-PVT on every solution on this port.
    pub pvt_rate: [u8; 11],
}

impl StartUp {
    /// The frames, in the order they are sent.
    pub fn new() -> Self {
        StartUp {
            port: CfgPrtUartBuilder {
                portid: UartPortId::Uart1,
                reserved0: 0,
                tx_ready: 0,
                mode: UartMode::new(DataBits::Eight, Parity::None, StopBits::One),
                baud_rate: BAUD_RATE,
                in_proto_mask: InProtoMask::UBLOX,
                out_proto_mask: OutProtoMask::UBLOX,
                flags: 0,
                reserved5: 0,
            }
            .into_packet_bytes(),
            rate: CfgRateBuilder {
                measure_rate_ms: MEASUREMENT_PERIOD_MS,
                nav_rate: 1,
                time_ref: AlignmentToReferenceTime::Gps,
            }
            .into_packet_bytes(),
            navigation: CfgNav5Builder {
                mask: CfgNav5Params::DYN,
                dyn_model: NavDynamicModel::AirborneWithLess4gAcceleration,
                ..CfgNav5Builder::default()
            }
            .into_packet_bytes(),
            pvt_rate: CfgMsgSinglePortBuilder::set_rate_for::<NavPvt>(1).into_packet_bytes(),
        }
    }

    /// The frames in order: the port first (sent at each of
    /// [`START_BAUD_RATES`], then the UART follows to [`BAUD_RATE`]), then
    /// the rest at the new rate.
    pub fn frames(&self) -> [&[u8]; 4] {
        [&self.port, &self.rate, &self.navigation, &self.pvt_rate]
    }
}

impl Default for StartUp {
    fn default() -> Self {
        StartUp::new()
    }
}

/// One NAV-PVT solution, in the receiver's integers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PvtSolution {
    /// GPS time of week of the solution `[ms]`.
    pub time_of_week_ms: u32,
    /// Latitude `[1e-7 °]`.
    pub latitude_e7_deg: i32,
    /// Longitude `[1e-7 °]`.
    pub longitude_e7_deg: i32,
    /// Height above mean sea level `[mm]`.
    pub height_msl_mm: i32,
    /// Velocity north, east, down `[mm/s]`.
    pub velocity_ned_mmps: [i32; 3],
    /// Horizontal accuracy estimate `[mm]`.
    pub horizontal_accuracy_mm: u32,
    /// Satellites used.
    pub satellites: u8,
    /// A 3-D fix (or 3-D with dead reckoning), flagged gnssFixOK, with a
    /// valid position: what the estimator may fuse.
    pub fix_ok: bool,
}

impl PvtSolution {
    /// Whether the estimator may take this solution: a good 3-D fix within
    /// [`MAX_HORIZONTAL_ACCURACY_M`].
    pub fn usable(&self) -> bool {
        self.fix_ok && (self.horizontal_accuracy_mm as f32) * 1e-3 <= MAX_HORIZONTAL_ACCURACY_M
    }
}

/// What the receiver said.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GpsEvent {
    /// A navigation solution.
    Solution(PvtSolution),
    /// A configuration message (class, id) was accepted.
    Acknowledged(u8, u8),
    /// A configuration message (class, id) was refused.
    Refused(u8, u8),
}

/// Counts of what the parser read, for health and the fuzz test.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReceiverCounts {
    /// Well-formed UBX frames (any message).
    pub frames: u64,
    /// Frames refused: bad checksum, bad length, a payload that does not
    /// decode.
    pub errors: u64,
}

/// The receive side of the GPS link: bytes in, events out.
pub struct GpsReceiver {
    parser: Parser<FixedBuffer<256>, Proto23>,
    counts: ReceiverCounts,
}

impl GpsReceiver {
    /// An empty receiver.
    pub fn new() -> Self {
        GpsReceiver {
            parser: ParserBuilder::new().with_protocol::<Proto23>().with_fixed_buffer::<256>(),
            counts: ReceiverCounts::default(),
        }
    }

    /// Takes the bytes read from the UART (any cut) and hands `on_event`
    /// each message they complete.
    pub fn feed(&mut self, bytes: &[u8], mut on_event: impl FnMut(GpsEvent)) {
        let mut packets = self.parser.consume_ubx(bytes);
        while let Some(result) = packets.next() {
            let Ok(UbxPacket::Proto23(packet)) = result else {
                self.counts.errors += 1;
                continue;
            };
            self.counts.frames += 1;
            match packet {
                PacketRef::NavPvt(pvt) => {
                    let fix_type = pvt.fix_type();
                    let three_d = matches!(fix_type, GnssFixType::Fix3D | GnssFixType::GPSPlusDeadReckoning);
                    let fix_ok =
                        three_d && pvt.flags().contains(NavPvtFlags::GPS_FIX_OK) && !pvt.flags3().invalid_llh();
                    on_event(GpsEvent::Solution(PvtSolution {
                        time_of_week_ms: pvt.itow(),
                        latitude_e7_deg: pvt.latitude_raw(),
                        longitude_e7_deg: pvt.longitude_raw(),
                        height_msl_mm: pvt.height_msl_raw(),
                        velocity_ned_mmps: [pvt.vel_north_raw(), pvt.vel_east_raw(), pvt.vel_down_raw()],
                        horizontal_accuracy_mm: pvt.horizontal_accuracy_raw(),
                        satellites: pvt.num_satellites(),
                        fix_ok,
                    }));
                }
                PacketRef::AckAck(ack) => on_event(GpsEvent::Acknowledged(ack.class(), ack.msg_id())),
                PacketRef::AckNak(nak) => on_event(GpsEvent::Refused(nak.class(), nak.msg_id())),
                _ => {}
            }
        }
    }

    /// What has been read so far.
    pub fn counts(&self) -> ReceiverCounts {
        self.counts
    }
}

impl Default for GpsReceiver {
    fn default() -> Self {
        GpsReceiver::new()
    }
}

/// The local world frame of the flight code: east, north, up `[m]` about a
/// home position, the first usable fix. Latitude and longitude map onto
/// the tangent plane with WGS-84's meridian and prime-vertical radii at
/// home (an equirectangular projection, as PX4's flat-earth fallback:
/// within a few kilometres of home its error is far below the
/// receiver's metre).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalFrame {
    home: PvtSolution,
    /// Metres per radian of latitude (meridian radius) `[m]`.
    north_m_per_rad: f64,
    /// Metres per radian of longitude (prime vertical × cos latitude) `[m]`.
    east_m_per_rad: f64,
}

impl LocalFrame {
    /// The frame whose origin is `home`.
    pub fn at(home: PvtSolution) -> Self {
        let latitude_rad = f64::from(home.latitude_e7_deg) * 1e-7_f64.to_radians();
        let (sin, cos) = (libm::sin(latitude_rad), libm::cos(latitude_rad));
        let w2 = 1.0 - WGS84_E2 * sin * sin;
        let w = libm::sqrt(w2);
        let prime_vertical_m = WGS84_A_M / w;
        let meridian_m = WGS84_A_M * (1.0 - WGS84_E2) / (w2 * w);
        LocalFrame { home, north_m_per_rad: meridian_m, east_m_per_rad: prime_vertical_m * cos }
    }

    /// A solution as the flight code's GPS measurement.
    pub fn measurement(&self, fix: &PvtSolution) -> GpsMeasurement {
        let e7_to_rad = 1e-7_f64.to_radians();
        // The difference in integers first: no rounding before the subtraction.
        let north_m =
            f64::from(fix.latitude_e7_deg.wrapping_sub(self.home.latitude_e7_deg)) * e7_to_rad * self.north_m_per_rad;
        let east_m =
            f64::from(fix.longitude_e7_deg.wrapping_sub(self.home.longitude_e7_deg)) * e7_to_rad * self.east_m_per_rad;
        let up_m = f64::from(fix.height_msl_mm.wrapping_sub(self.home.height_msl_mm)) * 1e-3;
        let [north_mmps, east_mmps, down_mmps] = fix.velocity_ned_mmps.map(|v| v as f32 * 1e-3);
        GpsMeasurement {
            position_world_m: Vec3::new(east_m as f32, north_m as f32, up_m as f32),
            velocity_world_mps: Vec3::new(east_mmps, north_mmps, -down_mmps),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A NAV-PVT frame (protocol 23, 92-byte payload) as a receiver sends it,
    /// with the checksum of the UBX protocol description (8-bit Fletcher
    /// over class, id, length and payload).
    pub(crate) fn nav_pvt_frame(fix: &PvtSolution, fix_type: u8, flags: u8) -> [u8; 100] {
        let mut payload = [0u8; 92];
        payload[0..4].copy_from_slice(&fix.time_of_week_ms.to_le_bytes());
        payload[20] = fix_type;
        payload[21] = flags;
        payload[23] = fix.satellites;
        payload[24..28].copy_from_slice(&fix.longitude_e7_deg.to_le_bytes());
        payload[28..32].copy_from_slice(&fix.latitude_e7_deg.to_le_bytes());
        payload[32..36].copy_from_slice(&(fix.height_msl_mm + 47_000).to_le_bytes());
        payload[36..40].copy_from_slice(&fix.height_msl_mm.to_le_bytes());
        payload[40..44].copy_from_slice(&fix.horizontal_accuracy_mm.to_le_bytes());
        for (i, v) in fix.velocity_ned_mmps.iter().enumerate() {
            payload[48 + 4 * i..52 + 4 * i].copy_from_slice(&v.to_le_bytes());
        }
        frame(0x01, 0x07, &payload)
    }

    /// Any UBX frame of a payload of `N - 8` bytes.
    pub(crate) fn frame<const N: usize>(class: u8, id: u8, payload: &[u8]) -> [u8; N] {
        let mut out = [0u8; N];
        out[..2].copy_from_slice(&[0xB5, 0x62]);
        out[2] = class;
        out[3] = id;
        out[4..6].copy_from_slice(&(payload.len() as u16).to_le_bytes());
        out[6..6 + payload.len()].copy_from_slice(payload);
        let (mut a, mut b) = (0u8, 0u8);
        for &byte in &out[2..6 + payload.len()] {
            a = a.wrapping_add(byte);
            b = b.wrapping_add(a);
        }
        out[N - 2] = a;
        out[N - 1] = b;
        out
    }

    pub(crate) fn zurich() -> PvtSolution {
        PvtSolution {
            time_of_week_ms: 345_600_000,
            latitude_e7_deg: 473_769_000,
            longitude_e7_deg: 85_417_000,
            height_msl_mm: 408_000,
            velocity_ned_mmps: [1200, -300, 250],
            horizontal_accuracy_mm: 1500,
            satellites: 14,
            fix_ok: true,
        }
    }

    fn events(bytes: &[u8]) -> std::vec::Vec<GpsEvent> {
        let mut receiver = GpsReceiver::new();
        let mut out = std::vec::Vec::new();
        receiver.feed(bytes, |event| out.push(event));
        out
    }

    #[test]
    fn a_nav_pvt_frame_decodes_to_its_fields() {
        let fix = zurich();
        assert_eq!(events(&nav_pvt_frame(&fix, 3, 0x01)), [GpsEvent::Solution(fix)]);
        // A 2-D fix, or a 3-D fix without gnssFixOK, is decoded but not usable.
        for (fix_type, flags) in [(2, 0x01), (3, 0x00), (0, 0x00)] {
            let [GpsEvent::Solution(s)] = events(&nav_pvt_frame(&fix, fix_type, flags))[..] else { panic!() };
            assert!(!s.fix_ok && !s.usable());
        }
        let vague = PvtSolution { horizontal_accuracy_mm: 8000, ..fix };
        let [GpsEvent::Solution(s)] = events(&nav_pvt_frame(&vague, 3, 0x01))[..] else { panic!() };
        assert!(s.fix_ok && !s.usable(), "8 m is beyond the accuracy limit");
    }

    #[test]
    fn frames_cut_anywhere_and_noise_between_them_decode_the_same() {
        let fix = zurich();
        let one = nav_pvt_frame(&fix, 3, 0x01);
        let mut stream = std::vec::Vec::new();
        stream.extend_from_slice(b"$GPGGA,noise*00\r\n");
        stream.extend_from_slice(&one);
        stream.extend_from_slice(&[0xB5, 0x00, 0x62]);
        stream.extend_from_slice(&frame::<10>(0x05, 0x01, &[0x06, 0x24]));
        stream.extend_from_slice(&one);
        for chunk in [1, 3, 7, 64, stream.len()] {
            let mut receiver = GpsReceiver::new();
            let mut out = std::vec::Vec::new();
            for piece in stream.chunks(chunk) {
                receiver.feed(piece, |event| out.push(event));
            }
            assert_eq!(
                out,
                [GpsEvent::Solution(fix), GpsEvent::Acknowledged(0x06, 0x24), GpsEvent::Solution(fix)],
                "chunks of {chunk}"
            );
        }
    }

    #[test]
    fn a_corrupted_checksum_is_an_error_not_a_fix() {
        let mut bad = nav_pvt_frame(&zurich(), 3, 0x01);
        bad[40] ^= 0x10;
        let mut receiver = GpsReceiver::new();
        let mut fixes = 0;
        receiver.feed(&bad, |_| fixes += 1);
        assert_eq!(fixes, 0);
        assert_eq!(receiver.counts().errors, 1);
    }

    #[test]
    fn the_start_up_frames_are_what_the_protocol_description_specifies() {
        let start = StartUp::new();
        // Sync, class 0x06, id, little-endian payload length.
        for (frame, id, len) in [
            (&start.port[..], 0x00, 20),
            (&start.rate, 0x08, 6),
            (&start.navigation, 0x24, 36),
            (&start.pvt_rate, 0x01, 3),
        ] {
            assert_eq!(frame[..4], [0xB5, 0x62, CFG_CLASS, id]);
            assert_eq!(u16::from_le_bytes([frame[4], frame[5]]), len);
            assert_eq!(frame.len(), usize::from(len) + 8);
        }
        // CFG-PRT: port 1, mode 0x8C0 (8 bits, no parity, 1 stop bit), 115200, UBX only.
        assert_eq!(start.port[6], 1);
        assert_eq!(u32::from_le_bytes(start.port[10..14].try_into().unwrap()), 0x8C0);
        assert_eq!(u32::from_le_bytes(start.port[14..18].try_into().unwrap()), 115_200);
        assert_eq!(start.port[18..22], [1, 0, 1, 0]);
        // CFG-RATE: 200 ms, one measurement per solution, GPS time.
        assert_eq!(start.rate[6..12], [200, 0, 1, 0, 1, 0]);
        // CFG-NAV5: apply the dynamic model only; airborne < 4 g is model 8.
        assert_eq!(start.navigation[6..9], [1, 0, 8]);
        // CFG-MSG: NAV-PVT (0x01 0x07) once per solution.
        assert_eq!(start.pvt_rate[6..9], [0x01, 0x07, 1]);
        // Each frame's checksum is what a receiver checks: our own framing agrees.
        assert_eq!(start.rate, frame::<14>(0x06, 0x08, &start.rate[6..12]));
        assert_eq!(start.navigation, frame::<44>(0x06, 0x24, &start.navigation[6..42]));
    }

    #[test]
    fn fixes_map_into_the_local_east_north_up_frame() {
        let home = zurich();
        let frame = LocalFrame::at(home);
        let at_home = frame.measurement(&home);
        assert_eq!(at_home.position_world_m, Vec3::zeros());
        // NED velocity (1.2, −0.3, 0.25) m/s is ENU (−0.3, 1.2, −0.25).
        assert_eq!(at_home.velocity_world_mps, Vec3::new(-0.3, 1.2, -0.25));
        // At 47.3769° N, WGS-84 gives 111,178.2 m per degree of latitude
        // (meridian radius) and 75,519.5 m per degree of longitude (prime
        // vertical × cos latitude): 1e-4° is 11.1178 m north, 7.5520 m east.
        let moved = PvtSolution {
            latitude_e7_deg: home.latitude_e7_deg + 1000,
            longitude_e7_deg: home.longitude_e7_deg + 1000,
            height_msl_mm: home.height_msl_mm + 2500,
            ..home
        };
        let p = frame.measurement(&moved).position_world_m;
        assert!((p.y - 11.1178).abs() < 1e-3, "north {p:?}");
        assert!((p.x - 7.5520).abs() < 1e-3, "east {p:?}");
        assert_eq!(p.z, 2.5);
    }
}

#[cfg(test)]
mod fuzz {
    extern crate std;
    use std::vec::Vec;

    use super::tests::{frame, nav_pvt_frame, zurich};
    use super::*;

    /// Frames per run: random bytes and valid frames with bytes changed,
    /// cut or repeated. `QUADFTC_FUZZ_FRAMES` raises it (10^6 for the
    /// figure in the firmware's README).
    fn frames() -> u64 {
        std::env::var("QUADFTC_FUZZ_FRAMES").ok().and_then(|n| n.parse().ok()).unwrap_or(20_000)
    }

    #[test]
    fn the_gps_parser_survives_random_and_mutated_frames() {
        // The simulator's seeded generator: the same stream on every run.
        let mut rng = quadftc_sim::rng::Rng::new(0x2545_f491_4f6c_dd1d, 0);
        let start = StartUp::new();
        let mut valid: Vec<Vec<u8>> = start.frames().iter().map(|f| f.to_vec()).collect();
        valid.push(nav_pvt_frame(&zurich(), 3, 0x01).to_vec());
        valid.push(frame::<10>(0x05, 0x01, &[0x06, 0x08]).to_vec());
        valid.push(frame::<10>(0x05, 0x00, &[0x06, 0x24]).to_vec());
        // A header claiming the largest payload the protocol allows.
        valid.push(vec![0xB5, 0x62, 0x01, 0x07, 0xFF, 0xFF, 0, 0]);
        let mut receiver = GpsReceiver::new();
        let (mut solutions, mut acks) = (0u64, 0u64);
        for _ in 0..frames() {
            let mut bytes: Vec<u8> = match rng.next_u64() % 3 {
                0 => (0..rng.next_u64() % 300).map(|_| rng.next_u64() as u8).collect(),
                _ => valid[(rng.next_u64() % valid.len() as u64) as usize].clone(),
            };
            for _ in 0..rng.next_u64() % 4 {
                if !bytes.is_empty() {
                    let at = (rng.next_u64() % bytes.len() as u64) as usize;
                    bytes[at] = rng.next_u64() as u8;
                }
            }
            if rng.next_u64().is_multiple_of(8) {
                bytes.truncate((rng.next_u64() % (bytes.len() as u64 + 1)) as usize);
            }
            // The UART hands over whatever the DMA has: feed in random cuts.
            let mut rest = &bytes[..];
            while !rest.is_empty() {
                let take = 1 + (rng.next_u64() % rest.len() as u64) as usize;
                receiver.feed(&rest[..take], |event| match event {
                    GpsEvent::Solution(_) => solutions += 1,
                    GpsEvent::Acknowledged(..) | GpsEvent::Refused(..) => acks += 1,
                });
                rest = &rest[take..];
            }
        }
        let counts = receiver.counts();
        // Two thirds of the inputs start from a valid frame, a quarter of
        // those unchanged and seven eighths of them whole: about one in
        // seven inputs is a valid frame, and most of them must be read.
        assert!(counts.frames > frames() / 10, "{counts:?}");
        assert!(solutions > 0 && acks > 0, "solutions {solutions}, acknowledgements {acks}");
        std::println!(
            "{} inputs: {} UBX frames read ({solutions} NAV-PVT, {acks} ACK), {} refused",
            frames(),
            counts.frames,
            counts.errors
        );
    }
}
