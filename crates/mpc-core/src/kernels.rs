//! Fixed-size dense kernels of the hot loops.
//!
//! Written as plain loops over `[f64; N]` columns (nalgebra's column-major
//! `ArrayStorage`) with a fixed summation order, so that the compiler can
//! unroll and vectorise them for a const `N` and the results are
//! bit-reproducible (no FMA contraction: Rust never fuses `a * b + c`).

use nalgebra::{ArrayStorage, SMatrix, SVector};

#[inline(always)]
pub(crate) fn col<const N: usize>(v: &SVector<f64, N>) -> &[f64; N] {
    &v.data.0[0]
}

#[inline(always)]
pub(crate) fn vector<const N: usize>(y: [f64; N]) -> SVector<f64, N> {
    SVector::from_array_storage(ArrayStorage([y]))
}

/// `a s` (one column times a scalar).
#[inline(always)]
fn scaled<const N: usize>(a: &[f64; N], s: f64) -> [f64; N] {
    let mut y = [0.0; N];
    for r in 0..N {
        y[r] = a[r] * s;
    }
    y
}

/// `y += a s`.
#[inline(always)]
fn add_scaled<const N: usize>(y: &mut [f64; N], a: &[f64; N], s: f64) {
    for r in 0..N {
        y[r] += a[r] * s;
    }
}

/// `Σ_k a_k c_k` over the columns a_k of a column-major N × N matrix, with
/// two accumulators (even and odd k, added at the end): the dependency depth
/// is ⌈N/2⌉ + 1 additions instead of N, which bounds the latency of the
/// sequential recursions c ← A c, d ← A d and P ← P A. The summation order
/// is fixed: ((a₀c₀ + a₂c₂ + …) + (a₁c₁ + a₃c₃ + …)).
#[inline(always)]
fn combine<const N: usize>(a: &[[f64; N]; N], c: &[f64; N]) -> [f64; N] {
    let mut even = scaled(&a[0], c[0]);
    if N == 1 {
        return even;
    }
    let mut odd = scaled(&a[1], c[1]);
    let mut k = 2;
    while k + 1 < N {
        add_scaled(&mut even, &a[k], c[k]);
        add_scaled(&mut odd, &a[k + 1], c[k + 1]);
        k += 2;
    }
    if k < N {
        add_scaled(&mut even, &a[k], c[k]);
    }
    for r in 0..N {
        even[r] += odd[r];
    }
    even
}

/// `A x + b u`.
#[inline(always)]
pub(crate) fn affine<const N: usize>(
    a: &SMatrix<f64, N, N>,
    x: &SVector<f64, N>,
    b: &SVector<f64, N>,
    u: f64,
) -> SVector<f64, N> {
    let mut y = combine(&a.data.0, col(x));
    add_scaled(&mut y, col(b), u);
    vector(y)
}

/// `A c`.
#[inline(always)]
pub(crate) fn matvec<const N: usize>(
    a: &SMatrix<f64, N, N>,
    c: &SVector<f64, N>,
) -> SVector<f64, N> {
    vector(combine(&a.data.0, col(c)))
}

/// `A c` accumulated in order k = 0..N (for products that are not on a
/// recursion's dependency chain, e.g. P b_i).
#[inline(always)]
pub(crate) fn matvec_seq<const N: usize>(
    a: &SMatrix<f64, N, N>,
    c: &SVector<f64, N>,
) -> SVector<f64, N> {
    let a = &a.data.0;
    let c = col(c);
    let mut y = scaled(&a[0], c[0]);
    for k in 1..N {
        add_scaled(&mut y, &a[k], c[k]);
    }
    vector(y)
}

/// `P A` (column j is P times column j of A, accumulated in order k = 0..N;
/// this form vectorises best across the rows of P).
#[inline(always)]
pub(crate) fn matmul<const N: usize>(
    p: &SMatrix<f64, N, N>,
    a: &SMatrix<f64, N, N>,
) -> SMatrix<f64, N, N> {
    let pd = &p.data.0;
    let ad = &a.data.0;
    let mut out = [[0.0; N]; N];
    for j in 0..N {
        let aj = &ad[j];
        let oj = &mut out[j];
        *oj = scaled(&pd[0], aj[0]);
        for k in 1..N {
            add_scaled(oj, &pd[k], aj[k]);
        }
    }
    SMatrix::from_array_storage(ArrayStorage(out))
}

/// `y += c s`.
#[inline(always)]
pub(crate) fn axpy<const N: usize>(y: &mut [f64; N], c: &SVector<f64, N>, s: f64) {
    let c = col(c);
    for r in 0..N {
        y[r] += c[r] * s;
    }
}

/// `S += c cᵀ` (full; symmetric by construction since c_r c_j = c_j c_r
/// exactly and both triangles are summed in the same order).
#[inline(always)]
pub(crate) fn add_outer<const N: usize>(s: &mut [[f64; N]; N], c: &SVector<f64, N>) {
    let c = col(c);
    for j in 0..N {
        let cj = c[j];
        for r in 0..N {
            s[j][r] += c[r] * cj;
        }
    }
}

/// `cᵀ y`.
#[inline(always)]
pub(crate) fn dot<const N: usize>(c: &SVector<f64, N>, y: &[f64; N]) -> f64 {
    let c = col(c);
    let mut s = 0.0;
    for r in 0..N {
        s += c[r] * y[r];
    }
    s
}
