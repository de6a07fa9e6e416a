//! The `udp` backend: sensor frames in, command frames out (docs/protocol.md).
//!
//! The socket is non-blocking. Each cycle drains what has arrived (at most
//! [`MAX_DATAGRAMS_PER_CYCLE`]), rejects and counts bad frames, keeps the
//! newest valid one, and sends one command frame. No allocation, no lock.
//!
//! A peer that restarts (its sequence starting again at 1) or a frame with a
//! sequence number far ahead (up to 2^64 − 1) would lock every later frame
//! out as out of sequence; two rules take the peer's sequence afresh,
//! counted and flagged: a frame with [`FRAME_RESTART`] and `ack = 0` (a
//! restarted peer announcing itself), and, for a peer that does not flag its
//! restart, [`RESYNC_AFTER_CYCLES`] cycles in a row in which every
//! well-formed frame was out of sequence.

use crate::cycle::{flags, input_from_values, Reading};
use crate::protocol::{CommandFrame, FrameError, SensorFrame, FRAME_RESTART};
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};

/// Bound on the datagrams read per cycle.
pub const MAX_DATAGRAMS_PER_CYCLE: usize = 64;

/// Cycles in a row with frames that were all out of sequence after which
/// the newest of them starts the peer's sequence afresh (fewer than the
/// default `safety.max_bad_cycles`, so a run survives a resync).
pub const RESYNC_AFTER_CYCLES: u32 = 3;

/// Frame counters of the UDP backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct UdpCounters {
    /// Valid frames received (used or superseded in a burst).
    pub rx_ok: u64,
    /// Cycles without a valid frame.
    pub missing: u64,
    /// Frames rejected as late (acknowledgement too old).
    pub late: u64,
    pub bad_crc: u64,
    /// Bad magic, version, kind or length.
    pub bad_format: u64,
    /// Replayed or out-of-order sequence numbers.
    pub out_of_sequence: u64,
    /// Peer restarts announced by [`FRAME_RESTART`] (sequence taken afresh).
    pub restarts: u64,
    /// Sequences taken afresh after [`RESYNC_AFTER_CYCLES`] cycles of
    /// frames that were all out of sequence.
    pub resyncs: u64,
    /// Datagrams from a sender other than the peer.
    pub foreign: u64,
    /// Valid frames superseded by a newer one in the same cycle.
    pub superseded: u64,
    /// Command frames sent.
    pub tx: u64,
    /// Send errors.
    pub tx_errors: u64,
}

/// The UDP backend.
pub struct UdpBackend {
    sock: UdpSocket,
    peer: SocketAddr,
    l: f64,
    max_age: u64,
    full_state: bool,
    last_seq: u64,
    used_seq: u64,
    cmd_seq: u64,
    /// Cycles in a row whose well-formed frames were all out of sequence.
    stale_cycles: u32,
    counters: UdpCounters,
}

impl UdpBackend {
    /// Binds `bind` (non-blocking); commands go to `peer`. With `full_state`
    /// (observer "state") the frames' six values are the controller's input;
    /// otherwise only y_S, x_K and the gauge (the v_1 field) are used.
    pub fn new(
        bind: SocketAddr,
        peer: SocketAddr,
        l: f64,
        max_age: u64,
        full_state: bool,
    ) -> std::io::Result<Self> {
        let sock = UdpSocket::bind(bind)?;
        sock.set_nonblocking(true)?;
        Ok(UdpBackend {
            sock,
            peer,
            l,
            max_age,
            full_state,
            last_seq: 0,
            used_seq: 0,
            cmd_seq: 0,
            stale_cycles: 0,
            counters: UdpCounters::default(),
        })
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.sock.local_addr()
    }

    pub fn counters(&self) -> &UdpCounters {
        &self.counters
    }

    /// Drains the socket and returns the newest valid measurement.
    pub fn read(&mut self) -> Reading {
        let mut buf = [0u8; 256];
        let mut fl = 0u32;
        let mut best: Option<SensorFrame> = None;
        // The newest out-of-sequence frame of this cycle (a resync candidate).
        let mut stale: Option<SensorFrame> = None;
        for _ in 0..MAX_DATAGRAMS_PER_CYCLE {
            let (n, from) = match self.sock.recv_from(&mut buf) {
                Ok(x) => x,
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(_) => break,
            };
            if from != self.peer {
                self.counters.foreign += 1;
                fl |= flags::FOREIGN;
                continue;
            }
            let frame = match SensorFrame::decode(&buf[..n]) {
                Ok(f) => f,
                Err(FrameError::Crc) => {
                    self.counters.bad_crc += 1;
                    fl |= flags::CRC;
                    continue;
                }
                Err(_) => {
                    self.counters.bad_format += 1;
                    fl |= flags::FORMAT;
                    continue;
                }
            };
            if frame.seq <= self.last_seq {
                if frame.flags & FRAME_RESTART != 0 && frame.ack == 0 {
                    self.counters.restarts += 1;
                    fl |= flags::SEQUENCE_RESET;
                    // Frames of the new sequence kept so far are older.
                    best = None;
                    stale = None;
                } else {
                    self.counters.out_of_sequence += 1;
                    fl |= flags::SEQUENCE;
                    if stale.is_none_or(|s| frame.seq > s.seq) {
                        stale = Some(frame);
                    }
                    continue;
                }
            }
            self.last_seq = frame.seq;
            self.counters.rx_ok += 1;
            if best.is_some() {
                self.counters.superseded += 1;
                fl |= flags::BURST;
            }
            best = Some(frame);
        }
        match (best, stale) {
            (Some(_), _) => self.stale_cycles = 0,
            (None, Some(f)) => {
                self.stale_cycles += 1;
                if self.stale_cycles >= RESYNC_AFTER_CYCLES {
                    self.stale_cycles = 0;
                    self.counters.resyncs += 1;
                    self.counters.rx_ok += 1;
                    fl |= flags::SEQUENCE_RESET;
                    self.last_seq = f.seq;
                    best = Some(f);
                }
            }
            (None, None) => {}
        }
        let mut meas = None;
        let mut actual = [f64::NAN; 4];
        match best {
            None => self.counters.missing += 1,
            Some(f) => {
                if self.cmd_seq.saturating_sub(f.ack) > self.max_age {
                    self.counters.late += 1;
                    fl |= flags::LATE;
                } else {
                    let v = f.values;
                    self.used_seq = f.seq;
                    let (y_S, v_1, x_K) = (v[0], v[1], v[4]);
                    let c2 = rf_model::matrices::ritz_at_cage((x_K / self.l).clamp(0.0, 1.0));
                    actual = [y_S, v_1, y_S + c2 * v_1, x_K];
                    // The peer's time stamp is its plant time.
                    let t = f.timestamp_ns as f64 * 1e-9;
                    meas = Some(input_from_values(v, t, self.full_state));
                }
            }
        }
        Reading {
            meas,
            actual,
            flags: fl,
        }
    }

    /// Sends one command frame.
    #[allow(non_snake_case)]
    pub fn write(&mut self, v_S: f64, v_K: f64, state: u8, fl: u32, now_ns: u64) {
        self.cmd_seq += 1;
        let f = CommandFrame {
            seq: self.cmd_seq,
            timestamp_ns: now_ns,
            ack: self.used_seq,
            v_S,
            v_K,
            state: u32::from(state),
            flags: fl,
        };
        match self.sock.send_to(&f.encode(), self.peer) {
            Ok(_) => self.counters.tx += 1,
            Err(_) => self.counters.tx_errors += 1,
        }
    }
}
