//! Telemetry: one [`Record`] per cycle pushed into a preallocated lock-free
//! ring (rtrb) by the real-time thread, drained to a CSV file by a
//! non-real-time thread. If the ring is full the record is dropped and
//! counted (the cycle never waits).

use std::io::Write;
use std::path::PathBuf;
use std::thread::JoinHandle;
use std::time::Duration;

/// The CSV columns, in order (docs/daemon.md).
pub const COLUMNS: [&str; 23] = [
    "cycle",
    "t",
    "k",
    "state",
    "y_Kd",
    "x_Kd",
    "y_K",
    "x_K",
    "y_S",
    "v_1",
    "v_S",
    "v_K",
    "u_d",
    "lateness_ns",
    "compute_ns",
    "missed",
    "flags",
    "bad_run",
    "mono_ns",
    "y_S_hat",
    "v_1_hat",
    "y_S_dot_hat",
    "v_1_dot_hat",
];

/// One cycle's telemetry.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Record {
    pub cycle: u64,
    /// Time since the loop started, cycle · t_s \[s\].
    pub t: f64,
    /// Trajectory sample (-1 = not tracking).
    pub k: i64,
    pub state: u8,
    pub y_Kd: f64,
    pub x_Kd: f64,
    pub y_K: f64,
    pub x_K: f64,
    pub y_S: f64,
    pub v_1: f64,
    pub v_S: f64,
    pub v_K: f64,
    pub u_d: f64,
    pub lateness_ns: i64,
    pub compute_ns: u64,
    pub missed: u32,
    pub flags: u32,
    pub bad_run: u32,
    pub mono_ns: u64,
    /// The state the controller used (`ControlLoop::last_estimate`); NaN
    /// when the controller did not run this cycle.
    pub y_S_hat: f64,
    pub v_1_hat: f64,
    pub y_S_dot_hat: f64,
    pub v_1_dot_hat: f64,
}

impl Record {
    /// The CSV line (shortest round-trip float formatting: bit-exact).
    pub fn csv_line(&self, out: &mut String) {
        use std::fmt::Write as _;
        let _ = writeln!(
            out,
            "{},{:?},{},{},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{},{},{},{},{},{},{:?},{:?},{:?},{:?}",
            self.cycle,
            self.t,
            self.k,
            self.state,
            self.y_Kd,
            self.x_Kd,
            self.y_K,
            self.x_K,
            self.y_S,
            self.v_1,
            self.v_S,
            self.v_K,
            self.u_d,
            self.lateness_ns,
            self.compute_ns,
            self.missed,
            self.flags,
            self.bad_run,
            self.mono_ns,
            self.y_S_hat,
            self.v_1_hat,
            self.y_S_dot_hat,
            self.v_1_dot_hat,
        );
    }
}

/// Parses a telemetry CSV (header + rows) into records (for tests and tools).
pub fn read_csv(text: &str) -> Result<Vec<Record>, String> {
    let mut lines = text.lines();
    let header = lines.next().ok_or("empty telemetry file")?;
    if header != COLUMNS.join(",") {
        return Err(format!("unexpected header {header:?}"));
    }
    let mut out = Vec::new();
    for (i, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != COLUMNS.len() {
            return Err(format!("line {}: {} fields", i + 2, f.len()));
        }
        let e = |c: usize| format!("line {}: bad {}: {:?}", i + 2, COLUMNS[c], f[c]);
        let fl = |c: usize| f[c].parse::<f64>().map_err(|_| e(c));
        out.push(Record {
            cycle: f[0].parse().map_err(|_| e(0))?,
            t: fl(1)?,
            k: f[2].parse().map_err(|_| e(2))?,
            state: f[3].parse().map_err(|_| e(3))?,
            y_Kd: fl(4)?,
            x_Kd: fl(5)?,
            y_K: fl(6)?,
            x_K: fl(7)?,
            y_S: fl(8)?,
            v_1: fl(9)?,
            v_S: fl(10)?,
            v_K: fl(11)?,
            u_d: fl(12)?,
            lateness_ns: f[13].parse().map_err(|_| e(13))?,
            compute_ns: f[14].parse().map_err(|_| e(14))?,
            missed: f[15].parse().map_err(|_| e(15))?,
            flags: f[16].parse().map_err(|_| e(16))?,
            bad_run: f[17].parse().map_err(|_| e(17))?,
            mono_ns: f[18].parse().map_err(|_| e(18))?,
            y_S_hat: fl(19)?,
            v_1_hat: fl(20)?,
            y_S_dot_hat: fl(21)?,
            v_1_dot_hat: fl(22)?,
        });
    }
    Ok(out)
}

/// The drain thread's result.
#[derive(Debug, Clone, Copy, Default)]
pub struct DrainReport {
    pub written: u64,
    pub io_error: bool,
}

/// Spawns the drain thread: pops records until the producer is dropped and
/// the ring is empty, writing CSV to `path` (or discarding with `None`).
pub fn spawn_drain(
    mut consumer: rtrb::Consumer<Record>,
    path: Option<PathBuf>,
) -> std::io::Result<JoinHandle<DrainReport>> {
    let file = match &path {
        Some(p) => Some(std::fs::File::create(p)?),
        None => None,
    };
    std::thread::Builder::new()
        .name("rf-telemetry".into())
        .spawn(move || {
            let mut rep = DrainReport::default();
            let mut w = file.map(|f| std::io::BufWriter::with_capacity(1 << 16, f));
            let mut line = String::with_capacity(512);
            if let Some(w) = &mut w {
                rep.io_error |= writeln!(w, "{}", COLUMNS.join(",")).is_err();
            }
            loop {
                let mut got = false;
                while let Ok(r) = consumer.pop() {
                    got = true;
                    rep.written += 1;
                    if let Some(w) = &mut w {
                        line.clear();
                        r.csv_line(&mut line);
                        rep.io_error |= w.write_all(line.as_bytes()).is_err();
                    }
                }
                if !got {
                    if consumer.is_abandoned() && consumer.is_empty() {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
            }
            if let Some(w) = &mut w {
                rep.io_error |= w.flush().is_err();
            }
            rep
        })
}
