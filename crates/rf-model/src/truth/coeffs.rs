//! The κ-dependent beam matrices as polynomials in ξ_K = x_K/l, their
//! coefficients computed once at construction, and the RK4 stage's q̈.
//!
//! With a = φ(x_K), b = φ′(x_K) every κ-dependent entry is a polynomial:
//! M_qq = M_beam + m_K a aᵀ + θ_K b bᵀ, M_qy = m_beam + m_K a and
//! K = K_el + K_g0 − m_K g P(ξ_K), P(ξ) = ∫₀^{ξ l} φ′φ′ᵀ dx (degree ≤ 13,
//! exact: the indicator integral needs no quadrature). Only m_K, θ_K and g
//! multiply the coefficients at a stage, so a payload change needs no
//! recomputation.
//!
//! q̈ = M_qq⁻¹ r with M_qq a rank-2 update of M_beam (Woodbury):
//! M_qq⁻¹ r = u − [α β] (I + C G)⁻¹ C [a b]ᵀ u, u = M_beam⁻¹ r,
//! α = M_beam⁻¹ a, β = M_beam⁻¹ b (polynomials too), C = diag(m_K, θ_K),
//! G = [a b]ᵀ [α β]; I + C G is similar to I + C^½ G C^½ ≥ I, never singular.

use super::reference::Quadrature;
use super::{BeamModel, Mat, StateVec, Vec6, IQ, IQD, MAX_MODES, NCOEF};
use crate::error::ModelError;
use crate::params::Params;
use nalgebra::{SMatrix, SVector};

/// Number of coefficients of P(ξ) (degree ≤ 2·6 + 1).
const NCAGE: usize = 2 * MAX_MODES + 2;

/// The polynomial coefficients of the beam with N Ritz functions.
#[derive(Debug, Clone)]
pub(super) struct Coeffs<const N: usize> {
    l: f64,
    /// Coefficients used of φ (degree max(3, N + 1) + 1).
    nc: usize,
    /// Coefficients used of P.
    ncage: usize,
    /// `phi[k][j]`: coefficient of ξ^j of d^kφ/dx^k, k = 0..=3.
    phi: [[SVector<f64, N>; NCOEF]; 4],
    /// `minv_phi[k][j]`: M_beam⁻¹ `phi[k][j]`, k = 0, 1.
    minv_phi: [[SVector<f64, N>; NCOEF]; 2],
    m_beam: SMatrix<f64, N, N>,
    m_beam_inv: SMatrix<f64, N, N>,
    my_beam: SVector<f64, N>,
    /// K_el + K_g0 \[N/m\].
    k0: SMatrix<f64, N, N>,
    /// D = k_d K_el \[N s/m\].
    d: SMatrix<f64, N, N>,
    /// `cage[j]`: coefficient of ξ^j of P(ξ) \[1/m\].
    cage: [SMatrix<f64, N, N>; NCAGE],
    /// `l / m` for m = 0..NCAGE (m = 0 unused): the weights of P(ξ) q.
    l_over: [f64; NCAGE],
}

/// Σ_j c_j ξ^j for vector coefficients (Horner).
#[inline(always)]
fn horner_vec<const N: usize>(c: &[SVector<f64, N>], xi: f64) -> SVector<f64, N> {
    let (last, rest) = c.split_last().expect("at least one coefficient");
    rest.iter().rev().fold(*last, |acc, cj| acc * xi + cj)
}

impl<const N: usize> Coeffs<N> {
    /// The coefficients from the basis and κ-independent matrices of `quad`.
    fn new(quad: &Quadrature) -> Result<Self, ModelError> {
        let basis = &quad.basis;
        debug_assert_eq!(basis.modes(), N);
        let nc = (N + 2).max(4);
        let ncage = 2 * nc - 2;
        let mut phi = [[SVector::<f64, N>::zeros(); NCOEF]; 4];
        for (k, phi_k) in phi.iter_mut().enumerate() {
            for (j, c) in phi_k.iter_mut().enumerate() {
                for i in 0..N {
                    c[i] = basis.coef[k][i][j];
                }
            }
        }
        let m_beam: SMatrix<f64, N, N> = quad.m_beam.fixed_view::<N, N>(0, 0).into_owned();
        let m_beam_inv = m_beam
            .cholesky()
            .ok_or(ModelError::Singular("beam mass matrix of the truth plant"))?
            .inverse();
        let mut minv_phi = [[SVector::<f64, N>::zeros(); NCOEF]; 2];
        for (k, m_k) in minv_phi.iter_mut().enumerate() {
            for (dst, src) in m_k.iter_mut().zip(&phi[k]) {
                *dst = m_beam_inv * src;
            }
        }
        // P(ξ) = l Σ_{j,k} B_j B_kᵀ ξ^(j+k+1) / (j+k+1), B_j the ξ^j
        // coefficient of φ′.
        let mut cage = [SMatrix::<f64, N, N>::zeros(); NCAGE];
        for j in 0..nc - 1 {
            for k in 0..nc - 1 {
                let e = j + k + 1;
                cage[e] += phi[1][j] * phi[1][k].transpose() * (basis.length() / e as f64);
            }
        }
        let mut l_over = [0.0; NCAGE];
        for (m, w) in l_over.iter_mut().enumerate().skip(1) {
            *w = basis.length() / m as f64;
        }
        Ok(Coeffs {
            l_over,
            l: basis.length(),
            nc,
            ncage,
            phi,
            minv_phi,
            m_beam,
            m_beam_inv,
            my_beam: quad.my_beam.fixed_rows::<N>(0).into_owned(),
            k0: (quad.k_el + quad.k_g0)
                .fixed_view::<N, N>(0, 0)
                .into_owned(),
            d: quad.d.fixed_view::<N, N>(0, 0).into_owned(),
            cage,
        })
    }

    /// d^kφ/dx^k at ξ (degree nc − 1 − k).
    #[inline(always)]
    fn phi(&self, k: usize, xi: f64) -> SVector<f64, N> {
        horner_vec(&self.phi[k][..self.nc - k], xi)
    }

    /// P(ξ) q without forming P: with B_j the ξ^j coefficient of φ′ and
    /// β_k = B_kᵀ q, P(ξ) q = Σ_j B_j Σ_k β_k l ξ^(j+k+1) / (j+k+1).
    #[inline(always)]
    fn cage_integral_times(&self, xi: f64, q: &SVector<f64, N>) -> SVector<f64, N> {
        let nb = self.nc - 1;
        let mut beta = [0.0; NCOEF];
        for (b, c) in beta.iter_mut().zip(&self.phi[1][..nb]) {
            *b = c.dot(q);
        }
        let mut pow = [0.0; NCAGE];
        pow[0] = 1.0;
        for m in 1..self.ncage {
            pow[m] = pow[m - 1] * xi;
        }
        let mut out = SVector::<f64, N>::zeros();
        for (j, c) in self.phi[1][..nb].iter().enumerate() {
            let mut gamma = 0.0;
            for (k, b) in beta[..nb].iter().enumerate() {
                let m = j + k + 1;
                gamma += b * pow[m] * self.l_over[m];
            }
            out += c * gamma;
        }
        out
    }

    /// P(ξ) = ∫₀^{ξ l} φ′φ′ᵀ dx.
    #[inline(always)]
    fn cage_integral(&self, xi: f64) -> SMatrix<f64, N, N> {
        let (last, rest) = self.cage[..self.ncage]
            .split_last()
            .expect("at least one coefficient");
        rest.iter().rev().fold(*last, |acc, cj| acc * xi + cj)
    }

    /// K(κ) at ξ.
    #[inline(always)]
    fn stiffness(&self, p: &Params, xi: f64) -> SMatrix<f64, N, N> {
        self.k0 - self.cage_integral(xi) * (p.m_K * p.g)
    }

    /// M_qq(ξ)⁻¹ r (Woodbury, module docs).
    #[inline(always)]
    fn solve_mass(
        &self,
        p: &Params,
        xi: f64,
        a: &SVector<f64, N>,
        b: &SVector<f64, N>,
        r: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let u = self.m_beam_inv * r;
        let alpha = horner_vec(&self.minv_phi[0][..self.nc], xi);
        let beta = horner_vec(&self.minv_phi[1][..self.nc - 1], xi);
        let (g11, g12, g22) = (a.dot(&alpha), a.dot(&beta), b.dot(&beta));
        let (w0, w1) = (p.m_K * a.dot(&u), p.theta_K * b.dot(&u));
        let (s00, s01) = (1.0 + p.m_K * g11, p.m_K * g12);
        let (s10, s11) = (p.theta_K * g12, 1.0 + p.theta_K * g22);
        let det = s00 * s11 - s01 * s10;
        let z0 = (s11 * w0 - s01 * w1) / det;
        let z1 = (s00 * w1 - s10 * w0) / det;
        u - alpha * z0 - beta * z1
    }

    /// Padded (M_qq, M_qy, K) at cage height `xk` (as
    /// [`Quadrature::kappa_matrices`]).
    fn kappa_matrices(&self, p: &Params, xk: f64) -> (Mat, Vec6, Mat) {
        let xi = xk.clamp(0.0, p.l) / self.l;
        let a = self.phi(0, xi);
        let b = self.phi(1, xi);
        let m = self.m_beam + (a * a.transpose()) * p.m_K + (b * b.transpose()) * p.theta_K;
        let my = self.my_beam + a * p.m_K;
        let k = self.stiffness(p, xi);
        let mut mp = Mat::identity();
        let mut myp = Vec6::zeros();
        let mut kp = Mat::zeros();
        mp.fixed_view_mut::<N, N>(0, 0).copy_from(&m);
        myp.fixed_rows_mut::<N>(0).copy_from(&my);
        kp.fixed_view_mut::<N, N>(0, 0).copy_from(&k);
        (mp, myp, kp)
    }
}

impl<const N: usize> BeamModel for Coeffs<N> {
    #[inline]
    fn accelerate(&self, p: &Params, stage: [f64; 4], x: &StateVec, dx: &mut StateVec) {
        let [xk, xkd, xkdd, ydd] = stage;
        let q = x.fixed_rows::<N>(IQ);
        let qd = x.fixed_rows::<N>(IQD);
        let xi = xk / self.l;
        let a = self.phi(0, xi);
        let b = self.phi(1, xi);
        let c = self.phi(2, xi);
        let d3 = self.phi(3, xi);
        let s_k = 2.0 * xkd * b.dot(&qd) + xkd * xkd * c.dot(&q) + xkdd * b.dot(&q);
        let s_t = 2.0 * xkd * c.dot(&qd) + xkd * xkd * d3.dot(&q) + xkdd * c.dot(&q);
        let q = q.into_owned();
        let kq = self.k0 * q - self.cage_integral_times(xi, &q) * (p.m_K * p.g);
        let my = self.my_beam + a * p.m_K;
        let rhs = -(my * ydd) - self.d * qd - kq - a * (p.m_K * s_k) - b * (p.theta_K * s_t);
        let qdd = self.solve_mass(p, xi, &a, &b, &rhs);
        dx.fixed_rows_mut::<N>(IQD).copy_from(&qdd);
    }

    fn kappa_matrices(&self, p: &Params, xk: f64) -> (Mat, Vec6, Mat) {
        Coeffs::kappa_matrices(self, p, xk)
    }
}

/// The coefficients for the plant's N (one variant per N, so that every
/// loop and matrix is of fixed size).
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // one per plant, never moved on a hot path
pub(super) enum Fast {
    N1(Coeffs<1>),
    N2(Coeffs<2>),
    N3(Coeffs<3>),
    N4(Coeffs<4>),
    N5(Coeffs<5>),
    N6(Coeffs<6>),
}

/// Runs `$body` with `$c` bound to the [`Coeffs`] of `$fast`.
macro_rules! with_coeffs {
    ($fast:expr, $c:ident => $body:expr) => {
        match $fast {
            Fast::N1($c) => $body,
            Fast::N2($c) => $body,
            Fast::N3($c) => $body,
            Fast::N4($c) => $body,
            Fast::N5($c) => $body,
            Fast::N6($c) => $body,
        }
    };
}
pub(super) use with_coeffs;

impl Fast {
    /// The coefficients of the basis and matrices of `quad`.
    pub(super) fn new(quad: &Quadrature) -> Result<Self, ModelError> {
        Ok(match quad.basis.modes() {
            1 => Fast::N1(Coeffs::new(quad)?),
            2 => Fast::N2(Coeffs::new(quad)?),
            3 => Fast::N3(Coeffs::new(quad)?),
            4 => Fast::N4(Coeffs::new(quad)?),
            5 => Fast::N5(Coeffs::new(quad)?),
            _ => Fast::N6(Coeffs::new(quad)?),
        })
    }
}
