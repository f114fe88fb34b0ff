//! What the occupancy tests share: a counting global allocator for the tests that check a
//! run-time path allocates nothing (only a test's own thread is counted, into its own counter:
//! the harness allocates on other threads, and the tests run in parallel; a test sets
//! `COUNTED` on its thread and compares `allocations()` before and after), and brute-force
//! plane geometry in f64, independent of the crate.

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

/// A point of the plane.
pub type P = [f64; 2];

/// `(a - o) × (b - o)`: positive when `o, a, b` turn counter-clockwise.
pub fn cross(o: P, a: P, b: P) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// The distance from `p` to the segment `ab`.
pub fn segment_distance(p: P, a: P, b: P) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

/// The strict convex hull (monotone chain, counter-clockwise, no collinear vertex).
pub fn hull(points: &[[f32; 2]]) -> Vec<[f32; 2]> {
    let mut p: Vec<[f32; 2]> = points.to_vec();
    p.sort_by(|a, b| a.partial_cmp(b).unwrap());
    p.dedup();
    let c = |o: &[f32; 2], a: &[f32; 2], b: &[f32; 2]| {
        cross([o[0].into(), o[1].into()], [a[0].into(), a[1].into()], [b[0].into(), b[1].into()])
    };
    let mut h: Vec<[f32; 2]> = Vec::new();
    for pass in 0..2 {
        let start = h.len();
        let iter: Box<dyn Iterator<Item = &[f32; 2]>> =
            if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for q in iter {
            while h.len() >= start + 2 && c(&h[h.len() - 2], &h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(*q);
        }
        h.pop();
    }
    h
}
