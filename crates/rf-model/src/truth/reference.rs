//! The beam matrices by Gauss-Legendre quadrature: the κ-independent parts
//! once at construction, and (the reference evaluation) the κ-dependent
//! parts at every call, padded to 6×6.
//!
//! The plant steps with the polynomial coefficients of [`super::coeffs`];
//! this quadrature evaluation is the independent reference they are tested
//! against, and the plant can still step with it
//! (`TruthPlant::set_reference_evaluation`, doc-hidden) so that a benchmark can
//! measure both in one run.

use super::basis::{gauss_legendre, RitzBasis, NQ_BEAM};
use super::{BeamModel, Mat, StateVec, Vec6, IQ, IQD, MAX_MODES};
use crate::params::Params;

/// Gauss-Legendre points on \[0, x_K\] for the cage's geometric stiffness.
const NQ_CAGE: usize = 8;

/// The beam's quadrature: κ-independent matrices (padded 6×6: unused modes
/// have an identity mass and zero stiffness) and the cage's Gauss points.
#[derive(Debug, Clone)]
pub(super) struct Quadrature {
    pub(super) basis: RitzBasis,
    /// M_beam = ρA ∫ φφᵀ dx + ρI_zB ∫ φ′φ′ᵀ dx + m_E φ(l)φ(l)ᵀ \[kg\].
    pub(super) m_beam: Mat,
    /// m_beam = ρA ∫ φ dx + m_E φ(l) \[kg\].
    pub(super) my_beam: Vec6,
    /// K_el = E I_zB ∫ φ″φ″ᵀ dx \[N/m\].
    pub(super) k_el: Mat,
    /// K_g0 = −∫ [ρAg(l − x) + m_E g] φ′φ′ᵀ dx \[N/m\].
    pub(super) k_g0: Mat,
    /// D = k_d K_el \[N s/m\].
    pub(super) d: Mat,
    // Gauss points on [0, 1] for the cage integral.
    cq_x: [f64; NQ_CAGE],
    cq_w: [f64; NQ_CAGE],
}

impl Quadrature {
    /// The κ-independent matrices of `basis` with parameters `p`.
    pub(super) fn new(p: &Params, basis: RitzBasis) -> Self {
        let n = basis.modes();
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
        Quadrature {
            basis,
            m_beam,
            my_beam,
            k_el,
            k_g0,
            d,
            cq_x,
            cq_w,
        }
    }

    /// κ-dependent padded matrices at cage height `xk`: (M_qq, M_qy, K).
    pub(super) fn kappa_matrices(&self, p: &Params, xk: f64) -> (Mat, Vec6, Mat) {
        let xk = xk.clamp(0.0, p.l);
        let a = self.basis.vec(0, xk);
        let b = self.basis.vec(1, xk);
        let m = self.m_beam + (a * a.transpose()) * p.m_K + (b * b.transpose()) * p.theta_K;
        let my = self.my_beam + a * p.m_K;
        let k = self.k_el + self.k_g0 + self.cage_geometric_stiffness(p, xk);
        (m, my, k)
    }

    /// −m_K g ∫₀^{x_K} φ′φ′ᵀ dx (Gauss-Legendre on \[0, x_K\]).
    fn cage_geometric_stiffness(&self, p: &Params, xk: f64) -> Mat {
        let mut k = Mat::zeros();
        if xk <= 0.0 {
            return k;
        }
        for (xg, wg) in self.cq_x.iter().zip(&self.cq_w) {
            let f1 = self.basis.vec(1, xk * xg);
            k -= (f1 * f1.transpose()) * (xk * wg * p.m_K * p.g);
        }
        k
    }

    /// q̈ from the beam's Lagrange equations (module docs), every matrix
    /// assembled by quadrature and M_qq factorised (6×6 Cholesky).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn beam_acceleration(
        &self,
        p: &Params,
        xk: f64,
        xkd: f64,
        xkdd: f64,
        ydd: f64,
        q: &Vec6,
        qd: &Vec6,
    ) -> Vec6 {
        let (m, my, k) = self.kappa_matrices(p, xk);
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
}

impl BeamModel for Quadrature {
    fn accelerate(&self, p: &Params, stage: [f64; 4], x: &StateVec, dx: &mut StateVec) {
        let [xk, xkd, xkdd, ydd] = stage;
        let q = x.fixed_rows::<MAX_MODES>(IQ).into_owned();
        let qd = x.fixed_rows::<MAX_MODES>(IQD).into_owned();
        let qdd = self.beam_acceleration(p, xk, xkd, xkdd, ydd, &q, &qd);
        dx.fixed_rows_mut::<MAX_MODES>(IQD).copy_from(&qdd);
    }

    fn kappa_matrices(&self, p: &Params, xk: f64) -> (Mat, Vec6, Mat) {
        Quadrature::kappa_matrices(self, p, xk)
    }
}
