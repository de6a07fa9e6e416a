//! Time discretisation of x' = A x + b u with the input held over a sample,
//! [`Discretization::apply`]:
//!
//! - [`Discretization::Euler`]: eq. (42), A_d = I + t_s A, b_d = t_s b (the
//!   paper's choice).
//! - [`Discretization::Zoh`]: the exact zero-order hold, A_d = e^{A t_s},
//!   b_d = ∫₀^{t_s} e^{Aτ} dτ b, by scaling and squaring of a Taylor series
//!   for the pair (E(h), G(h)) = (e^{Ah}, ∫₀^h e^{Aτ}dτ) with the doubling
//!   rules E(2h) = E(h)², G(2h) = (I + E(h)) G(h) ([`exp_and_integral`]).
//!
//! Both are generic in the state dimension and allocate nothing.

use crate::error::ModelError;
use nalgebra::{SMatrix, SVector};

/// How the continuous model is discretised; spelled `"euler"` / `"zoh"` in
/// settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Discretization {
    /// Euler, eq. (42) (the paper).
    #[default]
    Euler,
    /// Exact zero-order hold (matrix exponential).
    Zoh,
}

impl Discretization {
    /// (A_d, b_d) of x' = A x + b u for the sampling time `ts` \[s\]; an
    /// error names `ts` (finite, > 0) or the first non-finite entry's `A`/`b`.
    pub fn apply<const N: usize>(
        self,
        a: &SMatrix<f64, N, N>,
        b: &SVector<f64, N>,
        ts: f64,
    ) -> Result<(SMatrix<f64, N, N>, SVector<f64, N>), ModelError> {
        let positive = ts.is_finite() && ts > 0.0;
        let reason = "the sampling time must be finite and > 0 s";
        ModelError::unless(positive, "ts", ts, reason)?;
        for (name, entries) in [("A", a.as_slice()), ("b", b.as_slice())] {
            if let Some(&v) = entries.iter().find(|v| !v.is_finite()) {
                ModelError::unless(false, name, v, "all entries must be finite")?;
            }
        }
        Ok(match self {
            Discretization::Euler => (SMatrix::<f64, N, N>::identity() + a * ts, b * ts),
            Discretization::Zoh => {
                let (e, g) = exp_and_integral(a, ts);
                (e, g * b)
            }
        })
    }
}

/// (e^{A t}, ∫₀^t e^{Aτ} dτ) for t >= 0.
pub fn exp_and_integral<const N: usize>(
    a: &SMatrix<f64, N, N>,
    t: f64,
) -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
    let norm = a.abs().row_sum().max() * t; // induced inf-norm of A t
                                            // Scale so that ||A h|| <= 1/4: 18 Taylor terms then reach machine precision.
    let mut s = 0u32;
    let mut scaled = norm;
    while scaled > 0.25 && s < 64 {
        scaled *= 0.5;
        s += 1;
    }
    let h = t / f64::from(2u32).powi(s as i32);
    let ah = a * h;
    let id = SMatrix::<f64, N, N>::identity();
    // E = Σ (Ah)^k / k!, G = h Σ (Ah)^k / (k+1)!
    let mut term = id; // (Ah)^k / k!
    let mut e = id;
    let mut g = id; // accumulates Σ (Ah)^k/(k+1)!, times h at the end
    for k in 1..18u32 {
        term = term * ah / f64::from(k);
        e += term;
        g += term / f64::from(k + 1);
    }
    g *= h;
    for _ in 0..s {
        g = (id + e) * g;
        e = e * e;
    }
    (e, g)
}
