//! The truth plant: the elastic beam with N Ritz functions, the cage's
//! vertical motion kept in the equations of motion, and a configurable
//! carriage drive. Derivation and convergence study: `docs/truth-plant.md`.
//!
//! # Model
//!
//! The bending deflection is v(x, t) = Σᵢ φᵢ(x) qᵢ(t), i = 1..N (N = 1..6).
//! φ₁ is the paper's ansatz (2), φ₁ = 3/2 ξ² − 1/2 ξ³ with ξ = x/l, so q₁ is
//! the tip deflection of the first Ritz function (the `v_1` of the design
//! model). The higher functions φ₂..φ_N span, together with φ₁, all
//! polynomials ξ², ξ³, …, ξ^(N+1) (the geometric boundary conditions
//! v(0) = v′(0) = 0 hold for every one): they are the monomials ξ³, ξ⁴, …
//! Gram-Schmidt-orthogonalised against φ₁ and each other in the bending
//! inner product ∫₀¹ f″g″ dξ and scaled to the bending norm of φ₁, so the
//! elastic stiffness matrix is K_el = 3 E I_zB / l³ · I.
//!
//! The carriage position y_S(t) and the cage height x_K(t) = κ(t) l are
//! inputs to the beam, produced by the drives' inner velocity loops. From
//! the Lagrangian (docs/truth-plant.md), the beam's equations are
//!
//! M_qq(κ) q̈ + D q̇ + K(κ) q = −M_qy(κ) ÿ_S − m_K a s_K − θ_K b s_θ,
//!
//! with a = φ(x_K), b = φ′(x_K), c = φ″(x_K), d = φ‴(x_K) and
//! s_K = 2ẋ_K bᵀq̇ + ẋ_K² cᵀq + ẍ_K bᵀq,
//! s_θ = 2ẋ_K cᵀq̇ + ẋ_K² dᵀq + ẍ_K cᵀq
//! (the parts of the cage's absolute horizontal acceleration and angular
//! acceleration that come from its vertical motion; they contain the
//! Ṁ q̇ terms of d/dt ∂T/∂q̇). With ẋ_K = ẍ_K = 0 they vanish and the model
//! is the frozen-κ model.
//!
//! All κ-independent beam integrals are Gauss-Legendre quadratures (16
//! points on \[0, l\], exact for the polynomial integrands of degree ≤ 14
//! that occur). Every κ-dependent entry — φ and its derivatives at the cage,
//! M_qq(κ), M_qy(κ) and the cage's geometric stiffness
//! −m_K g ∫₀^{x_K} φ′φ′ᵀ dx (the indicator 1(x < x_K) integrated exactly)
//! — is a polynomial in ξ_K = x_K/l whose coefficients are computed once at
//! construction; an RK4 stage evaluates them by Horner's rule and solves
//! for q̈ with M_qq⁻¹ as a rank-2 update of the constant beam mass's
//! inverse (Woodbury), on fixed N×N matrices.
//!
//! The quadrature evaluation at every stage (8-point Gauss-Legendre on
//! \[0, x_K\], a 6×6 Cholesky factorisation) is kept as the reference the
//! coefficients are tested against (`TruthPlant::set_reference_evaluation`,
//! doc-hidden).
//!
//! # Files
//!
//! `basis` (Ritz functions, Gauss-Legendre), `reference` (the quadrature of
//! the beam matrices), `coeffs` (their polynomial coefficients and the
//! stage evaluation), `eigen` (symmetric pencils), `plant` (construction,
//! stability guard, matrices and frequencies, RK4, the choice of
//! integrator), `rosenbrock` (the linearly implicit step for the stiff
//! beams), `state` (state access, outputs, energy).
//!
//! # Integrators
//!
//! With N >= 5 Ritz functions the highest mode is overdamped and stiff
//! (≈ −3.8e4 1/s for `lab_rig`, N = 6): RK4 needs 48 sub-steps per 3 ms
//! for stability alone. The plant then steps with ROS34PW2, a linearly
//! implicit Rosenbrock-W method (L-stable, order 3) whose Jacobian holds
//! the frozen beam; its sub-step follows from the slow rates only
//! ([`TruthPlant::integrator_for`]). Both integrators evaluate the same
//! equations of motion.
//!
//! Stepping is allocation-free: the state is a fixed vector padded to 6
//! modes (unused modes stay exactly zero) and every matrix is fixed-size.

mod basis;
mod coeffs;
mod eigen;
mod plant;
mod reference;
mod rosenbrock;
mod state;

pub use basis::RitzBasis;
pub use plant::TruthPlant;

use crate::error::ModelError;
use crate::params::Params;
use nalgebra::{DMatrix, DVector, SMatrix, SVector};

/// The largest number of Ritz functions.
pub const MAX_MODES: usize = 6;

type Mat = SMatrix<f64, MAX_MODES, MAX_MODES>;
type Vec6 = SVector<f64, MAX_MODES>;
/// Full integrator state: \[y_S, ẏ_S, ÿ_S, x_K, ẋ_K, q (6), q̇ (6)\].
type StateVec = SVector<f64, { 5 + 2 * MAX_MODES }>;

const IY: usize = 0;
const IYD: usize = 1;
const IYDD: usize = 2;
const IX: usize = 3;
const IXD: usize = 4;
const IQ: usize = 5;
const IQD: usize = 5 + MAX_MODES;

/// Number of polynomial coefficients of a Ritz function (degree ≤ 7).
const NCOEF: usize = MAX_MODES + 2;

/// One evaluation of the beam's equations at an RK4 stage.
trait BeamModel {
    /// Writes q̈ into the q̇ rows of `dx` for the state `x` and
    /// `stage` = \[x_K (on the beam), ẋ_K, ẍ_K, ÿ_S\].
    fn accelerate(&self, p: &Params, stage: [f64; 4], x: &StateVec, dx: &mut StateVec);
    /// Padded (M_qq, M_qy, K) at cage height `xk` \[m\].
    fn kappa_matrices(&self, p: &Params, xk: f64) -> (Mat, Vec6, Mat);
}

/// The carriage drive's inner velocity loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// First-order lag T_1y ÿ_S + ẏ_S = v_S, eq. (9), with the plant's T_1y.
    FirstOrder,
    /// Second-order velocity loop (unmodelled dynamics):
    /// y⃛_S + 2ζω ÿ_S + ω² ẏ_S = ω² v_S, `omega` \[rad/s\] > 0, `zeta` \[-\] > 0.
    SecondOrder {
        /// Natural frequency ω \[rad/s\].
        omega: f64,
        /// Damping ratio ζ \[-\].
        zeta: f64,
    },
}

/// The integration scheme of a [`TruthPlant`] step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Classical RK4 with the stability guard's sub-steps.
    Rk4,
    /// ROS34PW2, a linearly implicit Rosenbrock-W method of order 3
    /// (L-stable: the stiff overdamped modes of N >= 5 do not limit its
    /// step).
    RosenbrockW,
}

/// Configuration of the [`TruthPlant`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthConfig {
    /// Number of Ritz functions N (1..=6).
    pub modes: usize,
    /// The carriage's inner velocity loop.
    pub drive: Drive,
    /// Minimum number of sub-steps per call of
    /// [`Plant::step`](crate::plant::Plant::step) (>= 1).
    /// The plant uses more if the step would otherwise exceed the RK4
    /// stability guard or the Rosenbrock-W accuracy rule, see
    /// [`TruthPlant::integrator_for`].
    pub substeps: usize,
}

impl Default for TruthConfig {
    /// N = 3, first-order drive, 1 sub-step: as many as the integrator
    /// needs (`lab_rig`, t_s = 3 ms: RK4 with the stability guard's 1 for
    /// N = 1, 2; 2 for N = 3; 4 for N = 4; ROS34PW2 with 3 for N = 5, 6,
    /// where RK4 would need 16 and 48). On a fast move (carriage 2.5 m/s,
    /// cage ±1.5 m/s, |v(l)| up to 43 mm) y_K then differs from RK4 with
    /// 10 (or the guard's) and with 400 sub-steps by at most 1.2e-7 m
    /// (N = 2), 7.5e-9 m (N = 3), 1.1e-7 m (N = 5, 6); see
    /// `tests/truth_accuracy.rs`.
    fn default() -> Self {
        TruthConfig {
            modes: 3,
            drive: Drive::FirstOrder,
            substeps: 1,
        }
    }
}

impl TruthConfig {
    /// Checks N in 1..=6, substeps >= 1 and the drive's ω, ζ finite and > 0.
    pub fn validate(&self) -> Result<(), ModelError> {
        check_modes(self.modes)?;
        if self.substeps == 0 {
            return Err(ModelError::InvalidArgument {
                name: "substeps",
                value: 0.0,
                reason: "at least one RK4 sub-step per sample",
            });
        }
        if let Drive::SecondOrder { omega, zeta } = self.drive {
            if !(omega.is_finite() && omega > 0.0) {
                return Err(ModelError::InvalidArgument {
                    name: "drive omega",
                    value: omega,
                    reason: "the drive's natural frequency must be finite and > 0 rad/s",
                });
            }
            if !(zeta.is_finite() && zeta > 0.0) {
                return Err(ModelError::InvalidArgument {
                    name: "drive zeta",
                    value: zeta,
                    reason: "the drive's damping ratio must be finite and > 0",
                });
            }
        }
        Ok(())
    }
}

/// N in 1..=[`MAX_MODES`].
fn check_modes(n: usize) -> Result<(), ModelError> {
    if (1..=MAX_MODES).contains(&n) {
        Ok(())
    } else {
        Err(ModelError::InvalidArgument {
            name: "modes",
            value: n as f64,
            reason: "the number of Ritz functions must be in 1..=6",
        })
    }
}

/// How [`TruthPlant::set_tip_deflection`] distributes a tip deflection over
/// the Ritz coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeflectionShape {
    /// The static deflection under a horizontal tip load: K(κ) q = φ(l) F,
    /// scaled so that v(l) = δ. For N = 1 identical to [`Self::FirstRitzOnly`].
    #[default]
    StaticTipLoad,
    /// q₁ = δ, all other coordinates 0 (v(l) = δ since φ₁(l) = 1; the
    /// higher functions may have a tip value too, so v(l) = δ holds exactly
    /// only because they are set to 0).
    FirstRitzOnly,
}

/// The beam's matrices at one κ (N×N, or N-vectors).
#[derive(Debug, Clone, PartialEq)]
pub struct BeamMatrices {
    /// Total horizontally moving mass m_S + ρAl + m_K + m_E (M11 of eq. 5) \[kg\].
    pub m_yy: f64,
    /// Coupling masses M_qy (M12 of eq. 5 for N = 1) \[kg\].
    pub m_qy: DVector<f64>,
    /// Beam mass matrix M_qq (m22 for N = 1) \[kg\].
    pub m_qq: DMatrix<f64>,
    /// Damping D = k_d K_el (D22 of eq. 6) \[N s/m\].
    pub d: DMatrix<f64>,
    /// Stiffness K(κ) = K_el + K_g(κ) (K22 of eq. 7) \[N/m\].
    pub k: DMatrix<f64>,
    /// Elastic part K_el = EI ∫ φ″φ″ᵀ dx \[N/m\].
    pub k_elastic: DMatrix<f64>,
}

/// The full state of the truth plant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TruthState {
    /// Carriage position y_S \[m\].
    pub y_S: f64,
    /// Carriage velocity ẏ_S \[m/s\].
    pub y_S_dot: f64,
    /// Carriage acceleration ÿ_S \[m/s²\]: a state of the second-order drive;
    /// with the first-order drive it is (v_S − ẏ_S)/T_1y at the last command
    /// and is ignored by [`TruthPlant::set_state`].
    pub y_S_ddot: f64,
    /// Cage height x_K \[m\].
    pub x_K: f64,
    /// Cage vertical velocity ẋ_K \[m/s\].
    pub x_K_dot: f64,
    /// Ritz coordinates q₁..q_N \[m\] (entries ≥ N must be 0).
    pub q: [f64; MAX_MODES],
    /// Ritz velocities q̇₁..q̇_N \[m/s\] (entries ≥ N must be 0).
    pub q_dot: [f64; MAX_MODES],
}
