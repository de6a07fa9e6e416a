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
    /// `phi[k][j]`: coefficient of ξ^j of d^kφ/dx^k, k = 0..=3.
    phi: [[SVector<f64, N>; NCOEF]; 4],
    m_beam: SMatrix<f64, N, N>,
    my_beam: SVector<f64, N>,
    /// K_el + K_g0 \[N/m\].
    k0: SMatrix<f64, N, N>,
    /// `cage[j]`: coefficient of ξ^j of P(ξ) \[1/m\].
    cage: [SMatrix<f64, N, N>; NCAGE],
    /// `l / m` for m = 0..NCAGE (m = 0 unused): the weights of P(ξ) q.
    l_over: [f64; NCAGE],
    /// The same data as plain arrays for the stage (matrices by columns).
    hot: Hot<N>,
}

/// The stage's data as plain arrays: fixed-length loops the compiler
/// unrolls and vectorises.
#[derive(Debug, Clone)]
struct Hot<const N: usize> {
    phi: [[[f64; N]; NCOEF]; 4],
    minv_phi: [[[f64; N]; NCOEF]; 2],
    m_beam_inv: [[f64; N]; N],
    my_beam: [f64; N],
    k0: [[f64; N]; N],
    d: [[f64; N]; N],
}

/// Σ_j c_j ξ^j for vector coefficients (Horner), arrays.
#[inline(always)]
fn horner_arr<const N: usize>(c: &[[f64; N]], xi: f64) -> [f64; N] {
    let (last, rest) = c.split_last().expect("at least one coefficient");
    let mut acc = *last;
    for cj in rest.iter().rev() {
        for i in 0..N {
            acc[i] = acc[i] * xi + cj[i];
        }
    }
    acc
}

#[inline(always)]
fn dot<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    let mut s = 0.0;
    for i in 0..N {
        s += a[i] * b[i];
    }
    s
}

/// m v for m stored by columns (a sum of scaled columns: independent lanes).
#[inline(always)]
fn matvec<const N: usize>(cols: &[[f64; N]; N], v: &[f64; N]) -> [f64; N] {
    let mut out = [0.0; N];
    for (col, vj) in cols.iter().zip(v) {
        for i in 0..N {
            out[i] += col[i] * vj;
        }
    }
    out
}

fn columns<const N: usize>(m: &SMatrix<f64, N, N>) -> [[f64; N]; N] {
    let mut c = [[0.0; N]; N];
    for (j, col) in c.iter_mut().enumerate() {
        for (i, e) in col.iter_mut().enumerate() {
            *e = m[(i, j)];
        }
    }
    c
}

fn arrays<const N: usize, const K: usize>(
    c: &[[SVector<f64, N>; NCOEF]; K],
) -> [[[f64; N]; NCOEF]; K] {
    let mut out = [[[0.0; N]; NCOEF]; K];
    for (o, ci) in out.iter_mut().zip(c) {
        for (oj, cj) in o.iter_mut().zip(ci) {
            *oj = (*cj).into();
        }
    }
    out
}

/// Σ_j c_j ξ^j for vector coefficients (Horner).
#[inline(always)]
fn horner_vec<const N: usize>(c: &[SVector<f64, N>], xi: f64) -> SVector<f64, N> {
    let (last, rest) = c.split_last().expect("at least one coefficient");
    rest.iter().rev().fold(*last, |acc, cj| acc * xi + cj)
}

impl<const N: usize> Coeffs<N> {
    /// Coefficients used of φ: degree max(3, N + 1), φ₁ being a cubic.
    const NC: usize = if N + 2 > 4 { N + 2 } else { 4 };
    /// Coefficients used of P (degree 2 (NC − 2) + 1).
    const NP: usize = 2 * Self::NC - 2;

    /// The coefficients from the basis and κ-independent matrices of `quad`.
    fn new(quad: &Quadrature) -> Result<Self, ModelError> {
        let basis = &quad.basis;
        debug_assert_eq!(basis.modes(), N);
        let nc = Self::NC;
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
        let my_beam: SVector<f64, N> = quad.my_beam.fixed_rows::<N>(0).into_owned();
        let k0: SMatrix<f64, N, N> = (quad.k_el + quad.k_g0)
            .fixed_view::<N, N>(0, 0)
            .into_owned();
        let d: SMatrix<f64, N, N> = quad.d.fixed_view::<N, N>(0, 0).into_owned();
        let hot = Hot {
            phi: arrays(&phi),
            minv_phi: arrays(&minv_phi),
            m_beam_inv: columns(&m_beam_inv),
            my_beam: my_beam.into(),
            k0: columns(&k0),
            d: columns(&d),
        };
        Ok(Coeffs {
            l_over,
            l: basis.length(),
            phi,
            m_beam,
            my_beam,
            k0,
            cage,
            hot,
        })
    }

    /// d^kφ/dx^k at ξ (degree nc − 1 − k).
    #[inline(always)]
    fn phi(&self, k: usize, xi: f64) -> SVector<f64, N> {
        horner_vec(&self.phi[k][..Self::NC - k], xi)
    }

    /// P(ξ) q without forming P: with B_j the ξ^j coefficient of φ′ and
    /// β_k = B_kᵀ q, P(ξ) q = Σ_j B_j Σ_k β_k l ξ^(j+k+1) / (j+k+1).
    #[inline(always)]
    fn cage_integral_times(&self, xi: f64, q: &[f64; N]) -> [f64; N] {
        let nb = Self::NC - 1;
        let b1 = &self.hot.phi[1];
        let mut beta = [0.0; NCOEF];
        for k in 0..nb {
            beta[k] = dot(&b1[k], q);
        }
        // w_m = l ξ^m / m, m = 1..NP − 1.
        let mut w = [0.0; NCAGE];
        let mut pow = 1.0;
        for (wm, lm) in w[1..Self::NP].iter_mut().zip(&self.l_over[1..]) {
            pow *= xi;
            *wm = pow * lm;
        }
        let mut out = [0.0; N];
        for j in 0..nb {
            let mut gamma = 0.0;
            for k in 0..nb {
                gamma += beta[k] * w[j + k + 1];
            }
            for i in 0..N {
                out[i] += b1[j][i] * gamma;
            }
        }
        out
    }

    /// P(ξ) = ∫₀^{ξ l} φ′φ′ᵀ dx.
    #[inline(always)]
    fn cage_integral(&self, xi: f64) -> SMatrix<f64, N, N> {
        let (last, rest) = self.cage[..Self::NP]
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
        a: &[f64; N],
        b: &[f64; N],
        r: &[f64; N],
    ) -> [f64; N] {
        let h = &self.hot;
        let u = matvec(&h.m_beam_inv, r);
        let alpha = horner_arr(&h.minv_phi[0][..Self::NC], xi);
        let beta = horner_arr(&h.minv_phi[1][..Self::NC - 1], xi);
        let (g11, g12, g22) = (dot(a, &alpha), dot(a, &beta), dot(b, &beta));
        let (w0, w1) = (p.m_K * dot(a, &u), p.theta_K * dot(b, &u));
        let (s00, s01) = (1.0 + p.m_K * g11, p.m_K * g12);
        let (s10, s11) = (p.theta_K * g12, 1.0 + p.theta_K * g22);
        let inv_det = 1.0 / (s00 * s11 - s01 * s10);
        let z0 = (s11 * w0 - s01 * w1) * inv_det;
        let z1 = (s00 * w1 - s10 * w0) * inv_det;
        let mut out = u;
        for i in 0..N {
            out[i] -= alpha[i] * z0 + beta[i] * z1;
        }
        out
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
        let h = &self.hot;
        let mut q = [0.0; N];
        let mut qd = [0.0; N];
        for i in 0..N {
            q[i] = x[IQ + i];
            qd[i] = x[IQD + i];
        }
        let xi = xk / self.l;
        let a = horner_arr(&h.phi[0][..Self::NC], xi);
        let b = horner_arr(&h.phi[1][..Self::NC - 1], xi);
        let c = horner_arr(&h.phi[2][..Self::NC - 2], xi);
        let d3 = horner_arr(&h.phi[3][..Self::NC - 3], xi);
        let s_k = 2.0 * xkd * dot(&b, &qd) + xkd * xkd * dot(&c, &q) + xkdd * dot(&b, &q);
        let s_t = 2.0 * xkd * dot(&c, &qd) + xkd * xkd * dot(&d3, &q) + xkdd * dot(&c, &q);
        let k0q = matvec(&h.k0, &q);
        let pq = self.cage_integral_times(xi, &q);
        let dqd = matvec(&h.d, &qd);
        let (mkg, fk, ft) = (p.m_K * p.g, p.m_K * s_k, p.theta_K * s_t);
        let mut rhs = [0.0; N];
        for i in 0..N {
            rhs[i] = -(h.my_beam[i] + a[i] * p.m_K) * ydd
                - dqd[i]
                - (k0q[i] - pq[i] * mkg)
                - a[i] * fk
                - b[i] * ft;
        }
        let qdd = self.solve_mass(p, xi, &a, &b, &rhs);
        for (i, v) in qdd.iter().enumerate() {
            dx[IQD + i] = *v;
        }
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
