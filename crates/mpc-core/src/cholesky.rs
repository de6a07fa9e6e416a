//! In-place Cholesky factorisation and solve for the small SPD system of (29).

/// A failed pivot of [`factor_solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PivotFailure {
    pub pivot: usize,
    pub value: f64,
    pub tolerance: f64,
}

/// Solves `A λ = rhs` for a symmetric positive definite `d × d` matrix `A`
/// stored row-major in `a[..d * d]` (only the lower triangle is read).
///
/// `a` is overwritten by the Cholesky factor L (lower triangle, A = L Lᵀ),
/// except that its diagonal holds 1 / L_jj (so that the two triangular
/// solves multiply instead of divide), and `rhs[..d]` by λ. A pivot `<= d · ε · max_i A_ii` (or NaN) is a failure: the
/// matrix is numerically singular or indefinite. O(d³/3) flops, no allocation.
pub(crate) fn factor_solve(a: &mut [f64], d: usize, rhs: &mut [f64]) -> Result<(), PivotFailure> {
    debug_assert!(a.len() >= d * d && rhs.len() >= d);
    let mut max_diag = 0.0_f64;
    for i in 0..d {
        let v = a[i * d + i];
        // NaN-propagating maximum: a NaN diagonal fails the pivot test below.
        if v.is_nan() || (v > max_diag && !max_diag.is_nan()) {
            max_diag = v;
        }
    }
    let tolerance = d as f64 * f64::EPSILON * max_diag;
    for j in 0..d {
        let mut s = a[j * d + j];
        for k in 0..j {
            let l = a[j * d + k];
            s -= l * l;
        }
        // NaN (in s or in the tolerance) fails too.
        if s.is_nan() || tolerance.is_nan() || s <= tolerance || s.is_infinite() {
            return Err(PivotFailure {
                pivot: j,
                value: s,
                tolerance,
            });
        }
        let inv = 1.0 / s.sqrt();
        a[j * d + j] = inv;
        for i in j + 1..d {
            let mut t = a[i * d + j];
            for k in 0..j {
                t -= a[i * d + k] * a[j * d + k];
            }
            a[i * d + j] = t * inv;
        }
    }
    // L y = rhs
    for i in 0..d {
        let mut t = rhs[i];
        for k in 0..i {
            t -= a[i * d + k] * rhs[k];
        }
        rhs[i] = t * a[i * d + i];
    }
    // Lᵀ λ = y
    for i in (0..d).rev() {
        let mut t = rhs[i];
        for k in i + 1..d {
            t -= a[k * d + i] * rhs[k];
        }
        rhs[i] = t * a[i * d + i];
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_3x3() {
        // A = [[4,2,0],[2,5,1],[0,1,3]], x = [1,-2,3]
        let mut a = [4.0, 2.0, 0.0, 2.0, 5.0, 1.0, 0.0, 1.0, 3.0];
        let x = [1.0, -2.0, 3.0];
        let mut rhs = [
            4.0 * x[0] + 2.0 * x[1],
            2.0 * x[0] + 5.0 * x[1] + x[2],
            x[1] + 3.0 * x[2],
        ];
        factor_solve(&mut a, 3, &mut rhs).unwrap();
        for i in 0..3 {
            assert!((rhs[i] - x[i]).abs() < 1e-14, "{rhs:?}");
        }
    }

    #[test]
    fn rejects_singular_and_nan() {
        let mut a = [1.0, 1.0, 1.0, 1.0];
        let mut rhs = [1.0, 1.0];
        let e = factor_solve(&mut a, 2, &mut rhs).unwrap_err();
        assert_eq!(e.pivot, 1);
        let mut a = [f64::NAN, 0.0, 0.0, 1.0];
        assert_eq!(factor_solve(&mut a, 2, &mut rhs).unwrap_err().pivot, 0);
        let mut a = [-1.0, 0.0, 0.0, 1.0];
        assert_eq!(factor_solve(&mut a, 2, &mut rhs).unwrap_err().pivot, 0);
    }
}
