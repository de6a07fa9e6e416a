//! The κ-scheduled two-mass test plant, shared by mpc-core's tests and the
//! MPC benchmarks (`benches/common.rs` includes this file by path).

use nalgebra::{Matrix4, Vector4};

/// Euler discretisation (42) of a velocity-driven carriage with one elastic
/// mode whose frequency and coupling depend on a scheduling parameter κ ∈ [0, 1]
/// (a generic stand-in; mpc-core knows no rack feeder).
/// State [y, v, ẏ, v̇], input: velocity command.
pub fn two_mass(kappa: f64, ts: f64) -> (Matrix4<f64>, Vector4<f64>) {
    let t1 = 0.05;
    let w = 2.0 * std::f64::consts::PI * (3.0 - kappa);
    let zeta = 0.02;
    let alpha = 0.5 + 0.5 * kappa;
    #[rustfmt::skip]
    let ac = Matrix4::new(
        0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
        0.0, 0.0, -1.0 / t1, 0.0,
        0.0, -w * w, alpha / t1, -2.0 * zeta * w,
    );
    let bc = Vector4::new(0.0, 0.0, 1.0 / t1, -alpha / t1);
    (Matrix4::identity() + ac * ts, bc * ts)
}
