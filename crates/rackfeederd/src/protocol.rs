//! The UDP wire protocol, version 1 (docs/protocol.md): fixed-size,
//! little-endian frames with magic, version, kind, sequence number,
//! timestamp, acknowledgement and a CRC-32 (IEEE) over everything before it.
//!
//! Encoding and decoding work on stack arrays and allocate nothing.

/// `b"RFDP"` read as a little-endian u32.
pub const MAGIC: u32 = u32::from_le_bytes(*b"RFDP");
/// Protocol version.
pub const VERSION: u16 = 1;
/// Frame kind: sensor frame (plant → daemon).
pub const KIND_SENSOR: u16 = 1;
/// Frame kind: command frame (daemon → plant).
pub const KIND_COMMAND: u16 = 2;
/// Size of a sensor frame in bytes.
pub const SENSOR_FRAME_LEN: usize = 88;
/// Size of a command frame in bytes.
pub const COMMAND_FRAME_LEN: usize = 64;
/// Sensor-frame flag bit: the sender has (re)started its sequence and has
/// not applied a command yet (set with `ack = 0`); the receiver takes the
/// frame's `seq` as the new start of the sequence.
pub const FRAME_RESTART: u32 = 1;

/// Why a received datagram was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// Wrong length.
    Length,
    /// Wrong magic.
    Magic,
    /// Unsupported version.
    Version,
    /// Wrong kind for this direction.
    Kind,
    /// CRC mismatch.
    Crc,
}

/// A sensor frame: the six measured channels of `StateMeasurement`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorFrame {
    /// Strictly increasing per sender (starts at 1).
    pub seq: u64,
    /// Sender's time stamp \[ns\] (the peer's plant time).
    pub timestamp_ns: u64,
    /// Sequence number of the last command frame applied (0 = none yet).
    pub ack: u64,
    /// \[y_S, v_1, ẏ_S, v̇_1, x_K, ẋ_K\], SI units.
    pub values: [f64; 6],
    /// Sender status bits: [`FRAME_RESTART`]; the others reserved (0).
    pub flags: u32,
}

/// A command frame: the two velocity commands.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CommandFrame {
    /// Strictly increasing (starts at 1).
    pub seq: u64,
    /// Daemon's CLOCK_MONOTONIC time stamp \[ns\].
    pub timestamp_ns: u64,
    /// Sequence number of the sensor frame the command was computed from (0 = none).
    pub ack: u64,
    /// Carriage velocity command \[m/s\].
    pub v_S: f64,
    /// Cage velocity command \[m/s\].
    pub v_K: f64,
    /// Daemon state (0 idle, 1 running, 2 stopping, 3 faulted, 4 done).
    pub state: u32,
    /// Fault flags of the cycle (see `engine::flags`).
    pub flags: u32,
}

fn put_u16(b: &mut [u8], at: usize, v: u16) {
    b[at..at + 2].copy_from_slice(&v.to_le_bytes());
}
fn put_u32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}
fn put_u64(b: &mut [u8], at: usize, v: u64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}
fn put_f64(b: &mut [u8], at: usize, v: f64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}
fn get_u16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}
fn get_u32(b: &[u8], at: usize) -> u32 {
    let mut a = [0u8; 4];
    a.copy_from_slice(&b[at..at + 4]);
    u32::from_le_bytes(a)
}
fn get_u64(b: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}
fn get_f64(b: &[u8], at: usize) -> f64 {
    f64::from_bits(get_u64(b, at))
}

fn header(b: &mut [u8], kind: u16, seq: u64, ts: u64, ack: u64) {
    put_u32(b, 0, MAGIC);
    put_u16(b, 4, VERSION);
    put_u16(b, 6, kind);
    put_u64(b, 8, seq);
    put_u64(b, 16, ts);
    put_u64(b, 24, ack);
}

fn check(b: &[u8], len: usize, kind: u16) -> Result<(), FrameError> {
    if b.len() != len {
        return Err(FrameError::Length);
    }
    if get_u32(b, 0) != MAGIC {
        return Err(FrameError::Magic);
    }
    if get_u16(b, 4) != VERSION {
        return Err(FrameError::Version);
    }
    if get_u16(b, 6) != kind {
        return Err(FrameError::Kind);
    }
    let crc = crc32fast::hash(&b[..len - 4]);
    if get_u32(b, len - 4) != crc {
        return Err(FrameError::Crc);
    }
    Ok(())
}

impl SensorFrame {
    /// Little-endian bytes with the CRC.
    pub fn encode(&self) -> [u8; SENSOR_FRAME_LEN] {
        let mut b = [0u8; SENSOR_FRAME_LEN];
        header(&mut b, KIND_SENSOR, self.seq, self.timestamp_ns, self.ack);
        for (i, v) in self.values.iter().enumerate() {
            put_f64(&mut b, 32 + 8 * i, *v);
        }
        put_u32(&mut b, 80, self.flags);
        let crc = crc32fast::hash(&b[..84]);
        put_u32(&mut b, 84, crc);
        b
    }

    /// Checks length, magic, version, kind and CRC, then decodes (the
    /// values may still be non-finite: that is the receiver's check).
    pub fn decode(b: &[u8]) -> Result<Self, FrameError> {
        check(b, SENSOR_FRAME_LEN, KIND_SENSOR)?;
        let mut values = [0.0; 6];
        for (i, v) in values.iter_mut().enumerate() {
            *v = get_f64(b, 32 + 8 * i);
        }
        Ok(SensorFrame {
            seq: get_u64(b, 8),
            timestamp_ns: get_u64(b, 16),
            ack: get_u64(b, 24),
            values,
            flags: get_u32(b, 80),
        })
    }
}

impl CommandFrame {
    /// Little-endian bytes with the CRC.
    pub fn encode(&self) -> [u8; COMMAND_FRAME_LEN] {
        let mut b = [0u8; COMMAND_FRAME_LEN];
        header(&mut b, KIND_COMMAND, self.seq, self.timestamp_ns, self.ack);
        put_f64(&mut b, 32, self.v_S);
        put_f64(&mut b, 40, self.v_K);
        put_u32(&mut b, 48, self.state);
        put_u32(&mut b, 52, self.flags);
        // 56..60 reserved (zero).
        let crc = crc32fast::hash(&b[..60]);
        put_u32(&mut b, 60, crc);
        b
    }

    /// Checks length, magic, version, kind and CRC, then decodes.
    pub fn decode(b: &[u8]) -> Result<Self, FrameError> {
        check(b, COMMAND_FRAME_LEN, KIND_COMMAND)?;
        Ok(CommandFrame {
            seq: get_u64(b, 8),
            timestamp_ns: get_u64(b, 16),
            ack: get_u64(b, 24),
            v_S: get_f64(b, 32),
            v_K: get_f64(b, 40),
            state: get_u32(b, 48),
            flags: get_u32(b, 52),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_rejections() {
        let f = SensorFrame {
            seq: 7,
            timestamp_ns: 123,
            ack: 6,
            values: [1.0, -2.0, 3.5, 0.0, 0.45, f64::MIN_POSITIVE],
            flags: 0,
        };
        let b = f.encode();
        assert_eq!(SensorFrame::decode(&b), Ok(f));
        let mut bad = b;
        bad[40] ^= 1;
        assert_eq!(SensorFrame::decode(&bad), Err(FrameError::Crc));
        let mut bad = b;
        bad[4] = 2;
        assert_eq!(SensorFrame::decode(&bad), Err(FrameError::Version));
        assert_eq!(SensorFrame::decode(&b[..80]), Err(FrameError::Length));
        let c = CommandFrame {
            seq: 1,
            timestamp_ns: 2,
            ack: 3,
            v_S: 0.5,
            v_K: -0.25,
            state: 1,
            flags: 4,
        };
        assert_eq!(CommandFrame::decode(&c.encode()), Ok(c));
        assert_eq!(SensorFrame::decode(&c.encode()), Err(FrameError::Length));
    }
}
