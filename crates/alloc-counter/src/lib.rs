//! A counting global allocator, used by the tests that prove the hot paths
//! (an MPC step, a control cycle, a model evaluation) allocate nothing.
//!
//! The counter is per thread, so tests running in parallel in the same test
//! binary do not disturb each other. Install it in a test binary with
//!
//! ```ignore
//! #[global_allocator]
//! static ALLOC: alloc_counter::CountingAlloc = alloc_counter::CountingAlloc;
//! ```
//!
//! and measure with [`count_allocations`].

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

/// Forwards to the system allocator and counts every `alloc`, `alloc_zeroed`
/// and `realloc` made by the current thread.
pub struct CountingAlloc;

fn bump() {
    // `try_with`: the thread-local may already be gone during thread teardown.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: every call is forwarded unchanged to `System`, which upholds the
// `GlobalAlloc` contract; the counter itself never allocates.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Number of heap allocations made so far by the current thread.
pub fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

/// Runs `f` and returns its result with the number of heap allocations the
/// current thread made while it ran. Only meaningful in a binary whose global
/// allocator is [`CountingAlloc`].
pub fn count_allocations<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let before = allocations();
    let r = f();
    (r, allocations() - before)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static ALLOC: CountingAlloc = CountingAlloc;

    #[test]
    fn counts_a_vec_and_not_arithmetic() {
        let (v, n) = count_allocations(|| vec![1.0_f64; 16]);
        assert_eq!(v.len(), 16);
        assert!(n >= 1, "a Vec must count as an allocation");
        let (s, n) = count_allocations(|| (0..100).map(|i| i as f64).sum::<f64>());
        assert_eq!(s, 4950.0);
        assert_eq!(n, 0);
    }
}
