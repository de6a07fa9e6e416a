//! The Ritz basis: polynomials in ξ = x/l and Gauss-Legendre quadrature.

use super::{check_modes, Vec6, MAX_MODES, NCOEF};
use crate::error::ModelError;

/// Gauss-Legendre points on \[0, l\] for the beam integrals (exact for
/// the polynomial integrands of degree ≤ 31; the highest is 14).
pub(super) const NQ_BEAM: usize = 16;

pub(super) fn gauss_legendre<const N: usize>() -> ([f64; N], [f64; N]) {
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
pub(super) fn horner(c: &[f64; NCOEF], xi: f64) -> f64 {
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
    pub(super) coef: [[[f64; NCOEF]; MAX_MODES]; 4],
}

impl RitzBasis {
    /// The basis with N functions on a beam of length `l` (see the module docs).
    pub fn new(n: usize, l: f64) -> Result<Self, ModelError> {
        check_modes(n)?;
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

    pub(super) fn vec(&self, k: usize, x: f64) -> Vec6 {
        let mut a = [0.0; MAX_MODES];
        self.eval_into(k, x, &mut a);
        Vec6::from(a)
    }
}
