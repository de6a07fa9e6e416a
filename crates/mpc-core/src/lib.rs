//! # mpc-core: terminal-state-error MPC with one Gauss-Newton step per sample
//!
//! The model predictive controller of section 4 of "Model Predictive
//! Trajectory Control for High-Speed Rack Feeders", as a generic library: it
//! knows nothing of rack feeders. Any small plant with a state of dimension
//! `N` (a const generic) and one scalar input per stage can use it, linear
//! time invariant, linear parameter-varying or nonlinear.
//!
//! ## Problem
//!
//! Given the measured state x_0 ∈ ℝᴺ, a desired terminal state x_d ∈ ℝᴺ and a
//! prediction model with M stages (M set at run time)
//!
//! ```text
//!     x_{i+1} = f_i(x_i, u_i),   i = 0, …, M−1,            (17), general form
//!     φ_M(x_0, u) = x_M,         u = [u_0, …, u_{M−1}]ᵀ ∈ ℝᴹ (19), (20)
//! ```
//!
//! the controller minimises the terminal error
//!
//! ```text
//!     e(u)     = φ_M(x_0, u) − x_d                                  (21)
//!     J_MPC(u) = ½ eᵀe                                              (22)
//! ```
//!
//! and, with input bounds u_min ≤ u_j ≤ u_max, the extended residual
//! r = [eᵀ, z]ᵀ, J = ½(eᵀe + z²) with the penalty (40), (41)
//!
//! ```text
//!     z(u) = Σ_j h(u_j),   h(u) = w (u − u_max)²  if u > u_max,
//!                                 w (u_min − u)²  if u < u_min,  0 inside.
//! ```
//!
//! Since N ≪ M the linearised condition e + J Δu = 0 (24) is under-determined;
//! each Gauss-Newton iteration takes its minimum-norm solution (25)-(30)
//!
//! ```text
//!     J  = ∂φ_M/∂u ∈ ℝ^{N×M}        (extended by the row ∂z/∂u with bounds)
//!     S  = J Jᵀ                      (27)
//!     λ  = (μI + S)⁻¹ r              (29), by Cholesky
//!     Δu = −Jᵀ λ                     (30)  (= −J⁺ r for μ = 0)
//!     v  = u + η Δu                  (31), (36)
//! ```
//!
//! The columns of J come from the backward chain rule (38), (39):
//! J_i = A_{M−1} ⋯ A_{i+1} b_i with A_i = ∂f_i/∂x, b_i = ∂f_i/∂u, computed
//! as P ← P A_i (or c ← A c when all stages are equal) — never by matrix powers.
//! η is fixed, or found by Armijo backtracking on J with a bounded number of
//! trials ([`ArmijoConfig`]).
//!
//! ## Bounds
//!
//! [`MpcConfig::bounds`] selects how u_min ≤ u_j ≤ u_max are treated:
//!
//! - [`BoundTreatment::Penalty`] (default, the paper): the penalty row
//!   (40)-(41) above. Soft: a step may leave the box and is pulled back over
//!   the following iterations (see "Numerical notes").
//! - [`BoundTreatment::ActiveSet`]: hard bounds. `v` is first projected onto
//!   the box; each Gauss-Newton iteration then takes the exact minimiser of
//!   the linearised, regularised problem over the box
//!
//! ```text
//!     min_Δu  P(Δu) = ½|e + J Δu|² + ½μ|Δu|²
//!     s.t.    l ≤ Δu ≤ h,   l_j = u_min − v_j ≤ 0 ≤ h_j = u_max − v_j,
//! ```
//!
//! (without bounds its minimiser is (30): −Jᵀ(μI + S)⁻¹ e). It is a
//! bounded-variable least-squares problem, solved by a primal active-set
//! method (Lawson-Hanson/Stark-Parker BVLS) in which every linear solve is
//! the N × N system of (29) restricted to the free inputs F, with the held
//! inputs A (Δu_j at l_j or h_j) moved to the right-hand side:
//!
//! ```text
//!     (μI + S_F) λ = e + J_A Δu_A,   S_F = Σ_{j∈F} c_j c_jᵀ,   z_F = −J_Fᵀ λ
//! ```
//!
//! (z_F minimises P over the free inputs). Start: Δu = 0, inputs with v_j
//! already on a bound held (the shifted previous plan (32) thus warm-starts
//! the active set). Each pass solves once, then
//!
//! - if z_F leaves the box: Δu_F moves toward z_F as far as the box allows
//!   (ratio test) and the input that reaches its bound is held
//!   (S_F −= c cᵀ, a rank-one update);
//! - else Δu_F = z_F, and the held input whose multiplier has the wrong sign
//!   the most is released (the gradient of P is μ (Δu_j − w_j), w_j = −c_jᵀ λ:
//!   an input held at h_j needs w_j ≥ h_j, at l_j w_j ≤ l_j); if none, the
//!   KKT conditions hold and Δu is the exact optimum (`StepInfo::bounds_converged`).
//!
//! Every pass keeps Δu feasible and does not increase P, so a step cut off
//! by [`MpcConfig::active_set_passes`] is feasible and no worse than Δu = 0
//! (|e + J Δu| ≤ |e|); the next sample continues from its held inputs. One
//! pass gives (30) exactly when no bound binds. μ > 0 is required (S_F may be
//! singular). The line search of (31) then runs on ½|e|² with J Δu;
//! v + η Δu stays in the box for every η ∈ (0, 1] (convexity) and is clamped
//! against rounding.
//!
//! Cost per iteration with hard bounds, on top of the rows below: the
//! initial S_F (≤ 2N²M), then per pass one N × N Cholesky (≈ N³/3 + 2N²), the
//! ratio test or the multiplier check (≈ 2NM) and a rank-one update (2N²);
//! finally J Δu (2NM). The worst case, fixed at construction, is about
//! `active_set_passes` · (2NM + N³/3 + 4N²) + 2N²M + 2NM flops. A cold start in
//! which k inputs end up on a bound needs at least k + 1 passes (one input is
//! held per pass); a warm-started loop needs few (see
//! `benches/bounds_regulation.py`).
//!
//! ## Use
//!
//! ```
//! use mpc_core::{shift, LtvModel, MpcConfig, TerminalMpc};
//! use nalgebra::{Matrix2, Vector2};
//!
//! // A double integrator, t_s = 0.1 s, horizon M = 20.
//! let (a, b) = (Matrix2::new(1.0, 0.1, 0.0, 1.0), Vector2::new(0.005, 0.1));
//! let model = LtvModel::time_invariant(20, &a, &b)?;
//! let mut mpc = TerminalMpc::<2>::new(20, MpcConfig::default())?;
//! let (x0, x_d) = (Vector2::zeros(), Vector2::new(1.0, 0.0));
//! let mut u = vec![0.0; 20];
//! let mut v = vec![0.0; 20];
//! let info = mpc.step(&model, &x0, &u, &x_d, &mut v)?;  // (31)
//! assert!(info.cost_after < 1e-12 * info.cost_before);
//! let u_applied = v[0];                                 // (34)
//! u.copy_from_slice(&v);
//! shift(&mut u, 0.0);                                   // (32), u_d = 0
//! # let _ = u_applied;
//! # Ok::<(), mpc_core::MpcError>(())
//! ```
//!
//! Warm start (a), eq. (32): [`shift`] the last `v` and append u_d (e.g. from
//! [`steady_state_input`], eq. (33)). Warm start (b), eq. (35)-(37): pass the
//! reference input vector u^(d) as `u_init`.
//!
//! ## Models
//!
//! [`PredictionModel`] gives f_i and its Jacobians; its [`Structure`] selects
//! the recursion. [`LtvModel`] stores (A_i, b_i) per stage:
//! [`LtvModel::set_all`] is the paper's frozen-κ LTI case (O(M N²) per step),
//! [`LtvModel::set_stage`] the LPV case with κ scheduled along the plan
//! (O(M N³)). A nonlinear model implements the same trait and is linearised
//! along the predicted trajectory.
//!
//! ## Memory (what is allocated, and when)
//!
//! Everything is allocated once, in [`TerminalMpc::new`] (and
//! [`LtvModel::new`]); [`TerminalMpc::step`] and
//! [`TerminalMpc::step_in_place`] allocate nothing (tested over 10 000 steps
//! with a counting global allocator). `TerminalMpc::<N>::new(M, _)` holds:
//!
//! | buffer | size (f64) | use |
//! |---|---|---|
//! | `jac` | N·M | the columns of J (38), (39) |
//! | `traj`, `traj_cand` | 2·N·(M+1) | trajectory of the iterate and of a line-search trial (nonlinear models) |
//! | `du` | M | Δu of (30) |
//! | `grad_z` | M | ∂z/∂u, the penalty row |
//! | `bound_state` | M (bytes) | the active set of the hard-bounds passes |
//! | `free_value` | M | z_F = −J_Fᵀ λ of a hard-bounds pass |
//! | `chol` | (N+1)² | μI + S and its Cholesky factor, in place |
//! | `lambda` | N+1 | r, then λ of (29) |
//!
//! S has N rows, or N+1 with the penalty row: since `N + 1` cannot be a
//! const-generic array size on stable Rust, S and its factor live in the
//! `(N+1)²` `Vec` above (row-major, the leading `d × d` block for `d ∈ {N, N+1}`),
//! while J Jᵀ is kept on the stack as `[[f64; N]; N]`. The input vectors
//! `u_init` and `v` are the caller's (in place, no copies held).
//! [`LtvModel::new`] holds 2 · M (A_i, b_i) slots: N·(N+1)·M f64.
//!
//! ## Cost and bounded time
//!
//! Per Gauss-Newton iteration, in flops (N = state dimension, M = horizon):
//!
//! | model | prediction + Jacobian + S | Δu, update |
//! |---|---|---|
//! | [`Structure::TimeInvariant`] | ≈ 6N²M (two Krylov recursions c ← A c, d ← A d; S += c cᵀ) | ≈ 4NM |
//! | [`Structure::Linear`] | ≈ (2N³ + 3N²)M (P ← P A_i, P b_i; S += c cᵀ) | ≈ 4NM |
//! | [`Structure::Nonlinear`] | forward pass + ≈ (2N³ + 4N²)M backward | ≈ 4NM |
//!
//! plus O(N³) for the Cholesky factorisation and, with bounds, ≈ 10M.
//! Linear models need no separate forward pass (φ_M = A^M x_0 + J u, or
//! A_{M−1}⋯A_0 x_0 + J u from the backward recursion) and an Armijo trial
//! costs O(N) (+ O(M) with bounds); for nonlinear models a trial is a
//! forward prediction. Every loop has a bound fixed at construction: at most
//! `iterations · (1 + max_trials)` forward predictions. On x86-64 the step
//! runs a copy compiled for AVX2 when the CPU has it (runtime detection),
//! bit-identical to the portable copy.
//!
//! ## Numerical notes
//!
//! - μ = 0 gives the exact pseudo-inverse; if S is then (numerically)
//!   singular, a pivot `<= d · ε · max diag` fails with
//!   [`MpcError::NotPositiveDefinite`] instead of producing garbage.
//! - The penalty row is used only while some u_j violates a bound (inside,
//!   z = 0 and ∂z/∂u = 0; the row would make S singular). Because h is
//!   quadratic (z has a double root), one Gauss-Newton iteration at best
//!   halves a bound violation: a step that overshoots a bound is pulled back
//!   inside over the following iterations or samples, linearly, down to a
//!   floor where |∂z/∂u|² ≈ μ. Stated tolerance (`tests/penalty.rs`): an
//!   unconstrained step overshooting the bounds by 5 % of its peak is pulled
//!   back to a violation ≤ 1e-5 · (u_max − u_min) (≥ 1000× smaller) within 30
//!   iterations, with a terminal error ≤ 1e-8. Bounds far inside the
//!   unconstrained solution (nearly infeasible problems) can make the single
//!   aggregated penalty row cycle; Armijo then keeps the cost from rising.
//! - Deterministic: no threads, no hashing, fixed summation orders and no
//!   FMA contraction, so the same inputs give bit-identical outputs.
//!
//! ## Errors
//!
//! Invalid configuration, wrong lengths, non-finite inputs (or a model that
//! produces them) and a failed Cholesky factorisation are [`MpcError`]
//! values; nothing panics on bad input.

mod cholesky;
mod config;
mod error;
mod kernels;
mod model;
mod mpc;
mod warm;

pub use config::{ArmijoConfig, BoundTreatment, MpcConfig};
pub use error::MpcError;
pub use model::{LtvModel, PredictionModel, Structure};
pub use mpc::{predict_terminal, StepInfo, TerminalMpc};
pub use warm::{shift, steady_state_input};
