//! # qp-mpc: a tracking QP-MPC with hard input bounds
//!
//! The quadratic program of a linear time-varying model with one input,
//! written on the deviations from a reference: e_i = x_i − x_r,i and
//! δu_i = u_i − u_d,i, with
//!
//! ```text
//! min  Σ_{i<M} (e_i' Q e_i + r δu_i²) + e_M' P e_M
//! s.t. e_{i+1} = A_i e_i + b_i δu_i + w_i,   i = 0 … M−1,  e_0 given,
//!      lo_i ≤ δu_i ≤ hi_i,
//! ```
//!
//! w_i = A_i x_r,i + b_i u_d,i − x_r,i+1 (what the reference does not
//! explain through the model; the caller forms it). P is the terminal
//! weight, e.g. the solution of the discrete algebraic Riccati equation
//! (then, with no bound active, δu_0 is the stationary LQR law with the
//! exact preview of the finite window).
//!
//! The QP is kept sparse (states as variables; the KKT system is banded),
//! and solved by Clarabel, a pure-Rust interior-point solver. The crate
//! knows nothing of the system it controls.
//!
//! # Warm start
//! Clarabel is an interior-point method: it has no warm start (an IPM
//! starts from the central path, and a previous optimum on the boundary of
//! the box is a poor starting point for it). What is reused from cycle to
//! cycle is everything structural: the sparsity pattern, the symbolic
//! factorisation (the AMD ordering) and every buffer, through Clarabel's
//! data-updating interface.
//!
//! # Memory
//! [`TrackingQp::new`] builds the problem and the solver (all buffers,
//! the KKT system and its symbolic factorisation). [`TrackingQp::set_stage`],
//! [`TrackingQp::set_all`] and [`TrackingQp::set_terminal_weight`] write
//! into preallocated value arrays. [`TrackingQp::solve`] allocates nothing in
//! this crate; Clarabel's `solve` allocates once per call (its timers
//! rebuild a map of sub-timers), whatever the horizon, and once more on the
//! first call (`tests/alloc.rs` pins the count). [`Clone`] builds a new
//! solver (allocates).
//!
//! # Determinism
//! Single-threaded, no time limit: the same data give the same bits.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// An N × N matrix.
type Mat<const N: usize> = SMatrix<f64, N, N>;
/// An N-vector.
type Col<const N: usize> = SVector<f64, N>;

/// Everything that can go wrong when building or solving the QP.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum QpError {
    /// A setting or weight violates its rule.
    #[error("invalid QP-MPC setting: {field} = {value} (must be {rule})")]
    InvalidSetting {
        /// The field (`qp_mpc.tol_feas`, `horizon`, `r` …).
        field: &'static str,
        /// The offending value (integers converted to `f64`).
        value: f64,
        /// The rule it violates.
        rule: &'static str,
    },
    /// An argument has the wrong length.
    #[error("{what} has length {got}, expected {expected}")]
    LengthMismatch {
        /// The argument (`w`, `lo`, `hi`, `du`).
        what: &'static str,
        /// The expected length (the horizon M).
        expected: usize,
        /// The given length.
        got: usize,
    },
    /// A bound pair is not finite with lo ≤ hi.
    #[error("bounds at stage {stage}: lo = {lo}, hi = {hi} (must be finite with lo <= hi)")]
    InvalidBounds {
        /// The stage i.
        stage: usize,
        /// lo_i.
        lo: f64,
        /// hi_i.
        hi: f64,
    },
    /// An input (state, disturbance, model or weight) is not finite.
    #[error("{what} is not finite")]
    NonFinite {
        /// The argument.
        what: &'static str,
    },
    /// Clarabel rejected the problem at construction.
    #[error("solver setup: {0}")]
    Setup(String),
    /// Clarabel stopped without a usable solution.
    #[error("the QP solver stopped with status {status}")]
    SolverFailed {
        /// Clarabel's status.
        status: &'static str,
    },
}

impl QpError {
    /// Whether the solver failed on valid input (a numerical failure, not
    /// a configuration or argument error).
    pub fn is_solver_failure(&self) -> bool {
        matches!(self, QpError::SolverFailed { .. })
    }
}

/// The solver's settings (serialised as the `[controller.qp_mpc]` table of
/// a configuration).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QpSettings {
    /// Absolute duality-gap tolerance (Clarabel's `tol_gap_abs`).
    pub tol_gap_abs: f64,
    /// Relative duality-gap tolerance (`tol_gap_rel`).
    pub tol_gap_rel: f64,
    /// Primal and dual feasibility tolerance (`tol_feas`).
    pub tol_feas: f64,
    /// The most interior-point iterations per solve; an iterate that stops
    /// there is used ([`QpStatus::MaxIterations`]).
    pub max_iter: u32,
}

impl Default for QpSettings {
    /// Clarabel's tolerances (1e-8), at most 50 iterations.
    fn default() -> Self {
        QpSettings {
            tol_gap_abs: 1e-8,
            tol_gap_rel: 1e-8,
            tol_feas: 1e-8,
            max_iter: 50,
        }
    }
}

impl QpSettings {
    /// Checks every tolerance (finite, in (0, 1)) and the cap (1..=1000).
    pub fn validate(&self) -> Result<(), QpError> {
        let tol = |v: f64| v.is_finite() && v > 0.0 && v < 1.0;
        let open = "finite and in (0, 1)";
        first_broken(&[
            (
                "qp_mpc.tol_gap_abs",
                self.tol_gap_abs,
                tol(self.tol_gap_abs),
                open,
            ),
            (
                "qp_mpc.tol_gap_rel",
                self.tol_gap_rel,
                tol(self.tol_gap_rel),
                open,
            ),
            ("qp_mpc.tol_feas", self.tol_feas, tol(self.tol_feas), open),
            (
                "qp_mpc.max_iter",
                f64::from(self.max_iter),
                (1..=1000).contains(&self.max_iter),
                "in 1..=1000",
            ),
        ])
    }

    fn clarabel(&self) -> DefaultSettings<f64> {
        DefaultSettings {
            max_iter: self.max_iter,
            time_limit: f64::INFINITY,
            verbose: false,
            tol_gap_abs: self.tol_gap_abs,
            tol_gap_rel: self.tol_gap_rel,
            tol_feas: self.tol_feas,
            // Data updating needs the problem's structure kept as given.
            presolve_enable: false,
            input_sparse_dropzeros: false,
            max_threads: 1,
            ..DefaultSettings::default()
        }
    }
}

/// How a solve ended with a usable solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum QpStatus {
    /// Converged to the tolerances.
    #[default]
    Solved,
    /// Converged to Clarabel's reduced tolerances.
    AlmostSolved,
    /// Stopped at `max_iter`; the last iterate (projected on the box) is used.
    MaxIterations,
}

/// The diagnostics of one solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct QpInfo {
    /// How the solve ended.
    pub status: QpStatus,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Inputs within 1e-6 of the box width of a bound (after projection).
    pub active: usize,
}

/// The tracking QP of horizon M for an N-state, one-input model, with its
/// solver (see the [crate documentation](crate)).
pub struct TrackingQp<const N: usize> {
    m: usize,
    solver: DefaultSolver<f64>,
    /// Models of the stages.
    a: Vec<Mat<N>>,
    b: Vec<Col<N>>,
    /// Values of the constraint matrix (CSC order) and where each stage's
    /// −b_i and −A_i (column by column) start in them.
    a_nz: Vec<f64>,
    b_at: Vec<usize>,
    a_at: Vec<[usize; N]>,
    /// Values of the cost matrix (upper triangle, CSC order) and where the
    /// terminal block's columns start.
    p_nz: Vec<f64>,
    p_at: [usize; N],
    /// The right-hand side: N M equalities, then M upper, M lower bounds.
    rhs: Vec<f64>,
    model_changed: bool,
    weight_changed: bool,
    /// What the solver was set up with (for [`Clone`]).
    setup: Setup<N>,
}

#[derive(Debug, Clone, Copy)]
struct Setup<const N: usize> {
    q: Mat<N>,
    r: f64,
    p: Mat<N>,
    a: Mat<N>,
    b: Col<N>,
    settings: QpSettings,
}

impl<const N: usize> Clone for TrackingQp<N> {
    /// A new solver set up as this one was, holding the same models and
    /// terminal weight (Clarabel's solver itself is not `Clone`). Allocates.
    fn clone(&self) -> Self {
        let s = &self.setup;
        let mut c = match TrackingQp::new(self.m, &s.q, s.r, &s.p, &s.a, &s.b, s.settings) {
            Ok(c) => c,
            Err(e) => unreachable!("this problem was set up from the same values: {e}"),
        };
        c.a.copy_from_slice(&self.a);
        c.b.copy_from_slice(&self.b);
        c.a_nz.copy_from_slice(&self.a_nz);
        c.p_nz.copy_from_slice(&self.p_nz);
        c.model_changed = true;
        c.weight_changed = true;
        c
    }
}

impl<const N: usize> std::fmt::Debug for TrackingQp<N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrackingQp")
            .field("n", &N)
            .field("horizon", &self.m)
            .finish_non_exhaustive()
    }
}

/// A rule: (field, value, whether it holds, the rule in words).
type Rule = (&'static str, f64, bool, &'static str);

/// The error of the first rule that does not hold.
fn first_broken(rules: &[Rule]) -> Result<(), QpError> {
    match rules.iter().find(|r| !r.2) {
        Some(&(field, value, _, rule)) => Err(QpError::InvalidSetting { field, value, rule }),
        None => Ok(()),
    }
}

fn finite<const R: usize, const C: usize>(
    x: &SMatrix<f64, R, C>,
    what: &'static str,
) -> Result<(), QpError> {
    if x.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(QpError::NonFinite { what })
    }
}

fn status_name(s: SolverStatus) -> &'static str {
    match s {
        SolverStatus::Unsolved => "unsolved",
        SolverStatus::Solved => "solved",
        SolverStatus::PrimalInfeasible => "primal infeasible",
        SolverStatus::DualInfeasible => "dual infeasible",
        SolverStatus::AlmostSolved => "almost solved",
        SolverStatus::AlmostPrimalInfeasible => "almost primal infeasible",
        SolverStatus::AlmostDualInfeasible => "almost dual infeasible",
        SolverStatus::MaxIterations => "max iterations",
        SolverStatus::MaxTime => "max time",
        SolverStatus::NumericalError => "numerical error",
        SolverStatus::InsufficientProgress => "insufficient progress",
        SolverStatus::CallbackTerminated => "callback terminated",
    }
}

impl<const N: usize> TrackingQp<N> {
    /// Builds the QP of horizon `m` with the stage weights `q` (symmetric
    /// N × N, positive semidefinite), `r` > 0 and the terminal weight `p`
    /// (symmetric, positive semidefinite), every stage at the model (`a`,
    /// `b`), and sets up the solver (its scaling is computed from these
    /// values: pass a representative model).
    pub fn new(
        m: usize,
        q: &Mat<N>,
        r: f64,
        p: &Mat<N>,
        a: &Mat<N>,
        b: &Col<N>,
        settings: QpSettings,
    ) -> Result<Self, QpError> {
        settings.validate()?;
        first_broken(&[
            (
                "horizon",
                m as f64,
                (1..=10_000).contains(&m),
                "in 1..=10000",
            ),
            ("n", N as f64, N >= 1, ">= 1"),
            ("r", r, r.is_finite() && r > 0.0, "finite and > 0"),
        ])?;
        finite(q, "q")?;
        finite(p, "p")?;
        finite(a, "a")?;
        finite(b, "b")?;
        let n = N;
        let nz = m * (n + 1); // δu_0..δu_{M-1}, then e_1..e_M
        let rows = n * m + 2 * m;

        // Cost: r on each δu, Q on e_1..e_{M-1}, P on e_M (upper triangles).
        let mut p_ptr = Vec::with_capacity(nz + 1);
        let mut p_row = Vec::new();
        let mut p_nz = Vec::new();
        let mut p_at = [0usize; N];
        p_ptr.push(0);
        for i in 0..m {
            p_row.push(i);
            p_nz.push(r);
            p_ptr.push(p_row.len());
        }
        for stage in 1..=m {
            let w = if stage == m { p } else { q };
            let base = m + (stage - 1) * n;
            for c in 0..n {
                if stage == m {
                    p_at[c] = p_nz.len();
                }
                for rr in 0..=c {
                    p_row.push(base + rr);
                    p_nz.push(w[(rr, c)]);
                }
                p_ptr.push(p_row.len());
            }
        }
        let p_mat = CscMatrix::new(nz, nz, p_ptr, p_row, p_nz.clone());

        // Constraints: rows i N .. (i+1) N: e_{i+1} − A_i e_i − b_i δu_i = w_i
        // (+ A_0 e_0 for i = 0); row N M + i: δu_i ≤ hi_i; row N M + M + i: −δu_i ≤ −lo_i.
        let mut a_ptr = Vec::with_capacity(nz + 1);
        let mut a_row = Vec::new();
        let mut a_nz = Vec::new();
        let mut b_at = Vec::with_capacity(m);
        let mut a_at = Vec::with_capacity(m);
        a_ptr.push(0);
        for i in 0..m {
            b_at.push(a_nz.len());
            for rr in 0..n {
                a_row.push(i * n + rr);
                a_nz.push(-b[rr]);
            }
            a_row.push(n * m + i);
            a_nz.push(1.0);
            a_row.push(n * m + m + i);
            a_nz.push(-1.0);
            a_ptr.push(a_row.len());
        }
        // Column of e_stage[c]: the identity in block stage − 1, −A_stage[:, c] in block stage.
        let mut at = [0usize; N];
        for stage in 1..=m {
            for (c, at_c) in at.iter_mut().enumerate() {
                a_row.push((stage - 1) * n + c);
                a_nz.push(1.0);
                if stage < m {
                    *at_c = a_nz.len();
                    for rr in 0..n {
                        a_row.push(stage * n + rr);
                        a_nz.push(-a[(rr, c)]);
                    }
                }
                a_ptr.push(a_row.len());
            }
            if stage < m {
                a_at.push(at);
            }
        }
        let a_mat = CscMatrix::new(rows, nz, a_ptr, a_row, a_nz.clone());
        let rhs = [vec![0.0; n * m], vec![1.0; m], vec![1.0; m]].concat();
        let cones = [
            SupportedConeT::ZeroConeT(n * m),
            SupportedConeT::NonnegativeConeT(2 * m),
        ];
        let solver = DefaultSolver::new(
            &p_mat,
            &vec![0.0; nz],
            &a_mat,
            &rhs,
            &cones,
            settings.clarabel(),
        )
        .map_err(|e| QpError::Setup(e.to_string()))?;
        if !solver.is_data_update_allowed() {
            return Err(QpError::Setup(
                "the solver does not accept data updates".into(),
            ));
        }
        Ok(TrackingQp {
            m,
            solver,
            a: vec![*a; m],
            b: vec![*b; m],
            a_nz,
            b_at,
            a_at,
            p_nz,
            p_at,
            rhs,
            model_changed: false,
            weight_changed: false,
            setup: Setup {
                q: *q,
                r,
                p: *p,
                a: *a,
                b: *b,
                settings,
            },
        })
    }

    /// The horizon M.
    pub fn horizon(&self) -> usize {
        self.m
    }

    /// The model (A_i, b_i) of stage `i` (`None` past the horizon).
    pub fn stage(&self, i: usize) -> Option<(&Mat<N>, &Col<N>)> {
        Some((self.a.get(i)?, self.b.get(i)?))
    }

    /// Sets the model of stage `i` (A_i, b_i). Allocates nothing.
    pub fn set_stage(&mut self, i: usize, a: &Mat<N>, b: &Col<N>) -> Result<(), QpError> {
        first_broken(&[("stage", i as f64, i < self.m, "< the horizon")])?;
        finite(a, "a")?;
        finite(b, "b")?;
        self.a[i] = *a;
        self.b[i] = *b;
        let at = self.b_at[i];
        for rr in 0..N {
            self.a_nz[at + rr] = -b[rr];
        }
        // A_0 acts on the given e_0 (right-hand side); A_i, i ≥ 1, on e_i.
        if i >= 1 {
            let cols = self.a_at[i - 1];
            for (c, &at) in cols.iter().enumerate() {
                for rr in 0..N {
                    self.a_nz[at + rr] = -a[(rr, c)];
                }
            }
        }
        self.model_changed = true;
        Ok(())
    }

    /// Sets every stage to the same model. Allocates nothing.
    pub fn set_all(&mut self, a: &Mat<N>, b: &Col<N>) -> Result<(), QpError> {
        for i in 0..self.m {
            self.set_stage(i, a, b)?;
        }
        Ok(())
    }

    /// Sets the terminal weight P (symmetric; its upper triangle is used).
    /// Allocates nothing.
    pub fn set_terminal_weight(&mut self, p: &Mat<N>) -> Result<(), QpError> {
        finite(p, "p")?;
        for (c, &at) in self.p_at.iter().enumerate() {
            for rr in 0..=c {
                self.p_nz[at + rr] = p[(rr, c)];
            }
        }
        self.weight_changed = true;
        Ok(())
    }

    /// Solves the QP from the deviation `e0` with the reference mismatch `w`
    /// (M values) and the bounds `lo ≤ δu ≤ hi` (M values each) and writes
    /// the optimal δu into `du` (M values), projected on the box (the
    /// interior-point iterate lies inside it up to the tolerance; the
    /// projection makes the bounds hold exactly).
    pub fn solve(
        &mut self,
        e0: &Col<N>,
        w: &[Col<N>],
        lo: &[f64],
        hi: &[f64],
        du: &mut [f64],
    ) -> Result<QpInfo, QpError> {
        let m = self.m;
        for (what, got) in [
            ("w", w.len()),
            ("lo", lo.len()),
            ("hi", hi.len()),
            ("du", du.len()),
        ] {
            if got != m {
                return Err(QpError::LengthMismatch {
                    what,
                    expected: m,
                    got,
                });
            }
        }
        finite(e0, "e0")?;
        for (i, (&l, &h)) in lo.iter().zip(hi).enumerate() {
            if !(l.is_finite() && h.is_finite() && l <= h) {
                return Err(QpError::InvalidBounds {
                    stage: i,
                    lo: l,
                    hi: h,
                });
            }
        }
        if !w.iter().all(|x| x.iter().all(|v| v.is_finite())) {
            return Err(QpError::NonFinite { what: "w" });
        }
        let first = self.a[0] * e0 + w[0];
        self.rhs[..N].copy_from_slice(first.as_slice());
        for (i, wi) in w.iter().enumerate().skip(1) {
            self.rhs[i * N..(i + 1) * N].copy_from_slice(wi.as_slice());
        }
        let nm = N * m;
        self.rhs[nm..nm + m].copy_from_slice(hi);
        for (dst, &l) in self.rhs[nm + m..].iter_mut().zip(lo) {
            *dst = -l;
        }
        let update = |e: clarabel::solver::DataUpdateError| QpError::Setup(e.to_string());
        if self.model_changed {
            self.solver.update_A(&self.a_nz).map_err(update)?;
            self.model_changed = false;
        }
        if self.weight_changed {
            self.solver.update_P(&self.p_nz).map_err(update)?;
            self.weight_changed = false;
        }
        self.solver.update_b(&self.rhs).map_err(update)?;
        self.solver.solve();
        let sol = &self.solver.solution;
        let status = match sol.status {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
            SolverStatus::MaxIterations => QpStatus::MaxIterations,
            s => {
                return Err(QpError::SolverFailed {
                    status: status_name(s),
                })
            }
        };
        if !sol.x[..m].iter().all(|v| v.is_finite()) {
            return Err(QpError::SolverFailed {
                status: "non-finite iterate",
            });
        }
        let mut active = 0;
        for i in 0..m {
            let v = sol.x[i].clamp(lo[i], hi[i]);
            let tol = 1e-6 * (hi[i] - lo[i]).max(1e-3);
            if v - lo[i] <= tol || hi[i] - v <= tol {
                active += 1;
            }
            du[i] = v;
        }
        Ok(QpInfo {
            status,
            iterations: sol.iterations,
            active,
        })
    }
}
