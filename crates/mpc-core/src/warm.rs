//! Warm starts of the next sample (eq. 32, 33).

use nalgebra::{SMatrix, SVector};

/// Warm start (a), eq. (32): shifts `v` by one sample in place and appends the
/// steady-state input `u_d`: `[v_1, …, v_{M−1}, u_d]`. O(M), no allocation.
/// (Warm start (b), eq. (35)-(37), needs no helper: pass the reference input
/// vector u^(d) as `u_init` of [`TerminalMpc::step`](crate::TerminalMpc::step).)
pub fn shift(v: &mut [f64], u_d: f64) {
    if let Some(last) = v.len().checked_sub(1) {
        v.copy_within(1.., 0);
        v[last] = u_d;
    }
}

/// The steady-state input of (33), x_d = A x_d + b u_d, in the least-squares
/// sense: u_d = bᵀ(x_d − A x_d) / bᵀb. `None` if b = 0 or a value is not finite.
///
/// (33) has an exact solution only if x_d is an equilibrium; the residual
/// |x_d − A x_d − b u_d| tells how far it is from one.
pub fn steady_state_input<const N: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
    x_d: &SVector<f64, N>,
) -> Option<f64> {
    let bb = b.dot(b);
    if bb.is_nan() || bb <= 0.0 || bb.is_infinite() {
        return None;
    }
    let u = b.dot(&(x_d - a * x_d)) / bb;
    u.is_finite().then_some(u)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shift_appends_u_d() {
        let mut v = [1.0, 2.0, 3.0];
        shift(&mut v, 9.0);
        assert_eq!(v, [2.0, 3.0, 9.0]);
        let mut e: [f64; 0] = [];
        shift(&mut e, 1.0);
        let mut one = [4.0];
        shift(&mut one, 5.0);
        assert_eq!(one, [5.0]);
    }

    #[test]
    fn steady_state_of_an_integrator() {
        // x+ = x + 0.1 u: every x_d is an equilibrium with u_d = 0;
        // x+ = 0.5 x + u: x_d = 2 needs u_d = 1.
        let a = SMatrix::<f64, 1, 1>::new(0.5);
        let b = SVector::<f64, 1>::new(1.0);
        let xd = SVector::<f64, 1>::new(2.0);
        assert_eq!(steady_state_input(&a, &b, &xd), Some(1.0));
        assert_eq!(steady_state_input(&a, &SVector::zeros(), &xd), None);
    }
}
