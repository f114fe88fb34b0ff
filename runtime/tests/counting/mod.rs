//! A counting global allocator for the tests that check a run-time path allocates nothing:
//! only a test's own thread is counted, into its own counter (the harness allocates on other
//! threads, and the tests run in parallel). A test sets `COUNTED` on its thread and compares
//! `allocations()` before and after.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

std::thread_local! {
    pub static COUNTED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    static ALLOCATIONS: AtomicUsize = const { AtomicUsize::new(0) };
}

/// Allocations counted on this thread so far.
pub fn allocations() -> usize {
    ALLOCATIONS.try_with(|c| c.load(Ordering::SeqCst)).unwrap_or(0)
}

fn count_one() {
    if COUNTED.try_with(|c| c.get()).unwrap_or(false) {
        let _ = ALLOCATIONS.try_with(|c| c.fetch_add(1, Ordering::SeqCst));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;
