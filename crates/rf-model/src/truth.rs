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
//! the Lagrangian of the brief (issue 5), the beam's equations are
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
//! All beam integrals are Gauss-Legendre quadratures (16 points on \[0, l\],
//! exact for the polynomial integrands of degree ≤ 14 that occur); the
//! cage's geometric stiffness ∫₀^{x_K} φ′φ′ᵀ dx is integrated on \[0, x_K\]
//! (8 points, exact to degree 15) so the indicator 1(x < x_K) is exact.
//!
//! Stepping is allocation-free: all matrices are fixed 6×6 (unused modes are
//! padded with an identity mass and stay exactly zero).

use crate::error::ModelError;
use crate::params::Params;
use crate::plant::{check_height, check_step_inputs, Plant, PlantState};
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

/// Number of polynomial coefficients (degree ≤ N + 1 ≤ 7).
const NCOEF: usize = MAX_MODES + 2;

/// Gauss-Legendre points on \[0, l\] for the beam integrals.
const NQ_BEAM: usize = 16;
/// Gauss-Legendre points on \[0, x_K\] for the cage's geometric stiffness.
const NQ_CAGE: usize = 8;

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

/// Configuration of the [`TruthPlant`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthConfig {
    /// Number of Ritz functions N (1..=6).
    pub modes: usize,
    /// The carriage's inner velocity loop.
    pub drive: Drive,
    /// Minimum number of RK4 sub-steps per call of [`Plant::step`] (>= 1).
    /// The plant uses more if the step would otherwise exceed the RK4
    /// stability guard, see [`TruthPlant::substeps_for`].
    pub substeps: usize,
}

impl Default for TruthConfig {
    /// N = 3, first-order drive, 10 sub-steps (0.3 ms at t_s = 3 ms).
    fn default() -> Self {
        TruthConfig {
            modes: 3,
            drive: Drive::FirstOrder,
            substeps: 10,
        }
    }
}

impl TruthConfig {
    /// Checks N in 1..=6, substeps >= 1 and the drive's ω, ζ finite and > 0.
    pub fn validate(&self) -> Result<(), ModelError> {
        if !(1..=MAX_MODES).contains(&self.modes) {
            return Err(ModelError::InvalidArgument {
                name: "modes",
                value: self.modes as f64,
                reason: "the number of Ritz functions must be in 1..=6",
            });
        }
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

/// Gauss-Legendre nodes and weights on \[−1, 1\] (Newton iteration on P_n).
fn gauss_legendre<const N: usize>() -> ([f64; N], [f64; N]) {
    let mut x = [0.0; N];
    let mut w = [0.0; N];
    let n = N as f64;
    for i in 0..N {
        // Chebyshev-like initial guess, then Newton on P_n.
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=N {
                let kf = k as f64;
                let p2 = ((2.0 * kf - 1.0) * z * p1 - (kf - 1.0) * p0) / kf;
                p0 = p1;
                p1 = p2;
            }
            // P_n'(z) from P_n and P_{n-1}.
            dp = n * (z * p1 - p0) / (z * z - 1.0);
            let dz = p1 / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[i] = z;
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

/// Evaluates Σ_j c_j ξ^j (Horner).
fn horner(c: &[f64; NCOEF], xi: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, cj| acc * xi + cj)
}

/// Coefficients of d/dξ of Σ_j c_j ξ^j.
fn dxi(c: &[f64; NCOEF]) -> [f64; NCOEF] {
    let mut d = [0.0; NCOEF];
    for j in 1..NCOEF {
        d[j - 1] = c[j] * j as f64;
    }
    d
}

/// The Ritz functions φ₁..φ_N as polynomials in ξ = x/l, with their
/// derivatives with respect to x up to the third.
#[derive(Debug, Clone, PartialEq)]
pub struct RitzBasis {
    n: usize,
    l: f64,
    /// `coef[k][i]`: coefficients in ξ of d^kφᵢ/dx^k (physical units).
    coef: [[[f64; NCOEF]; MAX_MODES]; 4],
}

impl RitzBasis {
    /// The basis with N functions on a beam of length `l` (see the module docs).
    pub fn new(n: usize, l: f64) -> Result<Self, ModelError> {
        if !(1..=MAX_MODES).contains(&n) {
            return Err(ModelError::InvalidArgument {
                name: "modes",
                value: n as f64,
                reason: "the number of Ritz functions must be in 1..=6",
            });
        }
        if !(l.is_finite() && l > 0.0) {
            return Err(ModelError::InvalidArgument {
                name: "l",
                value: l,
                reason: "the beam length must be finite and > 0",
            });
        }
        let (gx, gw) = gauss_legendre::<NQ_BEAM>();
        // Bending inner product ∫₀¹ f″ g″ dξ by quadrature.
        let inner = |f: &[f64; NCOEF], g: &[f64; NCOEF]| -> f64 {
            let (f2, g2) = (dxi(&dxi(f)), dxi(&dxi(g)));
            gx.iter()
                .zip(&gw)
                .map(|(x, w)| {
                    let xi = 0.5 * (x + 1.0);
                    0.5 * w * horner(&f2, xi) * horner(&g2, xi)
                })
                .sum()
        };
        let mut xi_coef = [[0.0; NCOEF]; MAX_MODES];
        xi_coef[0][2] = 1.5;
        xi_coef[0][3] = -0.5;
        let norm1 = inner(&xi_coef[0], &xi_coef[0]); // = 3
        for k in 1..n {
            let mut psi = [0.0; NCOEF];
            psi[k + 2] = 1.0; // ξ^(k+2): ξ³, ξ⁴, …
                              // Modified Gram-Schmidt, twice for robustness.
            for _ in 0..2 {
                for phi_j in &xi_coef[..k] {
                    let proj = inner(&psi, phi_j) / inner(phi_j, phi_j);
                    for (p, c) in psi.iter_mut().zip(phi_j) {
                        *p -= proj * c;
                    }
                }
            }
            let mut s = (norm1 / inner(&psi, &psi)).sqrt();
            // Sign: positive tip value (all of them have one, see the docs).
            if horner(&psi, 1.0) < 0.0 {
                s = -s;
            }
            for p in psi.iter_mut() {
                *p *= s;
            }
            xi_coef[k] = psi;
        }
        let mut coef = [[[0.0; NCOEF]; MAX_MODES]; 4];
        for i in 0..n {
            let mut c = xi_coef[i];
            for (k, ck) in coef.iter_mut().enumerate() {
                let scale = l.powi(-(k as i32));
                for (dst, src) in ck[i].iter_mut().zip(&c) {
                    *dst = src * scale;
                }
                c = dxi(&c);
            }
        }
        Ok(RitzBasis { n, l, coef })
    }

    /// Number of functions N.
    pub fn modes(&self) -> usize {
        self.n
    }

    /// Beam length l \[m\].
    pub fn length(&self) -> f64 {
        self.l
    }

    /// The coefficients c_j of φᵢ(x) = Σ_j c_j (x/l)^j, j = 0..=7 (i from 0).
    pub fn coefficients(&self, i: usize) -> [f64; NCOEF] {
        self.coef[0][i.min(MAX_MODES - 1)]
    }

    /// d^kφᵢ/dx^k at height `x` \[m\] for all i (k = 0..=3; entries ≥ N are 0).
    pub fn eval(&self, k: usize, x: f64) -> [f64; MAX_MODES] {
        let mut out = [0.0; MAX_MODES];
        self.eval_into(k.min(3), x, &mut out);
        out
    }

    fn eval_into(&self, k: usize, x: f64, out: &mut [f64; MAX_MODES]) {
        let xi = x / self.l;
        for (o, c) in out.iter_mut().zip(&self.coef[k]).take(self.n) {
            *o = horner(c, xi);
        }
    }

    fn vec(&self, k: usize, x: f64) -> Vec6 {
        let mut a = [0.0; MAX_MODES];
        self.eval_into(k, x, &mut a);
        Vec6::from(a)
    }
}

/// The beam's matrices at one κ (N×N, or N-vectors), assembled by quadrature.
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

/// The truth plant (see the module docs). Implements [`Plant`].
#[derive(Debug, Clone)]
pub struct TruthPlant {
    p: Params,
    cfg: TruthConfig,
    basis: RitzBasis,
    // κ-independent parts (padded 6×6).
    m_beam: Mat,
    my_beam: Vec6,
    k_el: Mat,
    k_g0: Mat,
    d: Mat,
    // Gauss points on [0, 1] for the cage integral.
    cq_x: [f64; NQ_CAGE],
    cq_w: [f64; NQ_CAGE],
    h_max: f64,
    x: StateVec,
    last_v_S: f64,
    t: f64,
}

impl TruthPlant {
    /// A plant at rest at carriage position `y_S` and cage height `x_K`
    /// (0 <= x_K <= l), with its own parameters `p`.
    pub fn new(p: Params, cfg: TruthConfig, y_S: f64, x_K: f64) -> Result<Self, ModelError> {
        p.validate()?;
        cfg.validate()?;
        let n = cfg.modes;
        let basis = RitzBasis::new(n, p.l)?;
        let l = p.l;
        let (gx, gw) = gauss_legendre::<NQ_BEAM>();
        let mut m_beam = Mat::zeros();
        let mut my_beam = Vec6::zeros();
        let mut k_el = Mat::zeros();
        let mut k_g0 = Mat::zeros();
        for (xg, wg) in gx.iter().zip(&gw) {
            let x = 0.5 * l * (xg + 1.0);
            let w = 0.5 * l * wg;
            let (f0, f1, f2) = (basis.vec(0, x), basis.vec(1, x), basis.vec(2, x));
            m_beam += (f0 * f0.transpose()) * (w * p.rho * p.A)
                + (f1 * f1.transpose()) * (w * p.rho * p.I_zB);
            my_beam += f0 * (w * p.rho * p.A);
            k_el += (f2 * f2.transpose()) * (w * p.E * p.I_zB);
            let axial = p.rho * p.A * p.g * (l - x) + p.m_E * p.g;
            k_g0 -= (f1 * f1.transpose()) * (w * axial);
        }
        let tip = basis.vec(0, l);
        m_beam += (tip * tip.transpose()) * p.m_E;
        my_beam += tip * p.m_E;
        for i in n..MAX_MODES {
            m_beam[(i, i)] = 1.0;
        }
        let d = k_el * p.k_d;
        let (cx, cw) = gauss_legendre::<NQ_CAGE>();
        let mut cq_x = [0.0; NQ_CAGE];
        let mut cq_w = [0.0; NQ_CAGE];
        for i in 0..NQ_CAGE {
            cq_x[i] = 0.5 * (cx[i] + 1.0);
            cq_w[i] = 0.5 * cw[i];
        }
        let mut plant = TruthPlant {
            p,
            cfg,
            basis,
            m_beam,
            my_beam,
            k_el,
            k_g0,
            d,
            cq_x,
            cq_w,
            h_max: f64::INFINITY,
            x: StateVec::zeros(),
            last_v_S: 0.0,
            t: 0.0,
        };
        plant.h_max = plant.compute_h_max()?;
        plant.set_state(&TruthState {
            y_S,
            x_K,
            ..TruthState::default()
        })?;
        Ok(plant)
    }

    /// The RK4 stability guard: 2 / |λ|max, with |λ|max bounding the fastest
    /// eigenvalue of the clamped beam (max(ω, k_d ω_el²)-style bound over
    /// κ ∈ {0, ¼, ½, ¾, 1}) and of the drives.
    fn compute_h_max(&self) -> Result<f64, ModelError> {
        let mut lam: f64 = 1.0 / self.p.T_1y;
        lam = lam.max(1.0 / self.p.T_1x);
        if let Drive::SecondOrder { omega, zeta } = self.cfg.drive {
            lam = lam.max(omega * (zeta + (zeta * zeta + 1.0).sqrt()) * 2.0);
        }
        for kappa in [0.0, 0.25, 0.5, 0.75, 1.0] {
            let bm = self.matrices(kappa)?;
            let w2_max = max_gen_eig(&bm.k, &bm.m_qq)?;
            let d_max = max_gen_eig(&bm.d, &bm.m_qq)?;
            lam = lam.max(w2_max.max(0.0).sqrt()).max(d_max);
        }
        Ok(2.0 / lam)
    }

    /// The configuration.
    pub fn config(&self) -> &TruthConfig {
        &self.cfg
    }

    /// The plant's own parameters.
    pub fn params(&self) -> &Params {
        &self.p
    }

    /// The Ritz basis.
    pub fn basis(&self) -> &RitzBasis {
        &self.basis
    }

    /// Number of Ritz functions N.
    pub fn modes(&self) -> usize {
        self.cfg.modes
    }

    /// Simulated time \[s\] (sum of the `dt` of all steps since construction).
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The largest RK4 sub-step the plant accepts \[s\] (stability guard).
    pub fn max_substep(&self) -> f64 {
        self.h_max
    }

    /// The number of RK4 sub-steps a step of `dt` seconds uses:
    /// max(config.substeps, ⌈dt / max_substep⌉).
    pub fn substeps_for(&self, dt: f64) -> usize {
        let guard = (dt / self.h_max).ceil();
        if guard.is_finite() && guard > self.cfg.substeps as f64 {
            guard as usize
        } else {
            self.cfg.substeps
        }
    }

    /// Sets the minimum number of RK4 sub-steps per step (>= 1).
    pub fn set_substeps(&mut self, substeps: usize) -> Result<(), ModelError> {
        let cfg = TruthConfig {
            substeps,
            ..self.cfg
        };
        cfg.validate()?;
        self.cfg = cfg;
        Ok(())
    }

    /// M, D, K of the beam at κ, N×N (allocates; not for hot paths).
    pub fn matrices(&self, kappa: f64) -> Result<BeamMatrices, ModelError> {
        crate::matrices::check_kappa(kappa)?;
        let n = self.cfg.modes;
        let (m, my, k) = self.kappa_matrices(kappa * self.p.l);
        let p = &self.p;
        Ok(BeamMatrices {
            m_yy: p.m_S + p.rho * p.A * p.l + p.m_K + p.m_E,
            m_qy: DVector::from_iterator(n, my.iter().take(n).copied()),
            m_qq: DMatrix::from_fn(n, n, |i, j| m[(i, j)]),
            d: DMatrix::from_fn(n, n, |i, j| self.d[(i, j)]),
            k: DMatrix::from_fn(n, n, |i, j| k[(i, j)]),
            k_elastic: DMatrix::from_fn(n, n, |i, j| self.k_el[(i, j)]),
        })
    }

    /// The first N bending frequencies \[Hz\] with the carriage clamped
    /// (velocity-controlled, y_S prescribed): the pencil (K(κ), M_qq(κ)).
    pub fn frequencies(&self, kappa: f64) -> Result<Vec<f64>, ModelError> {
        let bm = self.matrices(kappa)?;
        gen_eig_hz(&bm.k, &bm.m_qq, 0)
    }

    /// The first N bending frequencies \[Hz\] with a free carriage
    /// (force-driven model (4) without force): the (N+1)×(N+1) pencil with
    /// q = \[y_S, q₁..q_N\]; its rigid-body zero is dropped.
    pub fn frequencies_free(&self, kappa: f64) -> Result<Vec<f64>, ModelError> {
        let bm = self.matrices(kappa)?;
        let n = self.cfg.modes;
        let m = DMatrix::from_fn(n + 1, n + 1, |i, j| match (i, j) {
            (0, 0) => bm.m_yy,
            (0, j) => bm.m_qy[j - 1],
            (i, 0) => bm.m_qy[i - 1],
            (i, j) => bm.m_qq[(i - 1, j - 1)],
        });
        let k = DMatrix::from_fn(n + 1, n + 1, |i, j| {
            if i == 0 || j == 0 {
                0.0
            } else {
                bm.k[(i - 1, j - 1)]
            }
        });
        gen_eig_hz(&k, &m, 1)
    }

    /// κ-dependent padded matrices at cage height `xk`: (M_qq, M_qy, K).
    fn kappa_matrices(&self, xk: f64) -> (Mat, Vec6, Mat) {
        let p = &self.p;
        let xk = xk.clamp(0.0, p.l);
        let a = self.basis.vec(0, xk);
        let b = self.basis.vec(1, xk);
        let m = self.m_beam + (a * a.transpose()) * p.m_K + (b * b.transpose()) * p.theta_K;
        let my = self.my_beam + a * p.m_K;
        let k = self.k_el + self.k_g0 + self.cage_geometric_stiffness(xk);
        (m, my, k)
    }

    /// −m_K g ∫₀^{x_K} φ′φ′ᵀ dx (Gauss-Legendre on \[0, x_K\]).
    fn cage_geometric_stiffness(&self, xk: f64) -> Mat {
        let mut k = Mat::zeros();
        if xk <= 0.0 {
            return k;
        }
        for (xg, wg) in self.cq_x.iter().zip(&self.cq_w) {
            let f1 = self.basis.vec(1, xk * xg);
            k -= (f1 * f1.transpose()) * (xk * wg * self.p.m_K * self.p.g);
        }
        k
    }

    /// The state derivative for commands (v_S, v_K).
    fn deriv(&self, x: &StateVec, v_S: f64, v_K: f64) -> StateVec {
        let p = &self.p;
        let yd = x[IYD];
        let (ydd, y3) = match self.cfg.drive {
            Drive::FirstOrder => ((v_S - yd) / p.T_1y, 0.0),
            Drive::SecondOrder { omega, zeta } => (
                x[IYDD],
                omega * omega * (v_S - yd) - 2.0 * zeta * omega * x[IYDD],
            ),
        };
        let xk = x[IX].clamp(0.0, p.l);
        let xkd = x[IXD];
        let xkdd = (v_K - xkd) / p.T_1x;
        let q = x.fixed_rows::<MAX_MODES>(IQ).into_owned();
        let qd = x.fixed_rows::<MAX_MODES>(IQD).into_owned();

        let qdd = self.beam_acceleration(xk, xkd, xkdd, ydd, &q, &qd);

        let mut dx = StateVec::zeros();
        dx[IY] = yd;
        dx[IYD] = ydd;
        dx[IYDD] = y3;
        dx[IX] = xkd;
        dx[IXD] = xkdd;
        dx.fixed_rows_mut::<MAX_MODES>(IQ).copy_from(&qd);
        dx.fixed_rows_mut::<MAX_MODES>(IQD).copy_from(&qdd);
        dx
    }

    /// q̈ from the beam's Lagrange equations (module docs).
    fn beam_acceleration(
        &self,
        xk: f64,
        xkd: f64,
        xkdd: f64,
        ydd: f64,
        q: &Vec6,
        qd: &Vec6,
    ) -> Vec6 {
        let p = &self.p;
        let (m, my, k) = self.kappa_matrices(xk);
        let a = self.basis.vec(0, xk);
        let b = self.basis.vec(1, xk);
        let c = self.basis.vec(2, xk);
        let d3 = self.basis.vec(3, xk);
        let s_k = 2.0 * xkd * b.dot(qd) + xkd * xkd * c.dot(q) + xkdd * b.dot(q);
        let s_t = 2.0 * xkd * c.dot(qd) + xkd * xkd * d3.dot(q) + xkdd * c.dot(q);
        let rhs = -(my * ydd) - self.d * qd - k * q - a * (p.m_K * s_k) - b * (p.theta_K * s_t);
        match m.cholesky() {
            Some(ch) => ch.solve(&rhs),
            // M_qq is a sum of a positive definite beam mass and positive
            // semi-definite point masses: never singular for valid Params.
            None => Vec6::from_element(f64::NAN),
        }
    }

    /// Sets the full state (e.g. the deflected beam at rest of Fig. 8).
    /// With the first-order drive `y_S_ddot` is ignored.
    pub fn set_state(&mut self, s: &TruthState) -> Result<(), ModelError> {
        let scalars = [
            ("y_S", s.y_S),
            ("y_S_dot", s.y_S_dot),
            ("y_S_ddot", s.y_S_ddot),
            ("x_K", s.x_K),
            ("x_K_dot", s.x_K_dot),
        ];
        for (name, v) in scalars {
            if !v.is_finite() {
                return Err(ModelError::InvalidArgument {
                    name,
                    value: v,
                    reason: "the plant state must be finite",
                });
            }
        }
        for (i, (q, qd)) in s.q.iter().zip(&s.q_dot).enumerate() {
            if !q.is_finite() || !qd.is_finite() {
                return Err(ModelError::InvalidArgument {
                    name: "q / q_dot",
                    value: if q.is_finite() { *qd } else { *q },
                    reason: "the Ritz coordinates must be finite",
                });
            }
            if i >= self.cfg.modes && (*q != 0.0 || *qd != 0.0) {
                return Err(ModelError::InvalidArgument {
                    name: "q / q_dot",
                    value: if *q != 0.0 { *q } else { *qd },
                    reason: "coordinates beyond the number of Ritz functions must be 0",
                });
            }
        }
        check_height(s.x_K, self.p.l)?;
        let mut x = StateVec::zeros();
        x[IY] = s.y_S;
        x[IYD] = s.y_S_dot;
        x[IYDD] = match self.cfg.drive {
            Drive::FirstOrder => 0.0,
            Drive::SecondOrder { .. } => s.y_S_ddot,
        };
        x[IX] = s.x_K;
        x[IXD] = s.x_K_dot;
        for i in 0..MAX_MODES {
            x[IQ + i] = s.q[i];
            x[IQD + i] = s.q_dot[i];
        }
        self.x = x;
        // The first-order drive's acceleration follows from the command;
        // assume the command that holds the present velocity.
        self.last_v_S = s.y_S_dot;
        Ok(())
    }

    /// The full state.
    pub fn truth_state(&self) -> TruthState {
        let mut q = [0.0; MAX_MODES];
        let mut q_dot = [0.0; MAX_MODES];
        for i in 0..MAX_MODES {
            q[i] = self.x[IQ + i];
            q_dot[i] = self.x[IQD + i];
        }
        TruthState {
            y_S: self.x[IY],
            y_S_dot: self.x[IYD],
            y_S_ddot: self.carriage_acceleration(),
            x_K: self.x[IX],
            x_K_dot: self.x[IXD],
            q,
            q_dot,
        }
    }

    fn carriage_acceleration(&self) -> f64 {
        match self.cfg.drive {
            Drive::FirstOrder => (self.last_v_S - self.x[IYD]) / self.p.T_1y,
            Drive::SecondOrder { .. } => self.x[IYDD],
        }
    }

    /// Deflects the beam at rest: v(l) = `delta` \[m\], q̇ = 0, distributed
    /// over the Ritz coordinates by `shape` at the present κ. Carriage and
    /// cage states are unchanged.
    pub fn set_tip_deflection(
        &mut self,
        delta: f64,
        shape: DeflectionShape,
    ) -> Result<(), ModelError> {
        if !delta.is_finite() {
            return Err(ModelError::InvalidArgument {
                name: "tip deflection",
                value: delta,
                reason: "must be finite",
            });
        }
        let n = self.cfg.modes;
        let mut s = self.truth_state();
        s.q = [0.0; MAX_MODES];
        s.q_dot = [0.0; MAX_MODES];
        match shape {
            DeflectionShape::FirstRitzOnly => s.q[0] = delta,
            DeflectionShape::StaticTipLoad => {
                let (_, _, mut k) = self.kappa_matrices(self.x[IX]);
                for i in n..MAX_MODES {
                    k[(i, i)] = 1.0;
                }
                let tip = self.basis.vec(0, self.p.l);
                let u = k
                    .cholesky()
                    .ok_or(ModelError::Singular("K(kappa) of the truth plant"))?
                    .solve(&tip);
                let scale = delta / tip.dot(&u);
                for i in 0..n {
                    s.q[i] = u[i] * scale;
                }
            }
        }
        self.set_state(&s)
    }

    /// The Ritz coordinates q₁..q_N \[m\].
    pub fn modal_coordinates(&self) -> &[f64] {
        &self.x.as_slice()[IQ..IQ + self.cfg.modes]
    }

    /// The Ritz velocities q̇₁..q̇_N \[m/s\].
    pub fn modal_velocities(&self) -> &[f64] {
        &self.x.as_slice()[IQD..IQD + self.cfg.modes]
    }

    fn q(&self) -> Vec6 {
        self.x.fixed_rows::<MAX_MODES>(IQ).into_owned()
    }

    fn qd(&self) -> Vec6 {
        self.x.fixed_rows::<MAX_MODES>(IQD).into_owned()
    }

    /// Beam deflection v(x) at height `x` \[m\] with all modes.
    pub fn deflection_at(&self, x: f64) -> f64 {
        self.basis.vec(0, x).dot(&self.q())
    }

    /// Tip deflection v(l) \[m\] with all modes.
    pub fn tip_deflection(&self) -> f64 {
        self.deflection_at(self.p.l)
    }

    /// Cage (TCP) horizontal position y_K = y_S + v(x_K) with all modes \[m\].
    pub fn cage_position(&self) -> f64 {
        self.x[IY] + self.deflection_at(self.x[IX])
    }

    /// What the strain gauges at the beam foot see, as the equivalent tip
    /// deflection of the first Ritz function: v″(0)/φ₁″(0) =
    /// Σ φᵢ″(0) qᵢ / φ₁″(0) \[m\] (includes the higher modes).
    pub fn gauge_deflection(&self) -> f64 {
        let c = self.basis.vec(2, 0.0);
        c.dot(&self.q()) / c[0]
    }

    /// The total mechanical energy T + V of the Lagrangian (issue 5) \[J\]:
    /// the kinetic energy of the carriage, beam, cage (horizontal and
    /// rotation) and end mass, and the bending/geometric potential ½ qᵀK(κ)q.
    /// The cage's vertical kinetic energy ½ m_K ẋ_K² is not in T (nor in the
    /// paper's M11). Conserved when k_d = 0 and carriage and cage are at rest.
    pub fn energy(&self) -> f64 {
        let p = &self.p;
        let (q, qd) = (self.q(), self.qd());
        let (yd, xk, xkd) = (self.x[IYD], self.x[IX], self.x[IXD]);
        let (m, my, k) = self.kappa_matrices(xk);
        let b = self.basis.vec(1, xk);
        let c = self.basis.vec(2, xk);
        let a = self.basis.vec(0, xk);
        let m_tot = p.m_S + p.rho * p.A * p.l + p.m_K + p.m_E;
        let bq = xkd * b.dot(&q);
        let cq = xkd * c.dot(&q);
        let t = 0.5 * m_tot * yd * yd
            + yd * my.dot(&qd)
            + 0.5 * qd.dot(&(m * qd))
            + p.m_K * (yd + a.dot(&qd)) * bq
            + 0.5 * p.m_K * bq * bq
            + p.theta_K * b.dot(&qd) * cq
            + 0.5 * p.theta_K * cq * cq;
        t + 0.5 * q.dot(&(k * q))
    }
}

/// Largest eigenvalue of the symmetric pencil (a, m), m positive definite.
fn max_gen_eig(a: &DMatrix<f64>, m: &DMatrix<f64>) -> Result<f64, ModelError> {
    let ev = gen_eig(a, m)?;
    Ok(ev.iter().copied().fold(f64::NEG_INFINITY, f64::max))
}

/// Eigenvalues of the symmetric pencil (a, m), ascending.
fn gen_eig(a: &DMatrix<f64>, m: &DMatrix<f64>) -> Result<Vec<f64>, ModelError> {
    let ch = m
        .clone()
        .cholesky()
        .ok_or(ModelError::Singular("mass matrix of the truth plant"))?;
    let l = ch.l();
    let li = l
        .clone()
        .try_inverse()
        .ok_or(ModelError::Singular("Cholesky factor of the mass matrix"))?;
    let s = &li * a * li.transpose();
    let s = (&s + s.transpose()) * 0.5;
    let mut ev: Vec<f64> = s.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    Ok(ev)
}

/// Frequencies \[Hz\] of the pencil (k, m), ascending, the first `skip` dropped.
fn gen_eig_hz(k: &DMatrix<f64>, m: &DMatrix<f64>, skip: usize) -> Result<Vec<f64>, ModelError> {
    let ev = gen_eig(k, m)?;
    Ok(ev
        .iter()
        .skip(skip)
        .map(|w2| w2.max(0.0).sqrt() / (2.0 * std::f64::consts::PI))
        .collect())
}

impl Plant for TruthPlant {
    /// Advances by `dt` with RK4, [`TruthPlant::substeps_for`]`(dt)` sub-steps.
    /// On error (bad input, the cage leaves the beam, a non-finite state) the
    /// plant is unchanged.
    fn step(&mut self, v_S: f64, v_K: f64, dt: f64) -> Result<(), ModelError> {
        check_step_inputs(v_S, v_K, dt)?;
        let n = self.substeps_for(dt);
        let h = dt / n as f64;
        let mut x = self.x;
        for _ in 0..n {
            let k1 = self.deriv(&x, v_S, v_K);
            let k2 = self.deriv(&(x + k1 * (0.5 * h)), v_S, v_K);
            let k3 = self.deriv(&(x + k2 * (0.5 * h)), v_S, v_K);
            let k4 = self.deriv(&(x + k3 * h), v_S, v_K);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        check_height(x[IX], self.p.l)?;
        if let Some(bad) = x.iter().find(|v| !v.is_finite()) {
            return Err(ModelError::InvalidArgument {
                name: "truth plant state",
                value: *bad,
                reason: "the integration diverged",
            });
        }
        self.x = x;
        self.last_v_S = v_S;
        self.t += dt;
        Ok(())
    }

    fn state(&self) -> PlantState {
        PlantState {
            y_S: self.x[IY],
            v_1: self.x[IQ],
            y_S_dot: self.x[IYD],
            v_1_dot: self.x[IQD],
            x_K: self.x[IX],
            x_K_dot: self.x[IXD],
            y_K: self.cage_position(),
        }
    }

    fn length(&self) -> f64 {
        self.p.l
    }

    fn set_payload(&mut self, m_K: f64) -> Result<(), ModelError> {
        // The cage terms are evaluated from `p` at every step; the cached
        // κ-independent beam matrices do not contain m_K.
        self.p = self.p.with("m_K", m_K)?;
        Ok(())
    }
}
