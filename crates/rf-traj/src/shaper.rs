//! Input shapers: a short sequence of positive impulses `(A_i, τ_i)` that a
//! planned move is convolved with, `y_shaped(t) = Σ_i A_i y(t − τ_i)`, so
//! that a lightly damped mode of natural frequency `ω = 2πf` and damping
//! ratio `ζ` is left at rest when the move ends (Singer & Seering 1990).
//!
//! With `K = exp(−ζπ/√(1 − ζ²))` and the damped period `T_d = 1/(f√(1 − ζ²))`:
//!
//! | shaper | amplitudes `A_i`                | delays `τ_i`         |
//! |--------|---------------------------------|----------------------|
//! | ZV     | `[1, K] / (1 + K)`              | `[0, T_d/2]`         |
//! | ZVD    | `[1, 2K, K²] / (1 + K)²`        | `[0, T_d/2, T_d]`    |
//!
//! The amplitudes are positive and sum to 1, so the shaped move ends at the
//! same position, its derivatives are convex combinations of the unshaped
//! ones (never larger in magnitude), and a four times continuously
//! differentiable move stays so. The shaper lengthens the move by its
//! [`Shaper::duration`] `τ_last`.
//!
//! [`Shaper::residual`] is the textbook residual-vibration ratio of a
//! shaped against the unshaped move on a mode `(f, ζ)` (both measured at the
//! same time after the shaped move ends):
//! `V = √(C² + S²)`, `C = Σ A_i e^{ζωτ_i} cos(ω_d τ_i)`,
//! `S = Σ A_i e^{ζωτ_i} sin(ω_d τ_i)`, `ω_d = ω√(1 − ζ²)`. Undamped it is
//! `|cos(πf/(2f₀))|` for ZV and `cos²(πf/(2f₀))` for ZVD designed at `f₀`.

use crate::TrajError;

/// The most impulses of a [`Shaper`].
pub const MAX_IMPULSES: usize = 3;

/// Tolerance of the check that the amplitudes sum to 1.
const SUM_TOLERANCE: f64 = 1e-12;

/// An input shaper: 1..=[`MAX_IMPULSES`] impulses with positive amplitudes
/// summing to 1, the first at delay 0, delays strictly increasing \[s\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shaper {
    amplitudes: [f64; MAX_IMPULSES],
    delays: [f64; MAX_IMPULSES],
    n: usize,
}

fn check_mode(f: f64, zeta: f64) -> Result<(), TrajError> {
    if !(f.is_finite() && f > 0.0) {
        return Err(TrajError::InvalidShaper(format!(
            "mode frequency f = {f} Hz must be finite and > 0"
        )));
    }
    if !(zeta.is_finite() && (0.0..1.0).contains(&zeta)) {
        return Err(TrajError::InvalidShaper(format!(
            "damping ratio zeta = {zeta} must be in [0, 1)"
        )));
    }
    Ok(())
}

/// `K` and the damped period `T_d` \[s\] of the mode `(f, ζ)`.
fn k_and_period(f: f64, zeta: f64) -> (f64, f64) {
    let s = (1.0 - zeta * zeta).sqrt();
    ((-zeta * std::f64::consts::PI / s).exp(), 1.0 / (f * s))
}

impl Shaper {
    /// A shaper from `(amplitude, delay [s])` pairs; the error says which
    /// rule is broken (count, positive finite amplitudes summing to 1, first
    /// delay 0, strictly increasing finite delays).
    pub fn new(impulses: &[(f64, f64)]) -> Result<Self, TrajError> {
        let n = impulses.len();
        if !(1..=MAX_IMPULSES).contains(&n) {
            return Err(TrajError::InvalidShaper(format!(
                "{n} impulses; expected 1..={MAX_IMPULSES}"
            )));
        }
        let mut s = Shaper {
            amplitudes: [0.0; MAX_IMPULSES],
            delays: [0.0; MAX_IMPULSES],
            n,
        };
        let mut sum = 0.0;
        for (i, &(a, d)) in impulses.iter().enumerate() {
            if !(a.is_finite() && a > 0.0) {
                return Err(TrajError::InvalidShaper(format!(
                    "amplitude {i} = {a} must be finite and > 0"
                )));
            }
            let ok = if i == 0 {
                d == 0.0
            } else {
                d.is_finite() && d > s.delays[i - 1]
            };
            if !ok {
                return Err(TrajError::InvalidShaper(format!(
                    "delay {i} = {d} s: the first delay must be 0, the others finite and increasing"
                )));
            }
            s.amplitudes[i] = a;
            s.delays[i] = d;
            sum += a;
        }
        if (sum - 1.0).abs() > SUM_TOLERANCE {
            return Err(TrajError::InvalidShaper(format!(
                "the amplitudes sum to {sum}; expected 1"
            )));
        }
        Ok(s)
    }

    /// The zero-vibration (ZV) shaper for the mode `f` \[Hz\], `ζ` \[-\].
    pub fn zv(f: f64, zeta: f64) -> Result<Self, TrajError> {
        check_mode(f, zeta)?;
        let (k, t_d) = k_and_period(f, zeta);
        let a0 = 1.0 / (1.0 + k);
        Shaper::new(&[(a0, 0.0), (1.0 - a0, 0.5 * t_d)])
    }

    /// The zero-vibration-and-derivative (ZVD) shaper for the mode `f`
    /// \[Hz\], `ζ` \[-\]: zero residual and zero slope of the residual with
    /// respect to the frequency at `f`.
    pub fn zvd(f: f64, zeta: f64) -> Result<Self, TrajError> {
        check_mode(f, zeta)?;
        let (k, t_d) = k_and_period(f, zeta);
        let d = (1.0 + k) * (1.0 + k);
        let (a0, a1) = (1.0 / d, 2.0 * k / d);
        Shaper::new(&[(a0, 0.0), (a1, 0.5 * t_d), (1.0 - a0 - a1, t_d)])
    }

    /// The amplitudes `A_i`.
    pub fn amplitudes(&self) -> &[f64] {
        &self.amplitudes[..self.n]
    }

    /// The delays `τ_i` \[s\].
    pub fn delays(&self) -> &[f64] {
        &self.delays[..self.n]
    }

    /// The `(A_i, τ_i)` pairs.
    pub fn impulses(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.amplitudes()
            .iter()
            .copied()
            .zip(self.delays().iter().copied())
    }

    /// The time the shaper adds to a move, `τ_last` \[s\].
    pub fn duration(&self) -> f64 {
        self.delays[self.n - 1]
    }

    /// The residual-vibration ratio `V` (module docs) of a shaped against
    /// the unshaped move on the mode `f` \[Hz\], `ζ` \[-\].
    pub fn residual(&self, f: f64, zeta: f64) -> Result<f64, TrajError> {
        check_mode(f, zeta)?;
        let omega = 2.0 * std::f64::consts::PI * f;
        let omega_d = omega * (1.0 - zeta * zeta).sqrt();
        let (mut c, mut s) = (0.0, 0.0);
        for (a, tau) in self.impulses() {
            let g = a * (zeta * omega * tau).exp();
            c += g * (omega_d * tau).cos();
            s += g * (omega_d * tau).sin();
        }
        Ok(c.hypot(s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn textbook_impulses() {
        let (f, zeta): (f64, f64) = (3.0, 0.02);
        let s = (1.0 - zeta * zeta).sqrt();
        let k = (-zeta * std::f64::consts::PI / s).exp();
        let zvd = Shaper::zvd(f, zeta).unwrap();
        let d = (1.0 + k) * (1.0 + k);
        for (got, want) in zvd
            .amplitudes()
            .iter()
            .zip([1.0 / d, 2.0 * k / d, k * k / d])
        {
            assert!((got - want).abs() < 1e-15, "{got} vs {want}");
        }
        assert!((zvd.duration() - 1.0 / (f * s)).abs() < 1e-15);
        let zv = Shaper::zv(f, 0.0).unwrap();
        assert_eq!(zv.amplitudes(), &[0.5, 0.5]);
        assert_eq!(zv.delays(), &[0.0, 1.0 / (2.0 * f)]);
    }

    #[test]
    fn residual_is_zero_at_the_design_mode_and_matches_the_undamped_closed_forms() {
        let f0 = 2.5;
        for zeta in [0.0, 0.01, 0.1] {
            for s in [
                Shaper::zv(f0, zeta).unwrap(),
                Shaper::zvd(f0, zeta).unwrap(),
            ] {
                assert!(s.residual(f0, zeta).unwrap() < 1e-14);
            }
        }
        let (zv, zvd) = (Shaper::zv(f0, 0.0).unwrap(), Shaper::zvd(f0, 0.0).unwrap());
        for i in 1..=40 {
            let f = f0 * (0.4 + 0.04 * i as f64);
            let c = (std::f64::consts::FRAC_PI_2 * f / f0).cos();
            assert!((zv.residual(f, 0.0).unwrap() - c.abs()).abs() < 1e-13);
            assert!((zvd.residual(f, 0.0).unwrap() - c * c).abs() < 1e-13);
        }
    }

    #[test]
    fn invalid_shapers_are_rejected_with_the_rule() {
        let msg = |r: Result<Shaper, TrajError>| r.unwrap_err().to_string();
        assert!(msg(Shaper::new(&[])).contains("0 impulses"));
        assert!(msg(Shaper::new(&[(0.5, 0.0), (0.6, 0.1)])).contains("sum to"));
        assert!(msg(Shaper::new(&[(0.5, 0.1), (0.5, 0.2)])).contains("delay 0"));
        assert!(msg(Shaper::new(&[(0.5, 0.0), (0.5, 0.0)])).contains("delay 1"));
        assert!(msg(Shaper::new(&[(1.5, 0.0), (-0.5, 0.1)])).contains("amplitude 1"));
        assert!(msg(Shaper::zvd(0.0, 0.1)).contains("f = 0"));
        assert!(msg(Shaper::zv(1.0, 1.0)).contains("zeta = 1"));
    }
}
