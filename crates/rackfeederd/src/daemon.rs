//! The daemon: the per-cycle function [`Daemon::cycle`] (read → control →
//! write → telemetry, allocation-free) and the periodic loop [`run`].

use crate::config::{BackendKind, DaemonConfig, Prepared};
use crate::engine::{Engine, EngineCounters, Output, Reading, RunState, StopReason};
use crate::orders::{Event, OrderRunner, Segment};
use crate::rt;
pub use crate::shared::{Request, Retired, Shared};
use crate::sim::SimPlant;
use crate::state::AdaptState;
use crate::telemetry::{self, Record};
use crate::udp::{UdpBackend, UdpCounters};
use rf_control::drive_lag::LagEstimate;
use rf_control::ControlLoop;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::Arc;
use std::time::Duration;

/// The I/O backend.
pub enum Backend {
    Sim(Box<SimPlant>),
    Udp(Box<UdpBackend>),
}

impl Backend {
    fn read(&mut self) -> Reading {
        match self {
            Backend::Sim(s) => s.read(),
            Backend::Udp(u) => u.read(),
        }
    }
    /// The payload the plant now carries \[kg\] (sim: the plant's cage
    /// mass; udp: the machine carries it, nothing to do).
    fn set_payload(&mut self, payload_kg: f64) {
        if let Backend::Sim(s) = self {
            s.set_payload(payload_kg);
        }
    }
    fn write(&mut self, o: &Output, now: u64) {
        match self {
            Backend::Sim(s) => s.write(o.v_S, o.v_K),
            Backend::Udp(u) => u.write(o.v_S, o.v_K, o.state as u8, o.flags, now),
        }
    }
    /// The UDP counters (zero for sim).
    pub fn udp_counters(&self) -> UdpCounters {
        match self {
            Backend::Sim(_) => UdpCounters::default(),
            Backend::Udp(u) => *u.counters(),
        }
    }
    /// The UDP local address, if any.
    pub fn udp_local_addr(&self) -> Option<std::net::SocketAddr> {
        match self {
            Backend::Sim(_) => None,
            Backend::Udp(u) => u.local_addr().ok(),
        }
    }
}

/// Everything one cycle touches.
pub struct Daemon {
    pub engine: Engine,
    pub backend: Backend,
    telemetry: rtrb::Producer<Record>,
    requests: Option<rtrb::Consumer<Request>>,
    retired: Option<rtrb::Producer<Retired>>,
    /// The order queue (orders mode).
    orders: Option<OrderRunner>,
    pending_swap: Option<Box<ControlLoop>>,
    pub shared: Arc<Shared>,
    ts: f64,
    cycle_no: u64,
    dropped: u64,
}

impl Daemon {
    /// Builds the engine and backend from a prepared config. Returns the
    /// daemon and the telemetry consumer.
    pub fn new(
        cfg: &DaemonConfig,
        p: &Prepared,
        shared: Arc<Shared>,
    ) -> Result<(Self, rtrb::Consumer<Record>), String> {
        let ctrl = ControlLoop::new(p.params, p.ctrl, &p.traj, p.observer_delay)
            .map_err(|e| e.to_string())?;
        let full_state = p.ctrl.observer == rf_control::ObserverKind::State;
        let mut engine = Engine::new(ctrl, cfg.safety);
        if let Some(c) = &p.commands {
            engine.set_commands(c.clone())?;
        }
        if cfg.orders.enabled {
            engine.set_orders_mode();
        } else if cfg.run.autostart {
            engine.start();
        }
        let backend = match cfg.io.backend {
            BackendKind::Sim => Backend::Sim(Box::new(SimPlant::of_config(p)?)),
            BackendKind::Udp => Backend::Udp(Box::new(
                UdpBackend::new(
                    p.bind,
                    p.peer,
                    p.params.l,
                    cfg.udp.max_frame_age,
                    full_state,
                )
                .map_err(|e| format!("udp.bind = {}: {e}", p.bind))?,
            )),
        };
        let (prod, cons) = rtrb::RingBuffer::new(cfg.telemetry.ring_capacity);
        Ok((
            Daemon {
                engine,
                backend,
                telemetry: prod,
                requests: None,
                retired: None,
                orders: None,
                pending_swap: None,
                shared,
                ts: p.ctrl.ts,
                cycle_no: 0,
                dropped: 0,
            },
            cons,
        ))
    }

    /// Connects the request ring (from the control socket) and the ring
    /// that returns replaced control loops for dropping off the RT thread.
    pub fn connect(&mut self, requests: rtrb::Consumer<Request>, retired: rtrb::Producer<Retired>) {
        self.requests = Some(requests);
        self.retired = Some(retired);
    }

    /// Connects the orders (orders mode): the ring of planned segments from
    /// the control thread and the ring of events back to it.
    pub fn connect_orders(
        &mut self,
        plans: rtrb::Consumer<Box<Segment>>,
        events: rtrb::Producer<Event>,
    ) {
        self.orders = Some(OrderRunner::new(plans, events, self.ts));
    }

    /// The order queue, if connected.
    pub fn orders(&self) -> Option<&OrderRunner> {
        self.orders.as_ref()
    }

    /// Cycles run so far.
    pub fn cycles(&self) -> u64 {
        self.cycle_no
    }

    /// Telemetry records dropped because the ring was full.
    pub fn telemetry_dropped(&self) -> u64 {
        self.dropped
    }

    fn handle_requests(&mut self) {
        let Some(req) = &mut self.requests else {
            return;
        };
        let mut displaced = None;
        while let Ok(r) = req.pop() {
            match r {
                Request::Start => {
                    // Orders start themselves; there is no trajectory to replay.
                    if !self.engine.orders_mode() {
                        self.engine.start();
                    }
                }
                Request::Cancel(seq) => {
                    if let Some(o) = &mut self.orders {
                        o.cancel(seq);
                    }
                }
                Request::Stop => self.engine.request_stop(StopReason::Command),
                Request::Reset => {
                    self.engine.reset();
                }
                Request::Swap(c) => {
                    // A newer pending swap replaces the older one.
                    if let Some(old) = self.pending_swap.replace(c) {
                        displaced = Some(old);
                        break;
                    }
                }
            }
        }
        if let Some(old) = displaced {
            self.retire(old);
        }
    }

    fn retire(&mut self, c: Box<ControlLoop>) {
        // A full ring cannot happen with the sizes used (one swap at a
        // time); it would leak rather than free on the real-time thread.
        crate::orders::runner::retire(&mut self.retired, Retired::Loop(c));
    }

    /// One cycle: requests → read → control → write → telemetry → status.
    /// `lateness_ns` is this wake-up's lateness, `missed` the deadlines
    /// missed since the previous cycle. Allocation-free, lock-free,
    /// non-blocking.
    pub fn cycle(&mut self, wake_ns: u64, lateness_ns: i64, missed: u32) -> Output {
        self.handle_requests();
        let mut swapped = false;
        if self.pending_swap.is_some() && self.engine.can_swap() {
            if let Some(new) = self.pending_swap.take() {
                let before = self.engine.counters().param_swaps;
                let old = self.engine.swap_controller(new);
                swapped = self.engine.counters().param_swaps > before;
                self.retire(old);
            }
        }
        if let Some(o) = &mut self.orders {
            if let Some(kg) =
                o.before_step(&mut self.engine, &mut self.retired, self.cycle_no, wake_ns)
            {
                self.backend.set_payload(kg);
            }
        }
        let reading = self.backend.read();
        // The model this cycle's command is computed with (an estimate
        // applied by this cycle shows from the next one, as in rf_control's
        // SimResult.m_K_model).
        let model = *self.engine.control_loop().controller().params();
        let mut out = self.engine.step(&reading, missed);
        if swapped {
            out.flags |= crate::engine::flags::PARAMS_SWAPPED;
        }
        if let Some(o) = &mut self.orders {
            o.after_step(&reading, &out, self.engine.stop_reason(), self.cycle_no);
        }
        let pos_y = if reading.actual[2].is_finite() {
            reading.actual[2]
        } else {
            out.est[0]
        };
        if pos_y.is_finite() && reading.actual[3].is_finite() {
            self.shared.pos_y.store(pos_y.to_bits(), Relaxed);
            self.shared
                .pos_x
                .store(reading.actual[3].to_bits(), Relaxed);
        }
        self.backend.write(&out, wake_ns);
        let done = rt::now_ns();
        let compute = done.saturating_sub(wake_ns);
        let s = &*self.shared;
        s.lateness.record(lateness_ns);
        s.compute.record(compute as i64);
        let rec = Record {
            cycle: self.cycle_no,
            t: self.cycle_no as f64 * self.ts,
            k: out.k,
            state: out.state as u8,
            y_Kd: out.y_Kd,
            x_Kd: out.x_Kd,
            y_S: reading.actual[0],
            v_1: reading.actual[1],
            y_K: reading.actual[2],
            x_K: reading.actual[3],
            v_S: out.v_S,
            v_K: out.v_K,
            u_d: out.u_d,
            lateness_ns,
            compute_ns: compute,
            missed,
            flags: out.flags,
            bad_run: 0,
            mono_ns: wake_ns,
            y_S_hat: out.est[0],
            v_1_hat: out.est[1],
            y_S_dot_hat: out.est[2],
            v_1_dot_hat: out.est[3],
            m_K_model: model.m_K,
            m_K_raw: self.m_K_raw(),
            E_model: model.E,
            adapt: AdaptState::of(self.engine.control_loop()) as u8,
            T_1y_model: model.T_1y,
            T_1x_model: model.T_1x,
        };
        if self.telemetry.push(rec).is_err() {
            self.dropped += 1;
        }
        self.cycle_no += 1;
        self.publish();
        out
    }

    /// The adaptation's last raw estimate \[kg\] (NaN before any, or off).
    fn m_K_raw(&self) -> f64 {
        let a = self.engine.control_loop().adapter();
        a.and_then(|a| a.last_estimate())
            .map_or(f64::NAN, |e| e.raw)
    }

    fn publish(&self) {
        let s = &*self.shared;
        let c = self.engine.counters();
        let ctrl = self.engine.control_loop();
        s.m_K_model
            .store(ctrl.controller().params().m_K.to_bits(), Relaxed);
        s.m_K_raw.store(self.m_K_raw().to_bits(), Relaxed);
        s.E_model
            .store(ctrl.controller().params().E.to_bits(), Relaxed);
        let e_raw = ctrl.adapter().and_then(|a| a.last_estimate());
        s.E_raw
            .store(e_raw.map_or(f64::NAN, |e| e.raw_E).to_bits(), Relaxed);
        s.adapt.store(AdaptState::of(ctrl) as u8, Relaxed);
        let (accepted, fallbacks) = ctrl.adapter().map_or((0, 0), |a| a.counts());
        s.adapt_accepted.store(accepted, Relaxed);
        s.adapt_fallbacks.store(fallbacks, Relaxed);
        let model = ctrl.controller().params();
        s.T_1y_model.store(model.T_1y.to_bits(), Relaxed);
        s.T_1x_model.store(model.T_1x.to_bits(), Relaxed);
        let lags = ctrl.drive_lag();
        let (y, x) = lags.map(|l| l.estimates()).unzip();
        s.T_1y_raw
            .store(y.map_or(f64::NAN, |e| e.raw).to_bits(), Relaxed);
        s.T_1x_raw
            .store(x.map_or(f64::NAN, |e| e.raw).to_bits(), Relaxed);
        let valid = |e: Option<LagEstimate>| u8::from(e.is_some_and(|e| e.valid));
        s.lags_valid.store(valid(y) | (valid(x) << 1), Relaxed);
        s.lag_updates
            .store(lags.map_or(0, |l| l.updates()), Relaxed);
        s.state.store(self.engine.state() as u8, Relaxed);
        s.reason.store(self.engine.stop_reason() as u8, Relaxed);
        s.cycles.store(self.cycle_no, Relaxed);
        s.k.store(self.engine.sample() as u64, Relaxed);
        s.bad_cycles.store(c.bad_cycles, Relaxed);
        s.non_finite.store(c.non_finite, Relaxed);
        s.implausible.store(c.implausible, Relaxed);
        s.control_errors.store(c.control_errors, Relaxed);
        s.deadline_misses.store(c.deadline_misses, Relaxed);
        s.limited.store(c.limited, Relaxed);
        s.param_swaps.store(c.param_swaps, Relaxed);
        s.params_pending
            .store(u64::from(self.pending_swap.is_some()), Relaxed);
        s.telemetry_dropped.store(self.dropped, Relaxed);
        if let Some(o) = &self.orders {
            s.order_seq.store(o.current(), Relaxed);
            s.events_dropped.store(o.events_dropped, Relaxed);
        }
        if let Backend::Udp(u) = &self.backend {
            let uc = u.counters();
            for (a, v) in [
                (&s.udp_missing, uc.missing),
                (&s.udp_late, uc.late),
                (&s.udp_bad_crc, uc.bad_crc),
                (&s.udp_bad_format, uc.bad_format),
                (&s.udp_out_of_sequence, uc.out_of_sequence),
                (&s.udp_restarts, uc.restarts),
                (&s.udp_resyncs, uc.resyncs),
                (&s.udp_superseded, uc.superseded),
                (&s.udp_foreign, uc.foreign),
            ] {
                a.store(v, Relaxed);
            }
        }
    }
}

/// How the loop is run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Run free (no sleeping, as fast as possible) instead of every period:
    /// only meaningful with the sim backend (lockstep), for tests.
    pub fast: bool,
    /// Skip SCHED_FIFO / mlockall / affinity.
    pub no_rt: bool,
    /// Stop (controlled) after this many cycles.
    pub max_cycles: Option<u64>,
    /// Stop (controlled) after this long.
    pub max_duration: Option<Duration>,
    /// Watch the SIGINT/SIGTERM flag (the binary installs the handlers).
    pub watch_signals: bool,
    /// Do not print the summary / warnings.
    pub quiet: bool,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct Summary {
    pub cycles: u64,
    pub final_state: RunState,
    pub stop_reason: StopReason,
    pub counters: EngineCounters,
    pub udp: UdpCounters,
    pub lateness_p50: u64,
    pub lateness_p99: u64,
    pub lateness_p999: u64,
    pub lateness_max: u64,
    pub compute_p50: u64,
    pub compute_p99: u64,
    pub compute_max: u64,
    pub telemetry_written: u64,
    pub telemetry_dropped: u64,
    pub max_abs_v_S: f64,
    pub max_abs_v_K: f64,
    pub all_commands_finite: bool,
    pub rt_warnings: Vec<String>,
}

impl Summary {
    /// The human-readable summary printed at exit.
    pub fn text(&self) -> String {
        let us = |ns: u64| ns as f64 / 1000.0;
        let c = &self.counters;
        let u = &self.udp;
        format!(
            "rackfeederd summary: {} cycles, final state {}, stop reason: {}\n\
             wake-up lateness [us]: p50 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1}\n\
             compute time     [us]: p50 {:.1}  p99 {:.1}  max {:.1}\n\
             deadline misses: {}\n\
             faults: bad cycles {} (max consecutive {}), non-finite {}, implausible {}, controller errors {}, limited commands {}\n\
             udp: missing {}, late {}, bad crc {}, bad format/version {}, out of sequence {}, peer restarts {}, sequence resyncs {}, burst-superseded {}, foreign {}\n\
             telemetry: {} records written, {} dropped; parameter swaps {}\n\
             commands: max |v_S| {:.4} m/s, max |v_K| {:.4} m/s, all finite: {}",
            self.cycles,
            self.final_state.name(),
            self.stop_reason.name(),
            us(self.lateness_p50),
            us(self.lateness_p99),
            us(self.lateness_p999),
            us(self.lateness_max),
            us(self.compute_p50),
            us(self.compute_p99),
            us(self.compute_max),
            c.deadline_misses,
            c.bad_cycles,
            c.max_consecutive_bad,
            c.non_finite,
            c.implausible,
            c.control_errors,
            c.limited,
            u.missing,
            u.late,
            u.bad_crc,
            u.bad_format,
            u.out_of_sequence,
            u.restarts,
            u.resyncs,
            u.superseded,
            u.foreign,
            self.telemetry_written,
            self.telemetry_dropped,
            c.param_swaps,
            self.max_abs_v_S,
            self.max_abs_v_K,
            self.all_commands_finite,
        )
    }
}

/// Validates `cfg`, runs the loop until done/faulted/stopped, flushes the
/// telemetry and returns the summary.
pub fn run(cfg: &DaemonConfig, opts: &RunOptions) -> Result<Summary, String> {
    let prepared = cfg.prepare().map_err(|e| e.to_string())?;
    let shared = Arc::new(Shared::new());
    let (mut d, consumer) = Daemon::new(cfg, &prepared, shared.clone())?;
    let drain = telemetry::spawn_drain(consumer, cfg.telemetry_path())
        .map_err(|e| format!("telemetry.path = {:?}: {e}", cfg.telemetry_path()))?;

    // The control socket (optional), on its own non-real-time thread.
    let mut control = None;
    if cfg.orders.enabled && cfg.socket_path().is_none() {
        return Err("orders.enabled = true needs control.socket (orders arrive there)".into());
    }
    if let Some(path) = cfg.socket_path() {
        let (req_p, req_c) = rtrb::RingBuffer::new(16 + cfg.orders.capacity);
        let cap = crate::orders::OrderBook::ring_capacity(&cfg.orders);
        let (ret_p, ret_c) = rtrb::RingBuffer::new(16 + cap);
        d.connect(req_c, ret_p);
        let book = cfg.orders.enabled.then(|| {
            let (plan_p, plan_c) = rtrb::RingBuffer::new(cap);
            let (ev_p, ev_c) = rtrb::RingBuffer::new(4 * cap + 64);
            d.connect_orders(plan_c, ev_p);
            crate::orders::OrderBook::new(
                cfg.orders,
                prepared.order_limits(),
                prepared.params,
                prepared.ctrl,
                prepared.observer_delay,
                (cfg.safety.y_min, cfg.safety.y_max),
                [prepared.traj.y[0][0], prepared.traj.x[0][0]],
                plan_p,
                ev_c,
            )
        });
        let ctx = crate::control::ControlContext {
            shared: shared.clone(),
            requests: req_p,
            retired: ret_c,
            ctrl_cfg: prepared.ctrl,
            observer_delay: prepared.observer_delay,
            traj: prepared.traj.clone(),
            base_dir: cfg.base_dir.clone(),
            orders: book,
            subscribers: 0,
        };
        control = Some(
            crate::control::spawn(&path, ctx)
                .map_err(|e| format!("control.socket = {}: {e}", path.display()))?,
        );
    }

    let mut warnings = Vec::new();
    if !opts.no_rt && !opts.fast {
        warnings = rt::apply(&rt::RtSettings {
            priority: cfg.rt.priority,
            cpu: cfg.rt.cpu,
            mlock: cfg.rt.mlock,
        });
        if !opts.quiet {
            for w in &warnings {
                eprintln!("rackfeederd: warning: {w}");
            }
        }
    }

    let period = cfg.rt.period_us * 1000;
    let spin = cfg.rt.spin_us * 1000;
    let start = rt::now_ns();
    let end_at = opts.max_duration.map(|d| start + d.as_nanos() as u64);
    let mut deadline = start + period;
    let mut missed = 0u32;
    let mut max_s = 0.0f64;
    let mut max_k = 0.0f64;
    let mut finite = true;
    let mut limit_hit = false;
    loop {
        let (wake, lateness) = if opts.fast {
            (rt::now_ns(), 0i64)
        } else {
            let w = rt::wait_until(deadline, spin);
            (w, w as i64 - deadline as i64)
        };
        let out = d.cycle(wake, lateness, missed);
        finite &= out.v_S.is_finite() && out.v_K.is_finite();
        max_s = max_s.max(out.v_S.abs());
        max_k = max_k.max(out.v_K.abs());

        if opts.watch_signals && rt::shutdown_requested() {
            d.engine.request_stop(StopReason::Signal);
        }
        if !limit_hit {
            let by_cycles = opts.max_cycles.is_some_and(|m| d.cycles() >= m);
            let by_time = end_at.is_some_and(|e| rt::now_ns() >= e);
            if by_cycles || by_time {
                limit_hit = true;
                d.engine.request_stop(StopReason::Limit);
            }
        }
        let st = d.engine.state();
        let signalled = opts.watch_signals && rt::shutdown_requested();
        let finished = match st {
            RunState::Done => cfg.run.exit_when_done || limit_hit || signalled,
            RunState::Faulted => cfg.run.exit_on_fault || limit_hit || signalled,
            RunState::Idle => {
                let emptied = cfg.orders.exit_when_empty
                    && d.orders().is_some_and(|o| o.started > 0 && o.is_empty());
                limit_hit || signalled || emptied
            }
            _ => false,
        };
        if finished {
            break;
        }
        if !opts.fast {
            deadline += period;
            let now = rt::now_ns();
            missed = 0;
            if now > deadline {
                // This cycle overran the next deadline: skip the lost periods.
                let behind = (now - deadline) / period + 1;
                missed = behind as u32;
                deadline += behind * period;
            }
        }
    }
    let counters = *d.engine.counters();
    let final_state = d.engine.state();
    let stop_reason = d.engine.stop_reason();
    let udp = d.backend.udp_counters();
    let cycles = d.cycles();
    let dropped = d.telemetry_dropped();
    drop(d); // drops the telemetry producer: the drain thread finishes.
    let rep = drain
        .join()
        .map_err(|_| "telemetry thread panicked".to_string())?;
    if let Some(c) = control {
        c.stop();
    }
    if rep.io_error {
        return Err("telemetry: write error".into());
    }
    let s = &shared;
    let summary = Summary {
        cycles,
        final_state,
        stop_reason,
        counters,
        udp,
        lateness_p50: s.lateness.quantile(0.5),
        lateness_p99: s.lateness.quantile(0.99),
        lateness_p999: s.lateness.quantile(0.999),
        lateness_max: s.lateness.max(),
        compute_p50: s.compute.quantile(0.5),
        compute_p99: s.compute.quantile(0.99),
        compute_max: s.compute.max(),
        telemetry_written: rep.written,
        telemetry_dropped: dropped,
        max_abs_v_S: max_s,
        max_abs_v_K: max_k,
        all_commands_finite: finite,
        rt_warnings: warnings,
    };
    if !opts.quiet {
        eprintln!("{}", summary.text());
    }
    Ok(summary)
}
