//! Prediction (20) and the Jacobian J = ∂φ_M/∂u (38), (39): the roll-out of
//! the current iterate and the backward chain rule.

use nalgebra::{SMatrix, SVector};

use super::{check_finite, cost, Iterate, Penalty, Problem, TerminalMpc};
use crate::kernels::{add_outer, axpy, matmul, matvec, matvec_seq, vector};
use crate::{MpcError, PredictionModel, Structure};

impl<const N: usize> TerminalMpc<N> {
    /// Roll-out of `v`: φ_M (20), e (21), z (41) and the cost (22); for
    /// linear models in the same pass also J (38), (39) and S = J Jᵀ (27).
    #[inline(always)]
    pub(super) fn rollout<P: PredictionModel<N> + ?Sized>(
        &mut self,
        pb: &Problem<'_, P, N>,
        v: &[f64],
        pen: Penalty,
    ) -> Result<Iterate<N>, MpcError> {
        let Problem { model, x0, x_d } = *pb;
        let (x_m, mut z) = match model.structure() {
            Structure::TimeInvariant => (self.pass_time_invariant(model, x0, v), 0.0),
            Structure::Linear => (self.pass_linear(model, x0, v), 0.0),
            Structure::Nonlinear => self.forward_nonlinear(model, x0, v, 0.0, false, pen),
        };
        if model.structure() != Structure::Nonlinear && pen.on {
            z = v.iter().map(|&u| pen.h(u)).sum();
        }
        check_finite("predicted terminal state phi_M", x_m.as_slice())?;
        let e = x_m - x_d;
        let c = cost(&e, z);
        if !c.is_finite() {
            return Err(MpcError::NonFinite {
                what: "cost of u_init",
                index: 0,
            });
        }
        Ok(Iterate { e, z, cost: c })
    }

    /// Prediction (20) and Jacobian (39) of a time-invariant model in one loop
    /// of two independent Krylov recursions: c ← A c gives the columns
    /// J_{M−1−k} = Aᵏ b, d ← A d gives A^M x_0, and φ_M = A^M x_0 + J u.
    #[inline(always)]
    fn pass_time_invariant<P: PredictionModel<N> + ?Sized>(
        &mut self,
        model: &P,
        x0: &SVector<f64, N>,
        v: &[f64],
    ) -> SVector<f64, N> {
        let (a, b) = model.jacobians(0, x0, v[0]);
        let mut d = *x0;
        let mut c = b;
        let mut s = [[0.0; N]; N];
        let mut ju = [0.0; N];
        for (slot, &u) in self.jac.iter_mut().rev().zip(v.iter().rev()) {
            *slot = c;
            add_outer(&mut s, &c);
            axpy(&mut ju, &c, u);
            c = matvec(&a, &c);
            d = matvec(&a, &d);
        }
        self.s_ee = s;
        d + vector(ju)
    }

    /// Prediction (20) and the backward chain rule (38) of a linear
    /// time-varying model in one backward loop: for i = M−1, …, 0 the column
    /// J_i = P b_i with P = A_{M−1} ⋯ A_{i+1}, then P ← P A_i. At the end
    /// P = A_{M−1} ⋯ A_0 and φ_M = P x_0 + J u, so no separate forward pass.
    #[inline(always)]
    fn pass_linear<P: PredictionModel<N> + ?Sized>(
        &mut self,
        model: &P,
        x0: &SVector<f64, N>,
        v: &[f64],
    ) -> SVector<f64, N> {
        let mut p = SMatrix::<f64, N, N>::identity();
        let mut s = [[0.0; N]; N];
        let mut ju = [0.0; N];
        for (i, (slot, &u)) in self.jac.iter_mut().zip(v.iter()).enumerate().rev() {
            let (a_i, b_i) = model.jacobians(i, x0, u);
            let c = matvec_seq(&p, &b_i);
            *slot = c;
            add_outer(&mut s, &c);
            axpy(&mut ju, &c, u);
            p = matmul(&p, &a_i);
        }
        self.s_ee = s;
        matvec(&p, x0) + vector(ju)
    }

    /// The backward chain rule (38) along the stored trajectory of a
    /// nonlinear model: A_i, b_i at (x_i, u_i); P ← P A_i; J_i = P b_i.
    #[inline(always)]
    pub(super) fn backward_nonlinear<P: PredictionModel<N> + ?Sized>(
        &mut self,
        model: &P,
        v: &[f64],
    ) {
        let mut p = SMatrix::<f64, N, N>::identity();
        let mut s = [[0.0; N]; N];
        for i in (0..self.horizon).rev() {
            let (a_i, b_i) = model.jacobians(i, &self.traj[i], v[i]);
            let c = matvec(&p, &b_i);
            self.jac[i] = c;
            add_outer(&mut s, &c);
            if i > 0 {
                p = matmul(&p, &a_i);
            }
        }
        self.s_ee = s;
    }

    /// Forward prediction (20) of `v + η Δu` (η = 0: of `v`) into `traj`
    /// (`traj_cand` if `cand`), returning φ_M and z of (41).
    #[inline(always)]
    pub(super) fn forward_nonlinear<P: PredictionModel<N> + ?Sized>(
        &mut self,
        model: &P,
        x0: &SVector<f64, N>,
        v: &[f64],
        eta: f64,
        cand: bool,
        pen: Penalty,
    ) -> (SVector<f64, N>, f64) {
        let traj = if cand {
            &mut self.traj_cand
        } else {
            &mut self.traj
        };
        let mut x = *x0;
        traj[0] = x;
        let mut z = 0.0;
        for (k, (&vk, &dk)) in v.iter().zip(self.du.iter()).enumerate() {
            let u = if cand { vk + eta * dk } else { vk };
            if pen.on {
                z += pen.h(u);
            }
            x = model.predict(k, &x, u);
            traj[k + 1] = x;
        }
        (x, z)
    }
}
