//! Allocations of a solve after construction, counted. This crate's part
//! allocates nothing; Clarabel's interior-point solve allocates once per
//! call (its timers rebuild a map of sub-timers), whatever the horizon.
//! The test pins that count (see the crate documentation, "Memory").

use nalgebra::{Matrix2, Vector2};
use qp_mpc::{QpSettings, TrackingQp};

#[global_allocator]
static ALLOC: alloc_counter::CountingAlloc = alloc_counter::CountingAlloc;

fn allocations_per_solve(m: usize) -> u64 {
    let a = Matrix2::new(1.0, 0.003, -0.05, 1.0);
    let b = Vector2::new(0.0, 0.05);
    let q = Matrix2::identity();
    let mut qp =
        TrackingQp::new(m, &q, 0.1, &(q * 10.0), &a, &b, QpSettings::default()).expect("qp");
    let w = vec![Vector2::zeros(); m];
    let (lo, hi) = (vec![-0.5; m], vec![0.5; m]);
    let mut du = vec![0.0; m];
    let e0 = Vector2::new(1.0, 0.0);
    qp.solve(&e0, &w, &lo, &hi, &mut du).expect("warm-up");
    let (r, n) = alloc_counter::count_allocations(|| {
        qp.set_all(&a, &b).expect("set_all");
        qp.set_terminal_weight(&(q * 12.0)).expect("p");
        qp.solve(&(e0 * 0.7), &w, &lo, &hi, &mut du)
    });
    let info = r.expect("solve");
    assert!(info.active > 0, "the bounds bind in this case");
    n
}

#[test]
fn a_solve_allocates_once_inside_clarabel_whatever_the_horizon() {
    assert_eq!(allocations_per_solve(10), 1);
    assert_eq!(allocations_per_solve(40), 1);
}
