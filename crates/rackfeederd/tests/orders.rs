//! Transport orders end to end: the sim backend in real time and the UDP
//! backend with the plant-simulator peer; rejected orders change nothing.
//! (The zero-allocation test of the cycle with orders is in no_alloc.rs.)

mod common;
use common::*;
use rackfeederd::telemetry::Record;
use rackfeederd::{run, DaemonConfig, RunState, Summary};
use rand::SeedableRng;
use rand_distr::{Distribution, Uniform};
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const TS: f64 = 0.003;

/// A JSON-lines connection to the control socket.
struct Conn {
    r: BufReader<UnixStream>,
    w: UnixStream,
}

impl Conn {
    fn open(path: &Path) -> Conn {
        let (w, r) = connect(path);
        w.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
        Conn { r, w }
    }
    /// A connection subscribed to the order events.
    fn subscribed(path: &Path) -> Conn {
        let mut sub = Conn::open(path);
        assert_eq!(sub.ask(json!({"cmd": "subscribe"}))["subscribed"], true);
        sub
    }
    fn line(&mut self) -> Value {
        let mut l = String::new();
        self.r.read_line(&mut l).unwrap();
        serde_json::from_str(&l).unwrap_or_else(|e| panic!("{e}: {l:?}"))
    }
    fn raw(&mut self, text: &str) -> Value {
        writeln!(self.w, "{text}").unwrap();
        self.line()
    }
    fn ask(&mut self, v: Value) -> Value {
        self.raw(&v.to_string())
    }
}

/// A fresh directory `name`, its control socket and the config taking
/// orders there: the sections `before` in front, the further `[orders]`
/// keys `extra`.
fn orders_config(name: &str, before: &str, extra: &str) -> (PathBuf, PathBuf, DaemonConfig) {
    let dir = tmpdir(name);
    let socket = dir.join("rf.sock");
    let toml = format!(
        "{before}\n[trajectory]\nsource = \"waypoints\"\nwaypoints = [[0.5, 0.6]]\ndwell = 0.1\n\n\
         [control]\nsocket = \"{}\"\n\n[telemetry]\npath = \"telemetry.csv\"\n\
         ring_capacity = 200000\n\n{LAX_DEADLINES}\n[orders]\nenabled = true\n\n{extra}\n",
        socket.display()
    );
    let cfg = config(&toml, &dir);
    (dir, socket, cfg)
}

/// A random valid order near the previous target (short moves keep the
/// test short): y_K in [0, 2] m, x_K in [0.2, 1.6] m, payload 0..m_K.
fn random_order(rng: &mut rand_pcg::Pcg64, at: [f64; 2], m_k: f64, payload: bool) -> Value {
    let u = |a: f64, b: f64, rng: &mut rand_pcg::Pcg64| {
        Uniform::new_inclusive(a, b).unwrap().sample(rng)
    };
    let y = (at[0] + u(-0.3, 0.3, rng)).clamp(0.0, 2.0);
    let x = (at[1] + u(-0.25, 0.25, rng)).clamp(0.2, 1.6);
    let kg = if payload { u(0.0, m_k, rng) } else { 0.0 };
    json!({"cmd": "move", "to": [y, x], "payload_kg": kg})
}

/// The accepted orders and the events, from a client that sends `n`
/// random orders: a burst of `burst`, then one at a time while a move runs,
/// and every fifth one after the daemon went idle.
fn drive(
    socket: &Path,
    n: usize,
    burst: usize,
    m_k: f64,
    payload: bool,
    seed: u64,
) -> (Vec<Value>, Vec<Value>) {
    let mut c = Conn::open(socket);
    let mut sub = Conn::subscribed(socket);
    let events = std::thread::spawn(move || {
        let mut ev = Vec::new();
        let mut done = 0;
        while done < n {
            let e = sub.line();
            if e["event"] == "order_done" || e["event"] == "order_aborted" {
                done += 1;
            }
            ev.push(e);
        }
        ev
    });
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut at = [0.5, 0.6];
    let mut accepted = Vec::new();
    let wait_state = |c: &mut Conn, want: &str| {
        let t0 = Instant::now();
        while c.ask(json!({"cmd": "status"}))["state"] != want {
            assert!(t0.elapsed() < Duration::from_secs(30), "never {want}");
            std::thread::sleep(Duration::from_millis(5));
        }
    };
    for i in 0..n {
        if i >= burst && i % 5 == 0 {
            // From idle: the acceptance-to-motion delay.
            let t0 = Instant::now();
            while c.ask(json!({"cmd": "orders"}))["orders"]
                .as_array()
                .is_some_and(|a| !a.is_empty())
            {
                assert!(t0.elapsed() < Duration::from_secs(60));
                std::thread::sleep(Duration::from_millis(20));
            }
            wait_state(&mut c, "idle");
        } else if i >= burst {
            // While a move runs, keeping about two in the queue.
            let t0 = Instant::now();
            while c.ask(json!({"cmd": "status"}))["orders"]["queued"]
                .as_u64()
                .unwrap()
                > 1
            {
                assert!(t0.elapsed() < Duration::from_secs(60));
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        let o = random_order(&mut rng, at, m_k, payload);
        let r = c.ask(o.clone());
        assert_eq!(r["ok"], true, "{o} -> {r}");
        at = [o["to"][0].as_f64().unwrap(), o["to"][1].as_f64().unwrap()];
        accepted.push(r);
    }
    let ev = events.join().unwrap();
    (accepted, ev)
}

/// The request to move to (y, x) as order `id`.
fn mv(id: &str, y: f64, x: f64) -> Value {
    json!({"cmd": "move", "id": id, "to": [y, x]})
}

fn run_daemon(cfg: DaemonConfig) -> std::thread::JoinHandle<Summary> {
    std::thread::spawn(move || {
        let mut o = no_rt();
        o.max_duration = Some(Duration::from_secs(170));
        let s = run(&cfg, &o).unwrap();
        eprintln!("{}", s.text());
        s
    })
}

fn q(mut v: Vec<f64>, p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// Checks every order against the telemetry: driven in the order sent, at
/// its target within |e_y| ≤ 0.05 mm and |e_x| ≤ 0.5 mm 0.5 s after
/// arrival, its event figures equal to those recomputed from the
/// telemetry, and its tracking error within `bound(order)`.
fn check(
    dir: &Path,
    accepted: &[Value],
    events: &[Value],
    bound: impl Fn(&Value) -> (f64, f64),
    label: &str,
) {
    let recs: Vec<Record> = read_telemetry(dir);
    // The newest measured record of an order up to cycle `c` (over UDP a
    // cycle whose frame is missing has no position: NaN).
    let measured_by = |c0: u64, c: u64| {
        recs.iter()
            .rev()
            .find(|r| r.cycle >= c0 && r.cycle <= c && r.y_K.is_finite() && r.x_K.is_finite())
            .unwrap()
    };
    let started: Vec<&Value> = events
        .iter()
        .filter(|e| e["event"] == "order_started")
        .collect();
    let done: Vec<&Value> = events
        .iter()
        .filter(|e| e["event"] == "order_done")
        .collect();
    assert_eq!(done.len(), accepted.len(), "every order done ({label})");
    let mut plan_ms = Vec::new();
    let mut worst = (0.0f64, 0.0f64);
    for (i, a) in accepted.iter().enumerate() {
        let id = &a["id"];
        assert_eq!(&started[i]["id"], id, "started in the order sent");
        assert_eq!(&done[i]["id"], id, "done in the order sent");
        plan_ms.push(a["plan_ms"].as_f64().unwrap());
        let c0 = (started[i]["t"].as_f64().unwrap() / TS).round() as u64;
        let arrival = (a["move_s"].as_f64().unwrap() / TS).round() as u64;
        let samples = (a["duration_s"].as_f64().unwrap() / TS).round() as u64;
        // 0.5 s after arrival, or the last sample of a dwell that ends sooner.
        let settle = c0 + (arrival + (0.5 / TS).round() as u64).min(samples - 1);
        let r = measured_by(c0, settle);
        let to = &started[i]["to"];
        assert_eq!(
            r.y_Kd,
            to[0].as_f64().unwrap(),
            "{id}: the plan ends at the target"
        );
        assert_eq!(r.x_Kd, to[1].as_f64().unwrap());
        let (e_y, e_x) = ((r.y_Kd - r.y_K).abs(), (r.x_Kd - r.x_K).abs());
        let (b_motion, b_settled) = bound(a);
        worst = (worst.0.max(e_y), worst.1.max(e_x));
        let max_e_y_row = recs
            .iter()
            .filter(|r| r.cycle >= c0 && r.cycle < c0 + arrival)
            .map(|r| (r.y_Kd - r.y_K).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{label} {id}: max |e_y| in the move {max_e_y_row:.3e} (bound {b_motion:.3e}), \
             0.5 s after arrival |e_y| {e_y:.3e} (bound {b_settled:.3e}) |e_x| {e_x:.3e}"
        );
        assert!(
            e_y <= b_settled && e_x <= 0.5e-3,
            "{id}: |e_y| {e_y:.3e} (bound {b_settled:.3e}) |e_x| {e_x:.3e} 0.5 s after arrival ({label})"
        );
        // The event's figures from the telemetry (same definitions).
        let move_rows = recs
            .iter()
            .filter(|r| r.cycle >= c0 && r.cycle < c0 + arrival);
        let max_e_y = move_rows
            .map(|r| (r.y_Kd - r.y_K).abs())
            .fold(0.0, f64::max);
        let res = &done[i]["result"];
        let ev_e_y = res["max_abs_e_y"].as_f64().unwrap();
        assert!(
            (ev_e_y - max_e_y).abs() <= 1e-12 + 1e-9 * max_e_y,
            "{id}: event {ev_e_y} vs telemetry {max_e_y}"
        );
        assert_eq!(
            res, &a["result"],
            "{id}: the event and the order record agree"
        );
        assert!((res["abs_e_y_settled"].as_f64().unwrap() - e_y).abs() <= 1e-12 + 1e-9 * e_y);
        assert!(
            max_e_y <= b_motion,
            "{id}: max |e_y| {max_e_y:.3e} during the move, bound {b_motion:.3e} ({label})"
        );
    }
    eprintln!(
        "{label}: {} orders; planning per order [ms]: median {:.2} p99 {:.2} max {:.2}; \
         worst 0.5 s after arrival |e_y| {:.2e} m |e_x| {:.2e} m",
        accepted.len(),
        q(plan_ms.clone(), 0.5),
        q(plan_ms.clone(), 0.99),
        q(plan_ms, 1.0),
        worst.0,
        worst.1
    );
}

/// The acceptance-to-motion delays of the orders sent while idle [ms], from
/// the order records (accepted → the cycle that started the move).
fn start_delays(socket_records: &[Value]) -> Vec<f64> {
    socket_records
        .iter()
        .filter(|o| o["accepted_idle"] == true)
        .filter_map(|o| o["start_delay_ms"].as_f64())
        .collect()
}

fn records(c: &mut Conn, accepted: &[Value]) -> Vec<Value> {
    accepted
        .iter()
        .map(|a| c.ask(json!({"cmd": "order", "id": a["id"]})))
        .collect()
}

/// The plant-simulator peer for the daemon of `p`: the plant of its
/// `[plant]` section (as `rackfeeder-plant-sim` builds it), following the
/// order events on `socket` for the payload.
fn spawn_peer(
    p: &rackfeederd::config::Prepared,
    socket: &Path,
) -> std::thread::JoinHandle<rackfeederd::peer::PeerReport> {
    let plant = rackfeederd::sim::SimPlant::of_config(p).unwrap();
    let cfg = rackfeederd::peer::PeerConfig {
        bind: p.peer,
        daemon: p.bind,
        plant,
        ts: TS,
        v_S_max: p.ctrl.v_S_max,
        v_K_max: p.ctrl.v_K_max,
        faults: vec![],
        idle_timeout: Duration::from_millis(400),
        max_duration: Duration::from_secs(170),
        orders_socket: Some(socket.to_path_buf()),
    };
    std::thread::spawn(move || rackfeederd::peer::run(cfg).unwrap())
}

/// The `[io]`/`[udp]` sections of the UDP backend on loopback ports
/// `port` (daemon) and `port + 1` (peer).
fn udp_sections(port: u16) -> String {
    format!(
        "[io]\nbackend = \"udp\"\n\n[udp]\nbind = \"127.0.0.1:{port}\"\npeer = \"127.0.0.1:{}\"\n",
        port + 1
    )
}

/// Runs `n` random orders on the backend configured by `sections` (sim, or
/// udp with the plant-simulator peer when `udp`) and checks them against
/// `bounds(order)` = (max |e_y| in the move, |e_y| 0.5 s after arrival).
fn orders_e2e(
    name: &str,
    sections: &str,
    udp: bool,
    n: usize,
    seed: u64,
    bounds: impl Fn(&rackfeederd::config::Prepared, &Value) -> (f64, f64),
) {
    let (dir, socket, cfg) = orders_config(name, sections, "");
    let p = cfg.prepare().unwrap();
    let peer = udp.then(|| spawn_peer(&p, &socket));
    let t0 = Instant::now();
    let daemon = run_daemon(cfg);
    if udp {
        // The peer follows the events before the first order is sent.
        let mut c = Conn::open(&socket);
        while c.ask(json!({"cmd": "status"}))["orders"]["subscribers"] != 1 {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "peer never subscribed"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    let (accepted, events) = drive(&socket, n, 10.min(n / 2), p.params.m_K, true, seed);
    let mut c = Conn::open(&socket);
    let recs = records(&mut c, &accepted);
    // Stop from idle: done, and the daemon exits (run.exit_when_done).
    assert_eq!(c.ask(json!({"cmd": "stop"}))["ok"], true);
    let s = daemon.join().unwrap();
    assert_eq!(s.final_state, RunState::Done, "{}", s.text());
    if let Some(peer) = peer {
        let rep = peer.join().unwrap();
        assert_eq!((rep.non_finite_commands, rep.out_of_limit_commands), (0, 0));
        // Each order's payload went onto the peer's cage, in order, at the
        // start of its move.
        assert!(rep.followed_orders, "{rep:?}");
        let taken: Vec<Value> = rep
            .payloads
            .iter()
            .map(|(c, _)| json!([c.payload_kg, c.cycle]))
            .collect();
        let orders: Vec<Value> = recs
            .iter()
            .map(|r| {
                let cycle = (r["started_t"].as_f64().unwrap() / TS).round() as u64;
                json!([r["payload_kg"], cycle])
            })
            .collect();
        assert_eq!(taken, orders, "{rep:?}");
        eprintln!(
            "{name}: the peer's plant took each payload at most {} steps after its move began; \
             {} missing frames in {} cycles",
            rep.max_payload_lag_steps, s.udp.missing, s.cycles
        );
        assert_eq!(s.counters.control_errors, 0, "{}", s.text());
    } else {
        let faults = s.counters.control_errors + s.counters.bad_cycles;
        assert_eq!(faults, 0, "{}", s.text());
    }
    assert!(recs.iter().all(|r| r["status"] == "done"));
    check(&dir, &recs, &events, |a| bounds(&p, a), name);
    let d = start_delays(&recs);
    assert!(!d.is_empty(), "{recs:?}");
    eprintln!(
        "{name}: acceptance-to-motion delay from idle [ms] over {} orders: median {:.2} p99 {:.2} max {:.2}; \
         {} orders in {:.1} s",
        d.len(),
        q(d.clone(), 0.5),
        q(d.clone(), 0.99),
        q(d, 1.0),
        n,
        t0.elapsed().as_secs_f64()
    );
}

/// The order `a`'s move from rest in the closed-loop simulation of the
/// config's plant: the max |e_y| in the move, the order's bound.
fn sim_bounds_of(p: &rackfeederd::config::Prepared, a: &Value) -> f64 {
    let kg = a["payload_kg"].as_f64().unwrap();
    let (from, to) = (pair(&a["from"]), pair(&a["to"]));
    let (r, arrival) =
        rackfeederd::orders::segment::simulate_from_rest(p, &p.sim, from, to, kg, 1.0).unwrap();
    (0..arrival)
        .map(|k| (r.y_K[k] - r.y_Kd[k]).abs())
        .fold(0.0, f64::max)
}

/// The acceptance on the design plant: every order at its target within
/// |e_y| ≤ 0.05 mm 0.5 s after arrival, and tracking within the closed-loop
/// bound of the same move from rest in rf_control::simulate (the daemon
/// starts each move from the last one's residual) plus 0.05 mm.
#[test]
fn sim_backend_drives_50_random_orders_in_real_time() {
    orders_e2e("orders-sim", "", false, 50, 11, |p, a| {
        (sim_bounds_of(p, a) + 0.05e-3, 0.05e-3)
    });
}

/// The truth plant (three Ritz functions) on the rig's sensors with noise
/// and a delay, the robust preset (modal Kalman observer, eta = 0.5): every
/// order within |e_y| <= 0.05 mm and |e_x| <= 0.5 mm 0.5 s after arrival,
/// and tracking within its simulation's figure from rest plus 25 % and
/// 0.05 mm (the daemon's move meets another stretch of the noise sequence,
/// and starts from the last move's residual). With the slower eta = 0.2 of
/// MODAL_TRUTH the residual 0.5 s after arrival reaches 0.2 mm
/// (crates/rackfeederd/examples/settle_study.rs).
#[test]
fn truth_plant_with_rig_sensors_drives_10_random_orders_in_real_time() {
    orders_e2e("orders-truth", ROBUST_TRUTH, false, 10, 12, |p, a| {
        (1.25 * sim_bounds_of(p, a) + 0.05e-3, 0.05e-3)
    });
}

/// Input shaping in the daemon: the `zvd` row of `compare --peers` (the
/// flatness law's PI on the ZVD-shaped carriage plan) on the design plant.
const SHAPED: &str = "[controller]\nlaw = \"flatness\"\nshaper = \"zvd\"\n";

/// With `controller.shaper = "zvd"` each order's move is ZVD-shaped in the
/// planner on the first mode of the design model with the order's payload
/// at the target height: its record's move time is the unshaped move's plus
/// that mode's damped period (the shaper's added time counted in the
/// order's plan), and it arrives at its target. The first order starts from
/// rest and tracks and arrives exactly as the same shaped move from rest in
/// rf_control::simulate (max |e_y| in the move and |e_y| 0.5 s after
/// arrival within 1 µm of that run's). The later ones start from what the
/// previous move left: this loop has no beam feedback, and a shaper tuned
/// to the end height (the mode moves with the cage) leaves some vibration
/// that the 0.5 s dwell does not remove: they are bounded (that run's max
/// |e_y| plus 1 mm in motion, 1 mm 0.5 s after arrival), not matched.
#[test]
fn shaped_orders_arrive_at_their_shaped_plans_time_with_its_residual() {
    let (dir, socket, cfg) = orders_config("orders-shaped", SHAPED, "");
    let p = cfg.prepare().unwrap();
    let daemon = run_daemon(cfg);
    let mut c = Conn::open(&socket);
    let mut sub = Conn::subscribed(&socket);
    let (mut accepted, mut events) = (Vec::new(), Vec::new());
    for (to, kg) in [([1.2, 0.9], 3.5), ([0.4, 1.3], 0.0), ([1.0, 0.5], 6.0)] {
        let o = json!({"cmd": "move", "to": to, "payload_kg": kg});
        let r = c.ask(o.clone());
        assert_eq!(r["ok"], true, "{o} -> {r}");
        accepted.push(r);
        loop {
            let e = sub.line();
            let end = e["event"] == "order_done" || e["event"] == "order_aborted";
            events.push(e);
            if end {
                break;
            }
        }
    }
    let recs = records(&mut c, &accepted);
    assert_eq!(c.ask(json!({"cmd": "stop"}))["ok"], true);
    let s = daemon.join().unwrap();
    assert_eq!(s.final_state, RunState::Done, "{}", s.text());
    check(
        &dir,
        &recs,
        &events,
        |a| {
            let kg = a["payload_kg"].as_f64().unwrap();
            let (from, to) = (pair(&a["from"]), pair(&a["to"]));
            let dwell = rf_traj::Dwell::Each(vec![0.0, 1.0]);
            let unshaped = rf_traj::plan_moves(&[from, to], &p.order_limits(), dwell, TS)
                .unwrap()
                .moves()[0]
                .duration();
            let params = p.params.with("m_K", p.params.m_K + kg).unwrap();
            let model = rf_model::DesignModel::new(params, p.ctrl.cage_inertia);
            let (f, zeta) = model.first_mode(to[1] / params.l).unwrap();
            let period = 1.0 / (f * (1.0 - zeta * zeta).sqrt());
            let move_s = a["move_s"].as_f64().unwrap();
            assert!(
                (move_s - (unshaped + period)).abs() <= TS && period > 0.2,
                "{a}: move time {move_s} s, unshaped {unshaped} s + damped period {period} s"
            );
            let (r, arrival) =
                rackfeederd::orders::segment::simulate_from_rest(&p, &p.sim, from, to, kg, 1.0)
                    .unwrap();
            assert_eq!(arrival, (move_s / TS).round() as usize, "{a}");
            let samples = (a["duration_s"].as_f64().unwrap() / TS).round() as usize;
            let settle = (arrival + (0.5 / TS).round() as usize).min(samples - 1);
            let moving = (0..arrival).map(|k| (r.y_K[k] - r.y_Kd[k]).abs());
            let residual = (r.y_K[settle] - r.y_Kd[settle]).abs();
            let moving = moving.fold(0.0, f64::max);
            eprintln!(
                "shaped {}: from rest in simulate: max |e_y| {moving:.3e} m, residual {residual:.3e} m",
                a["id"]
            );
            if a["seq"] == 1 {
                let res = &a["result"];
                let (e_move, e_settled) = (
                    res["max_abs_e_y"].as_f64().unwrap(),
                    res["abs_e_y_settled"].as_f64().unwrap(),
                );
                assert!(
                    (e_move - moving).abs() <= 1e-6 && (e_settled - residual).abs() <= 1e-6,
                    "{a}: from rest as in simulate ({moving:.3e}, {residual:.3e})"
                );
                (moving + 1e-6, residual + 1e-6)
            } else {
                (moving + 1e-3, 1e-3)
            }
        },
        "orders-shaped",
    );
}

fn pair(v: &Value) -> [f64; 2] {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

fn listing(c: &mut Conn) -> Vec<Value> {
    let l = c.ask(json!({"cmd": "orders"}));
    l["orders"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| {
            json!([
                o["id"],
                o["seq"],
                o["status"],
                o["from"],
                o["to"],
                o["payload_kg"]
            ])
        })
        .collect()
}

#[test]
fn invalid_orders_are_rejected_by_field_and_change_nothing() {
    let (dir, socket, cfg) = orders_config("orders-invalid", "", "capacity = 3\n");
    let p = cfg.prepare().unwrap();
    let daemon = run_daemon(cfg);
    let mut c = Conn::open(&socket);
    let mut sub = Conn::subscribed(&socket);
    // A long move running, three queued (the capacity).
    assert_eq!(c.ask(mv("A", 2.0, 1.2))["ok"], true);
    let t0 = Instant::now();
    while c.ask(json!({"cmd": "status"}))["orders"]["current"] != "A" {
        assert!(t0.elapsed() < Duration::from_secs(5));
        std::thread::sleep(Duration::from_millis(5));
    }
    for (id, y, x) in [("B", 1.8, 1.0), ("C", 1.5, 0.8), ("D", 1.7, 0.9)] {
        let r = c.ask(mv(id, y, x));
        assert_eq!(r["ok"], true, "{r}");
    }
    let before = listing(&mut c);
    assert_eq!(before.len(), 4);
    let l = p.params.l;
    let bad: [(String, &str); 9] = [
        (r#"{"cmd":"move","to":[NaN,0.5]}"#.into(), "to[0]"),
        (r#"{"cmd":"move","to":[1.0,Infinity]}"#.into(), "to[1]"),
        (mv("E", 1.0, l + 0.1).to_string(), "to[1]"),
        (mv("E", 5.0, 0.5).to_string(), "to[0]"),
        (
            json!({"cmd": "move", "to": [1.0, 0.5], "payload_kg": -1.0}).to_string(),
            "payload_kg",
        ),
        (
            json!({"cmd": "move", "to": [1.0, 0.5], "speed": 2.0}).to_string(),
            "speed",
        ),
        (
            json!({"cmd": "move", "to": [1.0, 0.5], "limits": {"v_y": 10.0}}).to_string(),
            "limits.v_y",
        ),
        (mv("B", 1.0, 0.5).to_string(), "id"),
        (mv("E", 1.0, 0.5).to_string(), "queue"),
    ];
    for (line, field) in &bad {
        let r = c.raw(line);
        assert_eq!(r["ok"], false, "{line} -> {r}");
        assert_eq!(r["field"], *field, "{line} -> {r}");
        assert!(r["error"].as_str().unwrap().starts_with(field), "{r}");
        assert_eq!(listing(&mut c), before, "{line} changed the queue");
    }
    // Cancelling the running move is refused (it finishes); a queued one
    // is removed and the one after it replanned from the one before.
    let r = c.ask(json!({"cmd": "cancel", "id": "A"}));
    assert_eq!(
        (r["ok"].clone(), r["field"].clone()),
        (json!(false), json!("id")),
        "{r}"
    );
    assert_eq!(listing(&mut c), before);
    let r = c.ask(json!({"cmd": "cancel", "id": "C"}));
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(r["replanned"], 1);
    let after = listing(&mut c);
    assert_eq!(after.len(), 3);
    assert_eq!(after[2][0], "D");
    assert_eq!(after[2][3], json!([1.8, 1.0]), "D now starts at B's target");
    let mut done = Vec::new();
    while done.len() < 3 {
        let e = sub.line();
        if e["event"] == "order_done" {
            done.push(e["id"].as_str().unwrap().to_string());
        }
        assert_ne!(e["event"], "order_aborted", "{e}");
    }
    assert_eq!(done, ["A", "B", "D"]);
    let recs: Vec<Value> = ["A", "B", "D"]
        .iter()
        .map(|id| c.ask(json!({"cmd": "order", "id": id})))
        .collect();
    assert_eq!(
        c.ask(json!({"cmd": "order", "id": "C"}))["status"],
        "cancelled"
    );
    assert_eq!(c.ask(json!({"cmd": "stop"}))["ok"], true);
    let s = daemon.join().unwrap();
    assert_eq!(s.final_state, RunState::Done);
    let events: Vec<Value> = recs
        .iter()
        .flat_map(|r| {
            [
                json!({"event": "order_started", "id": r["id"], "t": r["started_t"], "to": r["to"]}),
                json!({"event": "order_done", "id": r["id"], "result": r["result"]}),
            ]
        })
        .collect();
    check(&dir, &recs, &events, |_| (0.05, 0.05e-3), "invalid");
}

/// The acceptance over UDP with the plant-simulator peer (the design plant,
/// its cage carrying each order's payload from the order events): as on
/// the sim backend, tracking within the closed-loop bound of the same
/// move from rest in rf_control::simulate plus 1 mm for the loopback's
/// jitter (a frame that misses its cycle leaves the controller without a
/// measurement; the plant takes the payload a few steps into the move).
#[test]
fn udp_backend_with_the_plant_simulator_peer_drives_50_random_orders() {
    orders_e2e("orders-udp", &udp_sections(47520), true, 50, 13, |p, a| {
        (sim_bounds_of(p, a) + 1e-3, 0.05e-3)
    });
}

#[test]
fn a_stop_aborts_the_running_and_queued_orders_and_the_next_starts_where_it_stopped() {
    // Stay after the stop; exit once the order after it is done.
    let (dir, socket, cfg) = orders_config(
        "orders-stop",
        "[run]\nexit_when_done = false\n",
        "exit_when_empty = true\n",
    );
    let daemon = run_daemon(cfg);
    let mut c = Conn::open(&socket);
    let mut sub = Conn::subscribed(&socket);
    assert_eq!(c.ask(mv("A", 2.0, 1.2))["ok"], true);
    assert_eq!(c.ask(mv("B", 1.0, 1.0))["ok"], true);
    let t0 = Instant::now();
    while c.ask(json!({"cmd": "status"}))["orders"]["current"] != "A" {
        assert!(t0.elapsed() < Duration::from_secs(5));
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(c.ask(json!({"cmd": "stop"}))["ok"], true);
    let mut aborted = Vec::new();
    while aborted.len() < 2 {
        let e = sub.line();
        assert_ne!(e["event"], "order_done", "{e}");
        if e["event"] == "order_aborted" {
            aborted.push(e["id"].as_str().unwrap().to_string());
        }
    }
    assert_eq!(aborted, ["A", "B"]);
    // While the controlled stop ramps down, orders are rejected (naming
    // the state); from done the next is accepted.
    let t0 = Instant::now();
    let mut rejected = 0;
    let r = loop {
        let r = c.ask(mv("C", 0.8, 0.7));
        if r["ok"] == true {
            break r;
        }
        assert_eq!(r["field"], "state", "{r}");
        rejected += 1;
        assert!(t0.elapsed() < Duration::from_secs(5));
    };
    eprintln!("stop: {rejected} orders rejected while stopping");
    assert_eq!(
        c.ask(json!({"cmd": "status"}))["stop_reason"],
        "stop command"
    );
    assert_eq!(
        c.ask(json!({"cmd": "order", "id": "A"}))["status"],
        "aborted"
    );
    assert_eq!(
        c.ask(json!({"cmd": "order", "id": "B"}))["status"],
        "aborted"
    );
    // Planned from where the machine stopped (on A's way), driven to its target.
    let from = pair(&r["from"]);
    assert!(
        from[0] > 0.5 && from[0] < 2.0 && from[1] > 0.6 && from[1] < 1.2,
        "{r}"
    );
    let (mut started, mut done) = (Value::Null, Value::Null);
    while done.is_null() {
        let e = sub.line();
        match e["event"].as_str() {
            Some("order_started") => started = e,
            Some("order_done") => done = e,
            _ => {}
        }
    }
    assert_eq!((&started["id"], &done["id"]), (&json!("C"), &json!("C")));
    // The daemon exits now (orders.exit_when_empty).
    let s = daemon.join().unwrap();
    assert_eq!(s.final_state, RunState::Idle, "{}", s.text());
    let mut rec = r.clone();
    rec["result"] = done["result"].clone();
    let events = vec![
        json!({"event": "order_started", "id": "C", "t": started["t"], "to": r["to"]}),
        done,
    ];
    check(&dir, &[rec], &events, |_| (0.05, 0.05e-3), "stop");
}
