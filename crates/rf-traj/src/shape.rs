//! The normalised rest-to-rest shape
//! `s(τ) = 126τ⁵ − 420τ⁶ + 540τ⁷ − 315τ⁸ + 70τ⁹`, `τ ∈ [0, 1]`.
//!
//! `s(0) = 0`, `s(1) = 1`, and the derivatives 1..4 vanish at both ends, so a
//! move built from it is four times continuously differentiable when it is
//! joined to rest. The fifth derivative is `±15120` at the ends (a jump from
//! the rest value 0).
//!
//! The derivatives are evaluated in factored form with `u = τ(1 − τ)` and
//! `w = 1 − 2τ` (so `u = (1 − w²)/4`), which is exact at the ends and
//! symmetric about `τ = 1/2`:
//!
//! | k | `s⁽ᵏ⁾(τ)`                         |
//! |---|-----------------------------------|
//! | 1 | `630 u⁴`                           |
//! | 2 | `2520 u³ w`                        |
//! | 3 | `2520 u² (3 − 14u)`                |
//! | 4 | `15120 u (1 − 7u) w`               |
//! | 5 | `1890 (35w⁴ − 30w² + 3)`           |
//!
//! The peak magnitudes `c_k = max_τ |s⁽ᵏ⁾(τ)|` follow in closed form (they are
//! checked against a dense grid and a bisection on `s⁽ᵏ⁺¹⁾ = 0` in the tests):
//!
//! * `c1 = 315/128` at `τ = 1/2`;
//! * `c2 = 1215·√7/343` at `τ = (1 ± 1/√7)/2` (from `3 − 14u = 0`);
//! * `c3 = 315/4` at `τ = 1/2`;
//! * `c4 = 945·w(1 − w²)(3 − 7w²)` at `w² = (15 − 2√30)/35`;
//! * `c5 = 15120` at `τ ∈ {0, 1}`.

/// `c1 = max |s'(τ)| = 315/128`, attained at `τ = 1/2`.
pub const C1: f64 = 2.4609375;
/// `c2 = max |s''(τ)| = 1215·√7/343`, attained at `τ = (1 ± 1/√7)/2`.
pub const C2: f64 = 9.371976218494103;
/// `c3 = max |s'''(τ)| = 315/4`, attained at `τ = 1/2`.
pub const C3: f64 = 78.75;
/// `c4 = max |s⁽⁴⁾(τ)|`, attained at `w = 1 − 2τ = ±√((15 − 2√30)/35)`.
pub const C4: f64 = 622.5327355054242;
/// `c5 = max |s⁽⁵⁾(τ)| = 15120`, attained at both ends.
pub const C5: f64 = 15120.0;

/// The peak magnitudes `[c1, c2, c3, c4, c5]` of the shape's derivatives.
pub const PEAKS: [f64; 5] = [C1, C2, C3, C4, C5];

/// The `τ` at which `|s⁽ᵏ⁾|` peaks, `k = 1..=5` (the smallest such `τ` in `[0, 1]`).
pub fn peak_location(k: usize) -> f64 {
    match k {
        1 | 3 => 0.5,
        2 => 0.5 * (1.0 - 1.0 / 7f64.sqrt()),
        4 => {
            let w = ((15.0 - 2.0 * 30f64.sqrt()) / 35.0).sqrt();
            0.5 * (1.0 - w)
        }
        5 => 0.0,
        _ => panic!("peak_location: k must be in 1..=5, got {k}"),
    }
}

/// `s(τ)` for `τ ∈ [0, 1/2]` in Horner form (accurate near 0).
fn s_low(t: f64) -> f64 {
    let t2 = t * t;
    t2 * t2 * t * (126.0 + t * (-420.0 + t * (540.0 + t * (-315.0 + t * 70.0))))
}

/// `s(τ)` and its derivatives 1..=5 at `τ` (clamped to `[0, 1]`).
///
/// The position uses the symmetry `s(τ) = 1 − s(1 − τ)` for `τ > 1/2`, so
/// `s(0) = 0` and `s(1) = 1` exactly.
pub fn eval(tau: f64) -> [f64; 6] {
    let t = tau.clamp(0.0, 1.0);
    let s = if t <= 0.5 {
        s_low(t)
    } else {
        1.0 - s_low(1.0 - t)
    };
    let u = t * (1.0 - t);
    let w = 1.0 - 2.0 * t;
    let u2 = u * u;
    let w2 = w * w;
    [
        s,
        630.0 * u2 * u2,
        2520.0 * u2 * u * w,
        2520.0 * u2 * (3.0 - 14.0 * u),
        15120.0 * u * (1.0 - 7.0 * u) * w,
        1890.0 * (35.0 * w2 * w2 - 30.0 * w2 + 3.0),
    ]
}

/// The polynomial coefficients of `s`, ascending powers `τ⁰..τ⁹` (for
/// independent checks).
pub const COEFFS: [f64; 10] = [0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0];

#[cfg(test)]
mod tests {
    use super::*;

    /// Plain monomial evaluation of the `k`-th derivative from [`COEFFS`].
    fn monomial(k: usize, t: f64) -> f64 {
        let mut acc = 0.0;
        for (n, &c) in COEFFS.iter().enumerate().skip(k) {
            let mut f = c;
            for j in 0..k {
                f *= (n - j) as f64;
            }
            acc += f * t.powi((n - k) as i32);
        }
        acc
    }

    #[test]
    fn factored_forms_match_the_monomial_expansion() {
        for i in 0..=1000 {
            let t = i as f64 / 1000.0;
            let v = eval(t);
            for (k, &vk) in v.iter().enumerate() {
                let m = monomial(k, t);
                let scale = PEAKS.get(k.wrapping_sub(1)).copied().unwrap_or(1.0);
                assert!((vk - m).abs() <= 1e-12 * scale, "k={k} t={t}: {vk} vs {m}");
            }
        }
    }

    #[test]
    fn ends() {
        let a = eval(0.0);
        let b = eval(1.0);
        assert_eq!(a[0], 0.0);
        assert_eq!(b[0], 1.0);
        for k in 1..=4 {
            assert_eq!(a[k], 0.0, "s^({k})(0)");
            assert_eq!(b[k], 0.0, "s^({k})(1)");
        }
        assert_eq!(a[5], C5);
        assert_eq!(b[5], C5);
        assert_eq!(eval(0.5)[0], 0.5);
    }

    #[test]
    fn closed_forms() {
        assert_eq!(C1, 315.0 / 128.0);
        assert!((C2 - 1215.0 * 7f64.sqrt() / 343.0).abs() <= 1e-15 * C2);
        assert_eq!(C3, 315.0 / 4.0);
        let w2 = (15.0 - 2.0 * 30f64.sqrt()) / 35.0;
        let w = w2.sqrt();
        assert!((C4 - 945.0 * w * (1.0 - w2) * (3.0 - 7.0 * w2)).abs() <= 1e-13 * C4);
        for k in 1..=5 {
            let v = eval(peak_location(k))[k].abs();
            assert!(
                (v - PEAKS[k - 1]).abs() <= 1e-13 * PEAKS[k - 1],
                "k={k}: {v}"
            );
        }
    }

    #[test]
    fn peaks_against_a_dense_grid() {
        let n = 2_000_000;
        let mut max = [0.0f64; 5];
        for i in 0..=n {
            let v = eval(i as f64 / n as f64);
            for k in 1..=5 {
                max[k - 1] = max[k - 1].max(v[k].abs());
            }
        }
        for k in 0..5 {
            // The grid maximum never exceeds the constant, and comes within
            // the grid's quadratic resolution of it.
            assert!(max[k] <= PEAKS[k] * (1.0 + 1e-14), "k={}", k + 1);
            assert!(max[k] >= PEAKS[k] * (1.0 - 1e-9), "k={}", k + 1);
        }
    }

    /// Bisection on `s⁽ᵏ⁺¹⁾ = 0` in each bracket of a sign change, then the
    /// largest `|s⁽ᵏ⁾|` over the stationary points and the ends.
    #[test]
    fn peaks_by_bisection_on_the_next_derivative() {
        for k in 1..=4 {
            let d = |t: f64| eval(t)[k + 1];
            let n = 1000;
            let mut best = eval(0.0)[k].abs().max(eval(1.0)[k].abs());
            for i in 0..n {
                let (mut a, mut b) = (i as f64 / n as f64, (i + 1) as f64 / n as f64);
                let (fa, fb) = (d(a), d(b));
                if fa == 0.0 {
                    best = best.max(eval(a)[k].abs());
                }
                if fa * fb >= 0.0 {
                    continue;
                }
                let mut fa = fa;
                for _ in 0..200 {
                    let m = 0.5 * (a + b);
                    let fm = d(m);
                    if fm * fa <= 0.0 {
                        b = m;
                    } else {
                        a = m;
                        fa = fm;
                    }
                }
                best = best.max(eval(0.5 * (a + b))[k].abs());
            }
            assert!(
                (best - PEAKS[k - 1]).abs() <= 1e-14 * PEAKS[k - 1],
                "k={k}: {best} vs {}",
                PEAKS[k - 1]
            );
        }
    }
}
