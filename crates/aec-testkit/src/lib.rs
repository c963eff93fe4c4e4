//! Test support for the AEC crates, used as a dev-dependency only.
//!
//! [`CountingAllocator`] counts the allocations of each thread of the test binary that installs
//! it, so that a test can assert that a hot path (the sparse coder's encode and learn, the
//! learner's step, the world's step and render) allocates nothing after its warm-up:
//!
//! ```
//! use aec_testkit::{CountingAllocator, allocations};
//!
//! #[global_allocator]
//! static GLOBAL: CountingAllocator = CountingAllocator;
//!
//! let before = allocations();
//! let v = vec![1u8; 16];
//! assert!(allocations() > before);
//! drop(v);
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    /// Allocations of this thread (a `const` cell: reading it never allocates).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

/// The system allocator, counting its calls to `alloc` per thread (install it with
/// `#[global_allocator]`).
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAllocator;

// SAFETY: delegates to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // A thread being torn down has no counter left; its allocations are not counted.
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Allocations of the calling thread since it started, when [`CountingAllocator`] is the
/// global allocator; 0 otherwise. Per thread, because the test harness's own threads allocate
/// now and then (seen: 4 allocations inside a measured loop of aec-nac's test on a loaded
/// machine); the code these tests measure runs on the calling thread.
pub fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}
