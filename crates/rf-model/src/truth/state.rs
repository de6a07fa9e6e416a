//! The truth plant's state: setting and reading it, the outputs (cage
//! position, gauge), the tip deflection and the energy.

use super::{
    DeflectionShape, Drive, StateVec, TruthPlant, TruthState, Vec6, IQ, IQD, IX, IXD, IY, IYD,
    IYDD, MAX_MODES,
};
use crate::error::ModelError;
use crate::plant::check_height;

impl TruthPlant {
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
                let tip = self.quad.basis.vec(0, self.p.l);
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
        self.quad.basis.vec(0, x).dot(&self.q())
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
        let c = self.quad.basis.vec(2, 0.0);
        c.dot(&self.q()) / c[0]
    }

    /// The total mechanical energy T + V of the Lagrangian \[J\]:
    /// the kinetic energy of the carriage, beam, cage (horizontal and
    /// rotation) and end mass, and the bending/geometric potential ½ qᵀK(κ)q.
    /// The cage's vertical kinetic energy ½ m_K ẋ_K² is not in T (nor in the
    /// paper's M11). Conserved when k_d = 0 and carriage and cage are at rest.
    pub fn energy(&self) -> f64 {
        let p = &self.p;
        let (q, qd) = (self.q(), self.qd());
        let (yd, xk, xkd) = (self.x[IYD], self.x[IX], self.x[IXD]);
        let (m, my, k) = self.kappa_matrices(xk);
        let b = self.quad.basis.vec(1, xk);
        let c = self.quad.basis.vec(2, xk);
        let a = self.quad.basis.vec(0, xk);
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
