//! Telemetry: one [`Record`] per cycle pushed into a preallocated lock-free
//! ring (rtrb) by the real-time thread, drained to a CSV file by a
//! non-real-time thread. If the ring is full the record is dropped and
//! counted (the cycle never waits).

use std::io::Write;
use std::path::PathBuf;
use std::thread::JoinHandle;
use std::time::Duration;

/// Defines [`Record`] from one list of its fields: the struct, [`COLUMNS`]
/// (the field names in order), the CSV line and the parsing of one row.
macro_rules! record {
    ($(#[$m:meta])* pub struct Record { $($(#[$fm:meta])* pub $f:ident: $T:ty,)+ }) => {
        $(#[$m])*
        pub struct Record {
            $($(#[$fm])* pub $f: $T,)+
        }

        /// The CSV columns, in order (docs/daemon.md).
        pub const COLUMNS: [&str; [$(stringify!($f)),+].len()] = [$(stringify!($f)),+];

        impl Record {
            /// The CSV line: each field's `Debug` form (for floats the
            /// shortest round-trip formatting: bit-exact), comma-separated.
            pub fn csv_line(&self, out: &mut String) {
                use std::fmt::Write as _;
                $(let _ = write!(out, "{:?},", self.$f);)+
                out.pop();
                out.push('\n');
            }

            /// The record of one row's fields (`fields.len() == COLUMNS.len()`);
            /// `line` numbers the row in the error message.
            fn from_fields(fields: &[&str], line: usize) -> Result<Record, String> {
                let mut cols = COLUMNS.iter().zip(fields);
                Ok(Record {
                    $($f: {
                        let (c, v) = cols.next().ok_or_else(|| format!("line {line}: too few fields"))?;
                        v.parse().map_err(|_| format!("line {line}: bad {c}: {v:?}"))?
                    },)+
                })
            }
        }
    };
}

record! {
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
        /// The cage mass of the controller's design model in this cycle \[kg\].
        pub m_K_model: f64,
        /// The online adaptation's last estimate of m_K (the raw least-squares
        /// value at the end of the last move's window) \[kg\]; NaN before any
        /// or with adaptation off.
        pub m_K_raw: f64,
        /// The beam's Young's modulus of the controller's design model in
        /// this cycle \[Pa\] (changes with the online stiffness estimate).
        pub E_model: f64,
        /// What became of it ([`AdaptState`](crate::state::AdaptState) code):
        /// 0 none yet / off, 1 accepted, 2 fallback (prior kept).
        pub adapt: u8,
        /// The carriage and cage drive lags, eqs. (9) and (14), of the
        /// controller's design model in this cycle \[s\] (change with the
        /// online drive-lag estimate, `controller.drive_lag`).
        pub T_1y_model: f64,
        pub T_1x_model: f64,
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
        out.push(Record::from_fields(&f, i + 2)?);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_csv_line_has_the_columns_in_order_and_reads_back_bit_exactly() {
        let r = Record {
            cycle: 7,
            t: 0.021,
            k: -1,
            state: 3,
            y_Kd: 0.1 + 0.2,
            x_Kd: -1e-300,
            y_K: 5e-324,
            x_K: 1.0,
            y_S: -0.0,
            v_1: f64::MAX,
            v_S: 2.5,
            v_K: -2.5,
            u_d: 1.0 / 3.0,
            lateness_ns: -12,
            compute_ns: 34,
            missed: 5,
            flags: 6,
            bad_run: 8,
            mono_ns: u64::MAX,
            y_S_hat: f64::NAN,
            v_1_hat: f64::INFINITY,
            y_S_dot_hat: f64::NEG_INFINITY,
            v_1_dot_hat: 1e21,
            m_K_model: 12.5,
            m_K_raw: f64::NAN,
            E_model: 7e10,
            adapt: 2,
            T_1y_model: 0.0625,
            T_1x_model: 0.03,
        };
        let mut line = String::new();
        r.csv_line(&mut line);
        assert_eq!(
            line,
            "7,0.021,-1,3,0.30000000000000004,-1e-300,5e-324,1.0,-0.0,\
             1.7976931348623157e308,2.5,-2.5,0.3333333333333333,-12,34,5,6,8,\
             18446744073709551615,NaN,inf,-inf,1e21,12.5,NaN,70000000000.0,2,0.0625,0.03\n"
        );
        let back = read_csv(&format!("{}\n{line}", COLUMNS.join(","))).unwrap();
        let bits = |r: &Record| {
            [
                r.t, r.y_Kd, r.x_Kd, r.y_K, r.x_K, r.y_S, r.v_1, r.y_S_hat, r.v_1_hat, r.m_K_raw,
            ]
            .map(f64::to_bits)
        };
        assert_eq!(back.len(), 1);
        assert_eq!(bits(&back[0]), bits(&r));
        assert_eq!(
            Record {
                y_S_hat: 0.0,
                m_K_raw: 0.0,
                ..back[0]
            },
            Record {
                y_S_hat: 0.0,
                m_K_raw: 0.0,
                ..r
            }
        );
        let bad = format!("{}\n{}", COLUMNS.join(","), line.replace("-12", "x"));
        assert_eq!(
            read_csv(&bad).unwrap_err(),
            "line 2: bad lateness_ns: \"x\""
        );
    }
}
