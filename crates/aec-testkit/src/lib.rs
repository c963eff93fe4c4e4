//! Test support for the AEC crates, used as a dev-dependency only.
//!
//! [`CountingAllocator`] counts every allocation of the test binary that installs it, so that a
//! test can assert that a hot path (the sparse coder's encode and learn, the learner's step, the
//! world's step and render) allocates nothing after its warm-up:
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
use std::sync::atomic::{AtomicUsize, Ordering};

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

/// The system allocator, counting its calls to `alloc` (install it with `#[global_allocator]`).
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAllocator;

// SAFETY: delegates to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Allocations since the process started (of every thread), when [`CountingAllocator`] is the
/// global allocator; 0 otherwise.
pub fn allocations() -> usize {
    ALLOCATIONS.load(Ordering::Relaxed)
}
