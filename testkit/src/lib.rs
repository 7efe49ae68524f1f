//! heliwind-testkit: what the tests of several heliwind crates share. A dev-dependency only
//! (the architecture test holds it there): nothing of it reaches a binary.
//!
//! - [`Counting`]: a global allocator that counts the calling thread's allocations and its live
//!   and peak heap bytes, for the tests that hold the hot paths allocation-free and the decoders'
//!   memory bounded. A test binary installs it with
//!   `#[global_allocator] static A: heliwind_testkit::Counting = heliwind_testkit::Counting;`
//!   and measures with [`count_allocations`] or [`peak_allocation`].

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The counting allocator: every call goes to the system allocator unchanged; per-thread
/// counters only observe (const-initialised thread-locals, which never allocate themselves).
#[derive(Debug, Clone, Copy, Default)]
pub struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    static LIVE: Cell<usize> = const { Cell::new(0) };
    static PEAK: Cell<usize> = const { Cell::new(0) };
}

fn note_alloc(size: usize) {
    // try_with: the thread-locals may be gone while a thread is torn down.
    let _ = ALLOCATIONS.try_with(|a| a.set(a.get() + 1));
    let _ = LIVE.try_with(|live| {
        let now = live.get() + size;
        live.set(now);
        let _ = PEAK.try_with(|peak| peak.set(peak.get().max(now)));
    });
}

fn note_free(size: usize) {
    let _ = LIVE.try_with(|live| live.set(live.get().saturating_sub(size)));
}

// SAFETY: every call is forwarded to the system allocator unchanged; the counters only observe.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_alloc(layout.size());
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note_free(layout.size());
        // SAFETY: the caller's contract is passed on.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_free(layout.size());
        note_alloc(new_size);
        // SAFETY: the caller's contract is passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Heap allocations (and reallocations) the calling thread has made so far.
pub fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// Runs `f` and returns its result with the number of heap allocations (and reallocations)
/// the calling thread made meanwhile. Zero unless [`Counting`] is the global allocator.
pub fn count_allocations<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let before = ALLOCATIONS.with(Cell::get);
    let r = f();
    (r, ALLOCATIONS.with(Cell::get) - before)
}

/// Runs `f` and returns its result with the most heap bytes the calling thread held meanwhile
/// beyond what it held before.
pub fn peak_allocation<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let base = LIVE.with(Cell::get);
    PEAK.with(|p| p.set(base));
    let r = f();
    (r, PEAK.with(Cell::get).saturating_sub(base))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static ALLOCATOR: Counting = Counting;

    #[test]
    fn allocations_and_peaks_are_counted_on_this_thread() {
        let (v, n) = count_allocations(|| vec![0u8; 100]);
        assert_eq!((v.len(), n), (100, 1));
        let ((), none) = count_allocations(|| {
            let _ = v.len() + 1;
        });
        assert_eq!(none, 0);
        let (big, peak) = peak_allocation(|| vec![0u8; 1 << 20]);
        assert!(peak >= 1 << 20, "{peak}");
        drop(big);
    }
}
