//! Shared helpers of the benchmarks.

// ---- mpc-core: fixtures and flop counts of the MPC-step benchmarks ----

#[path = "../crates/mpc-core/tests/common/two_mass.rs"]
mod two_mass;

pub mod mpc {
    //! Fixtures of `benches/mpc_step.rs` and `benches/latency_budget.rs`:
    //! an n = 4 prediction model (a velocity-driven carriage with one elastic
    //! mode whose frequency and coupling vary with a scheduling parameter κ,
    //! Euler-discretised with t_s = 3 ms), LTI or LPV, with or without input
    //! bounds and Armijo, and the floating-point operation count of a step.

    use std::time::{Duration, Instant};

    use mpc_core::{ArmijoConfig, BoundTreatment, LtvModel, MpcConfig, StepInfo, TerminalMpc};
    use nalgebra::{Matrix4, Vector4};

    /// Sampling time of the fixtures \[s\].
    pub const TS: f64 = 0.003;
    /// Number of distinct model variants cycled through (so that every step
    /// sees new matrices).
    pub const VARIANTS: usize = 8;

    /// Euler discretisation (42) of the κ-scheduled test plant (mpc-core's
    /// test fixture, the same file).
    pub use super::two_mass::two_mass as plant;

    /// One benchmark case.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub struct Case {
        /// Horizon M.
        pub m: usize,
        /// New (A_i, b_i) at every stage (LPV) instead of one (A, b) (LTI).
        pub lpv: bool,
        /// Input bounds active (the penalty row of (40)-(41) is used).
        pub penalty: bool,
        /// Armijo backtracking on.
        pub armijo: bool,
        /// The same bounds as `penalty`, as hard bounds (`BoundTreatment::ActiveSet`).
        pub hard: bool,
    }

    impl Case {
        /// The LTI case with hard bounds (active set) at horizon `m`.
        pub fn active_set(m: usize) -> Case {
            Case {
                m,
                lpv: false,
                penalty: false,
                armijo: false,
                hard: true,
            }
        }

        /// `lti_plain`, `lpv_penalty_armijo`, `lti_active_set`, ...
        pub fn name(&self) -> String {
            let mut s = String::from(if self.lpv { "lpv" } else { "lti" });
            if self.hard {
                s.push_str("_active_set");
            } else if !self.penalty && !self.armijo {
                s.push_str("_plain");
            }
            if self.penalty {
                s.push_str("_penalty");
            }
            if self.armijo {
                s.push_str("_armijo");
            }
            s
        }

        /// All combinations for the given horizons.
        pub fn all(horizons: &[usize]) -> Vec<Case> {
            let mut v = vec![];
            for &m in horizons {
                for lpv in [false, true] {
                    for (penalty, armijo) in
                        [(false, false), (true, false), (false, true), (true, true)]
                    {
                        v.push(Case {
                            m,
                            lpv,
                            penalty,
                            armijo,
                            hard: false,
                        });
                    }
                }
            }
            v
        }
    }

    /// Floating-point operations (additions, multiplications, divisions,
    /// square roots; comparisons not counted) of one step of `case` with
    /// n = 4 and one Gauss-Newton iteration, given the Armijo `trials` and
    /// the number of inputs `violations` outside the bounds, counted from the
    /// kernels of mpc-core. Per stage: S += c cᵀ 2n²; J u 2n; Δu = −Jᵀλ 2n;
    /// v += ηΔu 2; LTI: c ← A c and d ← A d 2(2n² − n); LTV: P b_i 2n² − n
    /// and P ← P A_i 2n³ − n². (No separate forward pass for linear models:
    /// φ_M = A^M x_0 + J u or P x_0 + J u.)
    ///
    /// With hard bounds (`case.hard`) `trials` is the number of active-set
    /// passes and the count is the estimate of the crate docs ("Bounds"):
    /// the initial S_F 2n²M, per pass 2nM + n³/3 + 4n², J Δu 2nM.
    pub fn flops(case: Case, trials: u32, violations: usize) -> u64 {
        if case.hard {
            let (n, m) = (4u64, case.m as u64);
            let plain = Case {
                hard: false,
                ..case
            };
            let passes = u64::from(trials);
            return flops(plain, 0, 0)
                + 2 * n * n * m
                + passes * (2 * n * m + n * n * n / 3 + 4 * n * n)
                + 2 * n * m;
        }
        let n = 4u64;
        let m = case.m as u64;
        let d = if case.penalty { n + 1 } else { n };
        let mut per_stage = 2 * n * n + 2 * n + 2 * n + 2;
        per_stage += if case.lpv {
            (2 * n * n - n) + (2 * n * n * n - n * n)
        } else {
            2 * (2 * n * n - n)
        };
        let mut f = m * per_stage;
        if case.lpv {
            f += 2 * n * n; // P x_0 + J u
        } else {
            f += n; // A^M x_0 + J u
        }
        // e and the cost (3n + 2), μI + S (d), Cholesky (≈ d³/3 + d² + 2d),
        // two triangular solves (2d²), S λ (2d²), slope and |Δu|² (4d).
        f += 3 * n + 2 + d + (d * d * d) / 3 + d * d + 2 * d + 2 * d * d + 2 * d * d + 4 * d;
        if case.penalty {
            // z at u and ∂z/∂u (3 + 3 per stage), J ∂z/∂uᵀ and |∂z/∂u|² for
            // the violators, the extra row of Δu (2 per stage).
            f += m * (3 + 3 + 2) + violations as u64 * (2 * n + 2);
        }
        // Each trial: e − η S λ and the cost (4n + 2), z at v + ηΔu (5 per stage).
        let per_trial = 4 * n + 2 + if case.penalty { 5 * m } else { 0 };
        f += u64::from(trials.max(1)) * per_trial;
        f
    }

    /// A model, a controller and the inputs of one case.
    pub struct Fixture {
        /// The case.
        pub case: Case,
        /// The prediction model, rewritten by [`Fixture::update`].
        pub model: LtvModel<4>,
        /// The controller.
        pub mpc: TerminalMpc<4>,
        /// Measured state.
        pub x0: Vector4<f64>,
        /// Desired terminal state.
        pub x_d: Vector4<f64>,
        /// Initial input vector (overshoots the bounds in penalty cases).
        pub u_init: Vec<f64>,
        /// Output buffer.
        pub v: Vec<f64>,
        /// Inputs of `u_init` outside the bounds.
        pub violations: usize,
        a: Vec<Matrix4<f64>>,
        b: Vec<Vector4<f64>>,
        k: usize,
    }

    impl Fixture {
        /// Builds the case (allocates; not part of any measurement).
        pub fn new(case: Case) -> Self {
            let m = case.m;
            let stages = if case.lpv { m } else { 1 };
            let (mut a, mut b) = (vec![], vec![]);
            for j in 0..VARIANTS {
                for i in 0..stages {
                    let kappa = ((j * 7 + i) % 101) as f64 / 100.0;
                    let (aa, bb) = plant(kappa, TS);
                    a.push(aa);
                    b.push(bb);
                }
            }
            let x0 = Vector4::new(0.0, 0.001, 0.2, -0.1);
            let x_d = Vector4::new(0.05 * m as f64 * TS, 0.0, 0.0, 0.0);
            // The unconstrained solution from u = 0 (variant 0).
            let mut model = LtvModel::<4>::new(m).expect("model");
            if case.lpv {
                for i in 0..m {
                    model.set_stage(i, &a[i], &b[i]).expect("stage");
                }
            } else {
                model.set_all(&a[0], &b[0]);
            }
            let mut free = TerminalMpc::<4>::new(m, MpcConfig::default()).expect("mpc");
            let mut u_free = vec![0.0; m];
            free.step(&model, &x0, &vec![0.0; m], &x_d, &mut u_free)
                .expect("unconstrained step");
            let peak = u_free.iter().fold(0.0_f64, |p, x| p.max(x.abs()));
            let bound = 0.9 * peak;
            let mut cfg = MpcConfig::default();
            let mut u_init = vec![0.0; m];
            let mut violations = 0;
            if case.penalty || case.hard {
                cfg.u_min = Some(-bound);
                cfg.u_max = Some(bound);
                cfg.penalty_weight = 10.0;
                u_init.copy_from_slice(&u_free);
                violations = u_free.iter().filter(|x| x.abs() > bound).count();
            }
            if case.armijo {
                cfg.armijo = Some(ArmijoConfig::default());
            }
            if case.hard {
                cfg.bounds = BoundTreatment::ActiveSet;
            }
            Self {
                case,
                model,
                mpc: TerminalMpc::new(m, cfg).expect("mpc"),
                x0,
                x_d,
                u_init,
                v: vec![0.0; m],
                violations,
                a,
                b,
                k: 0,
            }
        }

        /// Writes the next variant into the model: `set_all` (LTI) or
        /// `set_stage` for every stage (LPV). Not part of the timed call.
        #[inline]
        pub fn update(&mut self) {
            self.k = (self.k + 1) % VARIANTS;
            if self.case.lpv {
                let m = self.case.m;
                let base = self.k * m;
                for i in 0..m {
                    let _ = self
                        .model
                        .set_stage(i, &self.a[base + i], &self.b[base + i]);
                }
            } else {
                self.model.set_all(&self.a[self.k], &self.b[self.k]);
            }
        }

        /// The hot call: one MPC step.
        #[inline]
        pub fn step(&mut self) -> StepInfo {
            self.mpc
                .step(&self.model, &self.x0, &self.u_init, &self.x_d, &mut self.v)
                .expect("step")
        }

        /// `update()` then a timed `step()`; returns the step's duration.
        #[inline]
        pub fn timed_step(&mut self) -> (Duration, StepInfo) {
            self.update();
            let t = Instant::now();
            let info = std::hint::black_box(self.step());
            (t.elapsed(), info)
        }
    }

    /// The cost of an `Instant::now()` / `elapsed()` pair (included in every
    /// per-call timing), median of 10 000.
    pub fn timer_overhead() -> Duration {
        let mut d: Vec<Duration> = (0..10_000)
            .map(|_| {
                let t = Instant::now();
                std::hint::black_box(());
                t.elapsed()
            })
            .collect();
        d.sort();
        d[d.len() / 2]
    }
}

// ---- rf-control: fixtures of the closed-loop benchmarks ----

pub mod closed_loop {
    //! Fixtures of `benches/closed_loop.rs`: the paper scenario with
    //! `lab_rig` and a controller/plant pair positioned at a sample.

    use criterion::measurement::WallTime;
    use criterion::{BatchSize, BenchmarkGroup};
    use rf_control::{
        Controller, ControllerConfig, ObserverKind, PlantKind, SimConfig, StateMeasurement,
    };
    use rf_model::plant::{DesignPlant, Plant};
    use rf_model::truth::{TruthConfig, TruthPlant};
    use rf_model::Params;
    use rf_traj::Trajectory;
    use std::hint::black_box;

    /// The paper scenario at t_s = 3 ms.
    pub fn paper() -> (Params, Trajectory) {
        let p = Params::lab_rig();
        let traj = rf_traj::paper_scenario(p.l, rf_model::TS_DEFAULT).expect("paper scenario");
        (p, traj)
    }

    /// The true state of a design plant as a measurement.
    pub fn measure(plant: &DesignPlant) -> StateMeasurement {
        let s = plant.state();
        StateMeasurement::from_plant(&s)
    }

    /// A controller and a plant run in closed loop up to sample `k`.
    pub fn at_sample(cfg: ControllerConfig, k: usize) -> (Controller, DesignPlant, Trajectory) {
        let (p, traj) = paper();
        let mut ctrl = Controller::new(p, cfg, &traj).expect("controller");
        let mut plant = DesignPlant::new(p, 0.0, traj.x[0][0], 4).expect("plant");
        for i in 0..k {
            let c = ctrl.cycle(i, &measure(&plant)).expect("cycle");
            plant
                .step(c.v_S, c.v_K, rf_model::TS_DEFAULT)
                .expect("step");
        }
        (ctrl, plant, traj)
    }

    /// Times one `Controller::cycle` under `name`: the controller `cfg` and the
    /// design plant run in closed loop up to sample `k`, each iteration on a
    /// fresh clone of the controller at that sample.
    pub fn bench_cycle(
        g: &mut BenchmarkGroup<'_, WallTime>,
        name: &str,
        cfg: ControllerConfig,
        k: usize,
    ) {
        let (ctrl, plant, _) = at_sample(cfg, k);
        let m = measure(&plant);
        g.bench_function(name, |b| {
            b.iter_batched_ref(
                || ctrl.clone(),
                |ctrl| black_box(ctrl.cycle(black_box(k), black_box(&m)).expect("cycle")),
                BatchSize::SmallInput,
            )
        });
    }

    /// The control loop `cfg` (rig sensors: y_S, x_K, the gauge = v_1) on
    /// the paper scenario with `lab_rig`, in closed loop with a design plant
    /// whose cage is `m_K_plant` \[kg\], up to sample `k`; the loop and the
    /// sensor input of sample `k`.
    #[allow(non_snake_case)]
    pub fn loop_at_sample(
        cfg: ControllerConfig,
        m_K_plant: f64,
        k: usize,
    ) -> (rf_control::ControlLoop, rf_control::Input) {
        let (p, traj) = paper();
        let mut ctrl = rf_control::ControlLoop::new(p, cfg, &traj, 0).expect("control loop");
        let pp = p.with("m_K", m_K_plant).expect("plant params");
        let mut plant = DesignPlant::new(pp, 0.0, traj.x[0][0], 4).expect("plant");
        let input = |plant: &DesignPlant, i: usize| {
            let s = plant.state();
            rf_control::Input::Sensors(rf_control::Measurement {
                y_S: s.y_S,
                x_K: s.x_K,
                v_1_gauge: s.v_1,
                t: traj.t[i],
            })
        };
        for i in 0..k {
            let c = ctrl.cycle(i, &input(&plant, i)).expect("cycle");
            plant
                .step(c.v_S, c.v_K, rf_model::TS_DEFAULT)
                .expect("step");
        }
        let m = input(&plant, k);
        (ctrl, m)
    }

    /// The controller of the truth-plant runs: the modal Kalman observer
    /// and the energy-consistent cage inertia.
    pub fn modal_kalman() -> ControllerConfig {
        ControllerConfig {
            observer: ObserverKind::KalmanModal,
            cage_inertia: rf_model::CageInertia::FromEnergy,
            ..ControllerConfig::default()
        }
    }

    /// The truth plant with `modes` Ritz functions (default sub-steps), rig
    /// noise and a one-sample delay.
    pub fn truth_sim(modes: usize) -> SimConfig {
        SimConfig {
            plant: PlantKind::Truth(truth_config(modes)),
            rig_noise: true,
            delay_steps: 1,
            ..SimConfig::default()
        }
    }

    /// The default truth-plant configuration with `modes` Ritz functions.
    pub fn truth_config(modes: usize) -> TruthConfig {
        TruthConfig {
            modes,
            ..TruthConfig::default()
        }
    }

    /// Sub-steps of the original integrator per 3 ms (its default minimum).
    pub const REFERENCE_SUBSTEPS: usize = 10;

    /// The truth plant at the start of the paper scenario: the default plant
    /// (`reference = false`: polynomial coefficients, the integrator and
    /// sub-steps of `TruthPlant::integrator_for`), or the original
    /// integrator (`reference = true`: quadrature at every stage, RK4 with
    /// at least [`REFERENCE_SUBSTEPS`] sub-steps and the guard's).
    pub fn truth_plant(modes: usize, reference: bool) -> TruthPlant {
        let (p, traj) = paper();
        let mut cfg = truth_config(modes);
        if reference {
            cfg.substeps = REFERENCE_SUBSTEPS;
        }
        let mut plant = TruthPlant::new(p, cfg, traj.y[0][0], traj.x[0][0]).expect("truth plant");
        plant.set_reference_evaluation(reference);
        plant
    }
}
