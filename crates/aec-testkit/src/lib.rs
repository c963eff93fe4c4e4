//! Test support for the AEC crates, used as a dev-dependency only.
//!
//! Two global allocators, one per question: [`CountingAllocator`] (does a hot path allocate?)
//! and [`PeakAllocator`] (how many bytes does a parser hold at most?).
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

thread_local! {
    static MEASURING: Cell<bool> = const { Cell::new(false) };
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

/// The system allocator, keeping the bytes live on the thread inside [`peak_allocation`] and
/// their peak (install it with `#[global_allocator]`): for the parsers of user input, which
/// must never hold much more than their size limits, whatever the input (the input-mutation
/// tests and the fuzz targets in `fuzz/`).
#[derive(Debug, Clone, Copy, Default)]
pub struct PeakAllocator;

fn account(delta: isize) {
    // `try_with`: a thread being torn down may still free memory.
    let _ = MEASURING.try_with(|measuring| {
        if measuring.get() {
            let live = LIVE.with(|l| {
                l.set(l.get() + delta);
                l.get()
            });
            PEAK.with(|p| p.set(p.get().max(live)));
        }
    });
}

// SAFETY: delegates to the system allocator unchanged; only counts sizes in thread-locals
// whose access does not allocate (const-initialised `Cell`s without destructors).
unsafe impl GlobalAlloc for PeakAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        account(layout.size() as isize);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        account(layout.size() as isize);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        account(-(layout.size() as isize));
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // Counted as the old and the new block both live for a moment (a moving realloc).
        account(new_size as isize);
        account(-(layout.size() as isize));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` and returns its result with the peak of the bytes it had live at once (on this
/// thread, above what was live when it started), when [`PeakAllocator`] is the global
/// allocator; 0 otherwise.
pub fn peak_allocation<R>(f: impl FnOnce() -> R) -> (R, usize) {
    LIVE.with(|l| l.set(0));
    PEAK.with(|p| p.set(0));
    MEASURING.with(|m| m.set(true));
    let result = f();
    MEASURING.with(|m| m.set(false));
    (result, PEAK.with(Cell::get).max(0) as usize)
}
