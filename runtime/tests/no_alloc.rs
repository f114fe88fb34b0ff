//! A counting global allocator proves the query path allocates nothing: 10^5 queries of
//! `value_and_gradient` + `optimal_control` (and the other queries) with zero allocations.

use reachtab_runtime::*;
use reachtab_tables::TableBuilder;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
static BYTES: AtomicUsize = AtomicUsize::new(0);

std::thread_local! {
    // Only the test's own thread is counted: the test harness allocates on other threads.
    static COUNTED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn counted() -> bool {
    COUNTED.try_with(|c| c.get()).unwrap_or(false)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counted() {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
            BYTES.fetch_add(layout.size(), Ordering::SeqCst);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counted() {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
            BYTES.fetch_add(new_size, Ordering::SeqCst);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn queries_allocate_nothing() {
    COUNTED.with(|c| c.set(true));
    let axes =
        [Axis::bounded(-6.0, 20.0, 26), Axis::bounded(-10.0, 10.0, 20), Axis::periodic(0.0, std::f64::consts::TAU, 25)];
    let n = 26 * 20 * 25;
    let values: Vec<f32> = (0..n).map(|i| ((i * 7919) % 1000) as f32 * 0.01 - 5.0).collect();
    let bytes = TableBuilder::new(TableKind::ValueFunction, &axes)
        .model(2, &[5.0, 5.0, 1.0, 1.0])
        .roles(Role::Maximize, Role::Minimize)
        .section_f32(SectionKind::Value, &[26, 20, 25], &values)
        .build()
        .unwrap();
    let states: Vec<[f32; 3]> = (0..1000)
        .map(|i| {
            let t = i as f32 / 1000.0;
            // Some beyond the grid, so the error and conservative paths are counted too.
            [-7.0 + 28.0 * t, 11.0 - 22.0 * ((t * 7.0) % 1.0), 40.0 * t - 20.0]
        })
        .collect();

    let before = (ALLOCATIONS.load(Ordering::SeqCst), BYTES.load(Ordering::SeqCst));
    let table = Table::from_bytes(&bytes).unwrap();
    let view = ValueTable::<3>::new(&table).unwrap();
    let conservative = view.with_policy(DomainPolicy::Conservative);
    let mut checksum = 0.0f64;
    let mut answered = 0usize;
    for i in 0..100_000 {
        let x = &states[i % states.len()];
        match view.value_and_gradient(x) {
            Ok(s) => {
                let u = view.optimal_control_for(x, &s.gradient).unwrap();
                checksum += f64::from(s.value) + f64::from(u.as_slice()[0]);
                answered += 1;
            }
            Err(QueryError::OutOfDomain { axis }) => checksum += axis as f64,
            Err(e) => panic!("unexpected {e:?}"),
        }
        let s = conservative.value_and_gradient(x).unwrap();
        let u = conservative.optimal_control(x).unwrap();
        let d = conservative.optimal_disturbance(x).unwrap();
        checksum += f64::from(s.gradient[0]) + f64::from(u.as_slice()[0] + d.as_slice()[0]);
        checksum += f64::from(u8::from(conservative.is_inside(x).unwrap()));
    }
    let after = (ALLOCATIONS.load(Ordering::SeqCst), BYTES.load(Ordering::SeqCst));
    assert_eq!(after, before, "query path allocated {} times, {} bytes", after.0 - before.0, after.1 - before.1);
    // Both branches were exercised.
    assert!(answered > 10_000 && answered < 100_000, "{answered}");
    std::hint::black_box(checksum);

    // The counter does see allocations (so the zero above means something).
    let probe = std::hint::black_box(vec![1u8; 16]);
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > after.0);
    drop(probe);
}
