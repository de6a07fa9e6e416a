//! The cycle function allocates nothing: sim and UDP backends, tracking,
//! bad frames, the controlled stop and done, and a parameter swap; with the
//! observers "state", "kalman" and "kalman_modal" (truth plant).

mod common;
use alloc_counter::{count_allocations, CountingAlloc};
use common::*;
use rackfeederd::daemon::{Daemon, Request, Shared};
use rackfeederd::peer::{Fault, FaultKind, PeerConfig};
use rackfeederd::sim::SimPlant;
use rackfeederd::{RunState, StopReason};
use std::sync::Arc;
use std::time::Duration;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// Runs the first move plus 500 cycles through `Daemon::cycle` under the
/// counting allocator, with a parameter swap (a control loop with cage mass
/// `m_K` prepared off the cycle) and a stop request in the middle.
fn sim_cycles_allocate_nothing_with(name: &str, extra: &str, m_k: f64) {
    let (_dir, cfg) = first_move(name, extra);
    let p = cfg.prepare().unwrap();
    let (mut d, _consumer) = Daemon::new(&cfg, &p, Arc::new(Shared::new())).unwrap();
    let (mut req_p, req_c) = rtrb::RingBuffer::new(4);
    let (ret_p, mut ret_c) = rtrb::RingBuffer::new(4);
    d.connect(req_c, ret_p);
    // Prepared off the cycle: a control loop with new parameters.
    let heavier = p.params.with("m_K", m_k).unwrap();
    let new_ctrl =
        Box::new(rf_control::ControlLoop::new(heavier, p.ctrl, &p.traj, p.observer_delay).unwrap());
    req_p.push(Request::Swap(new_ctrl)).ok().unwrap();
    let n = p.traj.len() as u64;
    let (_, allocs) = count_allocations(|| {
        let mut t = 0u64;
        for c in 0..(n + 500) {
            t += 3_000_000;
            if c == n / 2 {
                d.engine.request_stop(StopReason::Command);
            }
            d.cycle(t, 1000, 0);
        }
    });
    assert_eq!(allocs, 0, "{allocs} allocations in {} cycles", n + 500);
    assert_eq!(
        d.engine.state(),
        RunState::Done,
        "{:?} {:?}",
        d.engine.stop_reason(),
        d.engine.counters()
    );
    assert_eq!(d.engine.counters().param_swaps, 1);
    assert_eq!(d.engine.counters().control_errors, 0);
    assert!(
        ret_c.pop().is_ok(),
        "the old control loop is handed back for dropping"
    );
}

#[test]
fn sim_cycles_allocate_nothing() {
    sim_cycles_allocate_nothing_with("noalloc-sim", "", 8.0);
}

#[test]
fn sim_cycles_with_the_kalman_observer_allocate_nothing() {
    sim_cycles_allocate_nothing_with("noalloc-kalman", KALMAN_RIG, 8.0);
}

#[test]
fn sim_cycles_with_the_modal_kalman_observer_and_truth_plant_allocate_nothing() {
    sim_cycles_allocate_nothing_with(
        "noalloc-modal",
        MODAL_TRUTH,
        // The plant's own cage mass: a larger mismatch destabilises this
        // loop on the truth plant (in rf_control::simulate too).
        6.0,
    );
}

#[test]
fn udp_cycles_allocate_nothing_even_with_faults() {
    let extra = "[io]\nbackend = \"udp\"\n[udp]\nbind = \"127.0.0.1:47310\"\npeer = \"127.0.0.1:47311\"\n[safety]\nmax_bad_cycles = 50\n";
    let (_dir, cfg) = first_move("noalloc-udp", extra);
    let p = cfg.prepare().unwrap();
    let plant = SimPlant::new(
        p.params,
        0.0,
        p.traj.x[0][0],
        4,
        p.sim.sensors,
        0,
        0,
        p.ctrl.ts,
    )
    .unwrap();
    let faults = vec![
        Fault {
            kind: FaultKind::Drop,
            at: 100,
            count: 3,
        },
        Fault {
            kind: FaultKind::Nan,
            at: 200,
            count: 1,
        },
        Fault {
            kind: FaultKind::Crc,
            at: 300,
            count: 1,
        },
        Fault {
            kind: FaultKind::Replay,
            at: 400,
            count: 1,
        },
        Fault {
            kind: FaultKind::Burst(4),
            at: 500,
            count: 1,
        },
    ];
    let (mut d, _consumer) = Daemon::new(&cfg, &p, Arc::new(Shared::new())).unwrap();
    let peer = std::thread::spawn(move || {
        rackfeederd::peer::run(PeerConfig {
            bind: p.peer,
            daemon: p.bind,
            plant,
            ts: 0.003,
            v_S_max: 3.0,
            v_K_max: 2.5,
            faults,
            idle_timeout: Duration::from_millis(500),
            max_duration: Duration::from_secs(30),
            orders_socket: None,
        })
        .unwrap()
    });
    std::thread::sleep(Duration::from_millis(30));
    let (_, allocs) = count_allocations(|| {
        let mut t = rackfeederd::rt::now_ns();
        for _ in 0..800 {
            t += 3_000_000;
            rackfeederd::rt::sleep_until(t);
            d.cycle(t, 0, 0);
        }
    });
    assert_eq!(allocs, 0, "{allocs} allocations in the UDP cycles");
    let u = d.backend.udp_counters();
    assert!(
        u.bad_crc >= 1 && u.out_of_sequence >= 1 && u.superseded >= 3,
        "{u:?}"
    );
    let rep = peer.join().unwrap();
    assert_eq!(rep.out_of_limit_commands, 0);
    assert_eq!(rep.non_finite_commands, 0);
}

#[test]
fn open_loop_command_cycles_allocate_nothing() {
    let dir = tmpdir("noalloc-commands");
    let mut csv = String::from("t,v_S,v_K\n");
    for k in 0..400 {
        let v = if k < 200 { 0.1 } else { 0.0 };
        csv.push_str(&format!("{},{v},{}\n", k as f64 * 0.003, -v / 2.0));
    }
    std::fs::write(dir.join("cmds.csv"), csv).unwrap();
    let cfg = config(
        "[trajectory]\nsource = \"commands\"\ncsv = \"cmds.csv\"\n\
         [plant]\nkind = \"truth\"\nmodes = 3\nnoise = true\n",
        &dir,
    );
    let p = cfg.prepare().unwrap();
    let (mut d, _consumer) = Daemon::new(&cfg, &p, Arc::new(Shared::new())).unwrap();
    let (_, allocs) = count_allocations(|| {
        let mut t = 0u64;
        for _ in 0..600 {
            t += 3_000_000;
            d.cycle(t, 1000, 0);
        }
    });
    assert_eq!(allocs, 0, "{allocs} allocations in 600 open-loop cycles");
    assert_eq!(d.engine.state(), RunState::Done);
    assert_eq!(d.engine.counters().bad_cycles, 0);
}

/// Orders: plans appended while a move runs, started and finished, one
/// cancelled and its successor's stale plan dropped, the payload going to
/// the controller and the sim plant, with the Kalman observer on the rig's
/// sensors; the plans are made off the cycle (before counting).
#[test]
fn order_cycles_allocate_nothing_while_orders_are_appended_started_and_finished() {
    order_cycles_allocate_nothing_with("noalloc-orders", KALMAN_RIG);
}

#[test]
fn order_cycles_with_the_modal_kalman_observer_and_truth_plant_allocate_nothing() {
    order_cycles_allocate_nothing_with("noalloc-orders-modal", MODAL_TRUTH);
}

/// The same with the online adaptation on: each order's payload is the
/// prior of its move, each move's window closes within its segment.
#[test]
fn order_cycles_with_online_adaptation_allocate_nothing() {
    let sections = format!("{MODAL_TRUTH}[controller.adaptation]\nenabled = true\n");
    order_cycles_allocate_nothing_with("noalloc-orders-adaptive", &sections);
}

/// The same with the drive-lag estimate on as well, on a plant with a
/// slower carriage drive (its lags reach the model between the orders'
/// moves), and the orders' payloads weighted as announced.
#[test]
fn order_cycles_with_drive_lag_estimate_allocate_nothing() {
    let sections = format!(
        "{MODAL_TRUTH}[controller.adaptation]\nenabled = true\nannounced_weight_factor = 30.0\n\
         [controller.drive_lag]\nenabled = true\n[plant_params]\nT_1y = 0.024\n"
    );
    order_cycles_allocate_nothing_with("noalloc-orders-drive-lag", &sections);
}

fn order_cycles_allocate_nothing_with(name: &str, sections: &str) {
    use rackfeederd::orders::{plan, Event, MoveRequest};
    let dir = tmpdir(name);
    let cfg = config(
        &format!(
            "[trajectory]\nsource = \"waypoints\"\nwaypoints = [[0.5, 0.6]]\ndwell = 0.1\n\
             {sections}\n[orders]\nenabled = true\ndwell_s = 0.3\n"
        ),
        &dir,
    );
    let p = cfg.prepare().unwrap();
    let (mut d, _consumer) = Daemon::new(&cfg, &p, Arc::new(Shared::new())).unwrap();
    let (mut req_p, req_c) = rtrb::RingBuffer::new(8);
    let (ret_p, mut ret_c) = rtrb::RingBuffer::new(32);
    d.connect(req_c, ret_p);
    let (mut plan_p, plan_c) = rtrb::RingBuffer::new(16);
    let (ev_p, mut ev_c) = rtrb::RingBuffer::new(256);
    d.connect_orders(plan_c, ev_p);
    let req = |from: [f64; 2], to: [f64; 2], kg: f64| MoveRequest {
        from,
        to,
        payload_kg: kg,
        limits: rf_traj::Limits::PAPER,
        dwell_s: 0.3,
    };
    let (a, b, c, e) = ([0.5, 0.6], [0.8, 0.9], [0.6, 0.5], [0.3, 0.7]);
    // 1: a→b, 2: b→c (3 kg), 3: c→e (cancelled), 4: e→a (stale once 3 is
    // cancelled), 5: c→a (the replan of 4, 6 kg).
    let plans = [
        plan(1, 0, &req(a, b, 0.0), &p.params, &p.ctrl, p.observer_delay).unwrap(),
        plan(2, 1, &req(b, c, 3.0), &p.params, &p.ctrl, p.observer_delay).unwrap(),
        plan(3, 2, &req(c, e, 0.0), &p.params, &p.ctrl, p.observer_delay).unwrap(),
        plan(4, 3, &req(e, a, 0.0), &p.params, &p.ctrl, p.observer_delay).unwrap(),
        plan(5, 2, &req(c, a, 6.0), &p.params, &p.ctrl, p.observer_delay).unwrap(),
    ];
    let mut plans = plans.into_iter();
    let mut t = 0u64;
    for _ in 0..50 {
        t += 3_000_000;
        d.cycle(t, 1000, 0);
    }
    assert_eq!(d.engine.state(), RunState::Idle);
    plan_p.push(plans.next().unwrap()).ok().unwrap();
    let (_, allocs) = count_allocations(|| {
        for cyc in 0..2500 {
            t += 3_000_000;
            if cyc == 100 {
                // While the first move runs.
                plan_p.push(plans.next().unwrap()).ok().unwrap();
                plan_p.push(plans.next().unwrap()).ok().unwrap();
                plan_p.push(plans.next().unwrap()).ok().unwrap();
                req_p.push(Request::Cancel(3)).ok().unwrap();
                plan_p.push(plans.next().unwrap()).ok().unwrap();
            }
            d.cycle(t, 1000, 0);
        }
    });
    assert_eq!(allocs, 0, "{allocs} allocations in 2500 cycles with orders");
    assert_eq!(d.engine.state(), RunState::Idle);
    assert_eq!(d.engine.counters().control_errors, 0);
    let mut seen = Vec::new();
    while let Ok(ev) = ev_c.pop() {
        match ev {
            Event::Started { seq, .. } => seen.push(format!("start {seq}")),
            Event::Done { seq, figures, .. } => {
                assert!(figures.abs_e_y_settled < 2e-4, "{figures:?}");
                seen.push(format!("done {seq}"))
            }
            Event::Cancelled { seq } => seen.push(format!("cancelled {seq}")),
            Event::Superseded { seq } => seen.push(format!("superseded {seq}")),
            Event::State { to, .. } => seen.push(to.name().to_string()),
            other => panic!("unexpected {other:?}"),
        }
    }
    assert_eq!(
        seen,
        [
            "start 1",
            "running",
            "done 1",
            "start 2",
            "done 2",
            "cancelled 3",
            "superseded 4",
            "start 5",
            "done 5",
            "idle"
        ]
        .map(String::from)
        .to_vec(),
    );
    // Every plan handed back for dropping off the cycle.
    let mut back = 0;
    while ret_c.pop().is_ok() {
        back += 1;
    }
    assert_eq!(back, 5);
    // The last order's payload is in the controller's model (with
    // adaptation: as the prior, plus the correction learned since).
    let m = d.engine.control_loop().controller().params().m_K;
    match d.engine.control_loop().adapter() {
        None => assert_eq!(m, p.params.m_K + 6.0),
        Some(a) => {
            let (accepted, fallbacks) = a.counts();
            assert_eq!(accepted + fallbacks, 3, "one window per order run");
            assert_eq!(m, a.applied_m_K());
        }
    }
    // With the drive-lag estimate, its lags are the model's (kept through
    // the orders' new plans).
    if let Some(l) = d.engine.control_loop().drive_lag() {
        let model = d.engine.control_loop().controller().params();
        assert!(l.updates() >= 1, "{l:?}");
        assert_eq!((model.T_1y, model.T_1x), l.applied());
    }
}

/// The online adaptation on (row 3d on the truth plant with a heavier
/// cage), two paper moves run to the end: the first move's window closes
/// and its estimate updates the model inside the counted cycles.
#[test]
fn sim_cycles_with_online_adaptation_allocate_nothing() {
    let d = adaptive_cycles_allocate_nothing("noalloc-adaptive", "", "");
    assert!(d.engine.control_loop().drive_lag().is_none());
}

/// The same with the drive-lag estimate on, on a plant with a slower
/// carriage drive: the model's lags change after the first move, inside the
/// counted cycles.
#[test]
#[allow(non_snake_case)]
fn sim_cycles_with_drive_lag_estimate_allocate_nothing() {
    let d = adaptive_cycles_allocate_nothing(
        "noalloc-drive-lag",
        "[controller.drive_lag]\nenabled = true\n",
        "T_1y = 0.024\n",
    );
    let l = d.engine.control_loop().drive_lag().unwrap();
    assert!(l.updates() >= 1, "{l:?}");
    let T_1y = d.engine.control_loop().controller().params().T_1y;
    assert!(T_1y == l.applied().0 && T_1y > 0.02, "model T_1y {T_1y}");
}

/// Row 3d with adaptation (plus `sections`) on the truth plant with a
/// heavier cage (plus `plant_params`), two paper moves run to the end under
/// the counting allocator; both moves' m_K estimates are accepted.
fn adaptive_cycles_allocate_nothing(name: &str, sections: &str, plant_params: &str) -> Daemon {
    let dir = tmpdir(name);
    let extra = format!(
        "[controller]\npreset = \"robust\"\n[controller.adaptation]\nenabled = true\n\
         {sections}[plant]\nkind = \"truth\"\nmodes = 3\nnoise = true\ndelay_steps = 1\n\
         [plant_params]\nm_K = 9.0\n{plant_params}"
    );
    let cfg = config(
        &first_move_toml(&extra).replace("moves = 1", "moves = 2"),
        &dir,
    );
    let p = cfg.prepare().unwrap();
    let (mut d, _consumer) = Daemon::new(&cfg, &p, Arc::new(Shared::new())).unwrap();
    let n = p.traj.len() as u64;
    let (_, allocs) = count_allocations(|| {
        let mut t = 0u64;
        for _ in 0..(n + 100) {
            t += 3_000_000;
            d.cycle(t, 1000, 0);
        }
    });
    assert_eq!(allocs, 0, "{allocs} allocations in {} cycles", n + 100);
    assert_eq!(d.engine.state(), RunState::Done);
    let a = d.engine.control_loop().adapter().unwrap();
    assert_eq!(a.counts().0, 2, "both moves' estimates accepted");
    let m = d.engine.control_loop().controller().params().m_K;
    assert!(m > p.params.m_K && m == a.applied_m_K(), "model m_K {m}");
    d
}
