//! A counting global allocator proves the query path allocates nothing: 10^5 queries of
//! `value_and_gradient` + `optimal_control` (and the other queries) with zero allocations.

use reachtab_runtime::*;
use reachtab_tables::TableBuilder;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

std::thread_local! {
    // Only a test's own thread is counted, into its own counters: the harness allocates on
    // other threads, and the tests run in parallel.
    static COUNTED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    static ALLOCATIONS: Counter = const { Counter(AtomicUsize::new(0)) };
    static BYTES: Counter = const { Counter(AtomicUsize::new(0)) };
}

/// A per-thread counter with the interface of the atomics it replaced.
struct Counter(AtomicUsize);

trait Load {
    fn load(&'static self, o: Ordering) -> usize;
    fn fetch_add(&'static self, v: usize, o: Ordering);
}

impl Load for std::thread::LocalKey<Counter> {
    fn load(&'static self, o: Ordering) -> usize {
        self.try_with(|c| c.0.load(o)).unwrap_or(0)
    }
    fn fetch_add(&'static self, v: usize, o: Ordering) {
        let _ = self.try_with(|c| c.0.fetch_add(v, o));
    }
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

#[test]
fn the_supervisor_allocates_nothing() {
    COUNTED.with(|c| c.set(true));
    let n = 41;
    let axes =
        [Axis::bounded(-0.6, 0.6, n), Axis::bounded(-0.6, 0.6, n), Axis::periodic(0.0, std::f64::consts::TAU, 24)];
    let h = 1.2 / (n - 1) as f64;
    let values: Vec<f32> = (0..n * n * 24)
        .map(|f| {
            let (i, j, k) = (f / (24 * n), (f / 24) % n, f % 24);
            let (x1, x2) = (-0.6 + i as f64 * h, -0.6 + j as f64 * h);
            (x1.hypot(x2) - 0.05 + 0.01 * (k as f64 * 0.26).cos()) as f32
        })
        .collect();
    let bytes = TableBuilder::new(TableKind::ValueFunction, &axes)
        .model(2, &[0.42, 0.42, 2.6, 2.6])
        .roles(Role::Maximize, Role::Minimize)
        .section_f32(SectionKind::Value, &[n, n, 24], &values)
        .build()
        .unwrap();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let table = Table::from_bytes(&bytes).unwrap();
    let plain = reachtab_runtime::supervisor::Air3dSupervisor::new(&table, 0.01, 0.08).unwrap();
    let (mut avoid, mut checksum) = (0usize, 0.0f32);
    // The paper's rule and the look-ahead (which predicts and, in avoidance, compares turns).
    let mut sups = [plain, plain.with_lookahead(0.08)];
    for i in 0..100_000u32 {
        let t = i as f32 * 1e-3;
        // A pursuer circling in and out, sometimes beyond the grid.
        let r = 0.4 + 0.38 * (t * 0.7).sin();
        let x = [r * t.cos(), r * t.sin() * 1.7, t % std::f32::consts::TAU];
        for sup in &mut sups {
            let d = sup.filter(&x, 0.1).unwrap();
            avoid += usize::from(d.mode == reachtab_runtime::supervisor::Mode::Avoid);
            checksum += d.control + sup.update(&x).unwrap().value;
            if sup.filter(&[f32::NAN, 0.0, 0.0], 0.0).is_ok() {
                checksum += 1.0;
            }
        }
    }
    assert_eq!(ALLOCATIONS.load(Ordering::SeqCst), before, "the supervisor allocated");
    assert!(avoid > 2000 && avoid < 198_000, "both modes exercised: {avoid}");
    std::hint::black_box(checksum);
}

#[test]
fn the_tracker_allocates_nothing() {
    COUNTED.with(|c| c.set(true));
    let n = 41;
    let axes =
        [Axis::bounded(-2.0, 2.0, n), Axis::bounded(-2.0, 2.0, n), Axis::periodic(0.0, std::f64::consts::TAU, 24)];
    let h = 4.0 / (n - 1) as f64;
    let values: Vec<f32> = (0..n * n * 24)
        .map(|f| {
            let (i, j, k) = (f / (24 * n), (f / 24) % n, f % 24);
            (0.5 + (-2.0 + i as f64 * h).hypot(-2.0 + j as f64 * h) + 0.1 * (k as f64 * 0.26).cos()) as f32
        })
        .collect();
    let bytes = TableBuilder::new(TableKind::TrackingErrorBound, &axes)
        .model(5, &[1.0, 1.5, 0.25])
        .roles(Role::Minimize, Role::Maximize)
        .scalar("teb", 0.4)
        .scalar("value_at_origin", 1.5)
        .section_f32(SectionKind::Value, &[n, n, 24], &values)
        .build()
        .unwrap();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let table = Table::from_bytes(&bytes).unwrap();
    let tracker = reachtab_runtime::tracker::Tracker::<3>::new(&table).unwrap().with_level(1.2).unwrap();
    let tracker = tracker.with_band(0.3).unwrap();
    let perf = reachtab_runtime::models::InputVec::new(&[0.2]);
    let (mut inside, mut checksum) = (0usize, 0.0f32);
    for i in 0..100_000u32 {
        let t = i as f32 * 1e-3;
        let r = 1.2 + 1.0 * (t * 0.7).sin(); // sometimes beyond the grid
        let x = [r * t.cos(), r * t.sin(), t % std::f32::consts::TAU];
        match tracker.blend(&x, &perf) {
            Ok(s) => {
                inside += usize::from(s.inside);
                checksum += s.control.as_slice()[0] + s.weight;
            }
            Err(_) => checksum += 1.0,
        }
    }
    assert_eq!(ALLOCATIONS.load(Ordering::SeqCst), before, "the tracker allocated");
    assert!(inside > 1000 && inside < 99_000, "both sides exercised: {inside}");
    std::hint::black_box(checksum);
}

#[test]
fn the_quadrotor_tracker_allocates_nothing() {
    use reachtab_runtime::tracker::{QuadrotorTracker, Tracker};
    COUNTED.with(|c| c.set(true));
    let axes_x = [
        Axis::bounded(-1.5, 1.5, 13),
        Axis::bounded(-2.0, 2.0, 13),
        Axis::bounded(-0.55, 0.55, 9),
        Axis::bounded(-4.0, 4.0, 9),
    ];
    let values_x: Vec<f32> = (0..13 * 13 * 9 * 9).map(|f| 0.6 + 0.01 * (f % 97) as f32).collect();
    let bytes_x = TableBuilder::new(TableKind::TrackingErrorBound, &axes_x)
        .model(8, &[9.81, 10.0, 8.0, 10.0, 0.349, 0.6])
        .roles(Role::Minimize, Role::Maximize)
        .scalar("teb", 0.6)
        .scalar("value_at_origin", 1.0)
        .section_f32(SectionKind::Value, &[13, 13, 9, 9], &values_x)
        .build()
        .unwrap();
    let axes_z = [Axis::bounded(-1.5, 1.5, 31), Axis::bounded(-2.0, 2.0, 31)];
    let values_z: Vec<f32> = (0..31 * 31).map(|f| 0.13 + 0.01 * (f % 53) as f32).collect();
    let bytes_z = TableBuilder::new(TableKind::TrackingErrorBound, &axes_z)
        .model(9, &[9.81, 0.91, 14.715, 0.6])
        .roles(Role::Minimize, Role::Maximize)
        .scalar("teb", 0.13)
        .scalar("value_at_origin", 0.4)
        .section_f32(SectionKind::Value, &[31, 31], &values_z)
        .build()
        .unwrap();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let (tx, tz) = (Table::from_bytes(&bytes_x).unwrap(), Table::from_bytes(&bytes_z).unwrap());
    let lat = Tracker::<4>::new(&tx).unwrap().with_level(0.9).unwrap();
    let quad = QuadrotorTracker::new(lat, lat, Tracker::<2>::new(&tz).unwrap().with_level(0.3).unwrap()).unwrap();
    let (mut ok, mut checksum) = (0usize, 0.0f32);
    for i in 0..50_000u32 {
        let t = i as f32 * 1e-3;
        let s = 1.0 + 0.8 * (t * 0.3).sin(); // sometimes beyond the grids
        let state = [s * t.cos(), 0.5 * t.sin(), 0.1, 0.2, -s * t.sin(), 0.3, -0.1, 0.0, 0.5 * s, -0.2];
        match quad.control(&state, &[0.0, 0.0, 0.0]) {
            Ok(q) => {
                ok += 1;
                checksum += q.control.iter().sum::<f32>() + q.values[2];
            }
            Err(_) => checksum += 1.0,
        }
    }
    assert_eq!(ALLOCATIONS.load(Ordering::SeqCst), before, "the quadrotor tracker allocated");
    assert!(ok > 1000 && ok < 49_000, "inside and outside the grids exercised: {ok}");
    std::hint::black_box(checksum);
}

#[test]
fn the_dynamic_car_tracker_allocates_nothing() {
    use reachtab_runtime::tracker::{DynamicCarTracker, Tracker};
    COUNTED.with(|c| c.set(true));
    let pi = std::f64::consts::PI;
    let axes = [
        Axis::bounded(-0.4, 0.4, 9),
        Axis::bounded(-0.4, 0.4, 9),
        Axis::periodic(-pi, pi, 8),
        Axis::bounded(-0.15, 0.4, 7),
        Axis::bounded(-3.2, 3.2, 7),
    ];
    let n = 9 * 9 * 8 * 7 * 7;
    let values: Vec<f32> = (0..n).map(|f| 0.17 + 0.01 * (f % 89) as f32).collect();
    let bytes = TableBuilder::new(TableKind::TrackingErrorBound, &axes)
        .model(10, &[0.1, 0.5, 6.0, 1.5, 0.02, 0.2, 0.02])
        .roles(Role::Minimize, Role::Maximize)
        .scalar("teb", 0.17)
        .scalar("value_at_origin", 0.5)
        .section_f32(SectionKind::Value, &[9, 9, 8, 7, 7], &values)
        .build()
        .unwrap();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let table = Table::from_bytes(&bytes).unwrap();
    let car = DynamicCarTracker::new(Tracker::<5>::new(&table).unwrap().with_level(0.4).unwrap()).unwrap();
    let (mut ok, mut checksum) = (0usize, 0.0f32);
    for i in 0..50_000u32 {
        let t = i as f32 * 1e-3;
        let s = 0.3 + 0.25 * (t * 0.3).sin(); // sometimes beyond the grid
        let planner = [t, 0.5 * t, 0.7 * t];
        let state = [planner[0] + s * t.cos(), planner[1] + s * t.sin(), 2.0 * t, 0.1, 0.5 * t.sin()];
        match car.blend(&state, &planner, &reachtab_runtime::models::InputVec::new(&[0.1, 0.0])) {
            Ok(q) => {
                ok += 1;
                checksum += q.control.as_slice().iter().sum::<f32>() + q.value;
            }
            Err(_) => checksum += 1.0,
        }
    }
    assert_eq!(ALLOCATIONS.load(Ordering::SeqCst), before, "the car tracker allocated");
    assert!(ok > 1000 && ok < 49_000, "inside and outside the grid exercised: {ok}");
    std::hint::black_box(checksum);
}

#[test]
fn capture_set_membership_and_the_mode_estimator_allocate_nothing() {
    use reachtab_runtime::capture::{Estimate, Intersection};
    COUNTED.with(|c| c.set(true));
    let m = Intersection::paper();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let (mut inside, mut total) = (0usize, 0usize);
    for i in 0..20_000u32 {
        let t = f64::from(i);
        let x = [
            -2000.0 + (t * 7.3) % 2600.0,
            350.0 + (t * 3.1) % 750.0,
            -2000.0 + (t * 11.7) % 2600.0,
            350.0 + (t * 5.9) % 750.0,
        ];
        for e in Estimate::ALL {
            inside += usize::from(m.in_capture(x, e));
            total += 1;
        }
    }
    let mut est = reachtab_runtime::capture::ModeEstimator::<22>::new(1e-6);
    let (mut p, mut v) = (-1500.0, 500.0);
    let mut identified = 0usize;
    for _ in 0..1000 {
        identified += usize::from(est.push(&m, p) == Estimate::A);
        (p, v) = m.step(p, v, 300.0);
    }
    assert!(est.estimate() == Estimate::A && identified > 900, "{identified}");
    assert_eq!(ALLOCATIONS.load(Ordering::SeqCst), before, "membership or the estimator allocated");
    assert!(inside > 100 && inside < total - 100, "both answers exercised: {inside} of {total}");
}

#[test]
fn the_capture_override_and_table_view_allocate_nothing() {
    use reachtab_runtime::capture::{CaptureTable, Estimate, Intersection, Override, Rule, Timing};
    let m = Intersection::paper();
    let c = CaptureTable::new(m, Timing::Swept, 3, 20, 1e-6).unwrap();
    let table_bytes = {
        let axes = [reachtab_tables::Axis::bounded(-3000.0, 500.0, 2); 7];
        let b =
            reachtab_tables::TableBuilder::new(reachtab_tables::TableKind::CaptureSet, &axes).model(0, &c.to_params());
        b.build().unwrap()
    };
    COUNTED.with(|k| k.set(true));
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let table = reachtab_runtime::Table::from_bytes(&table_bytes).unwrap();
    let read = CaptureTable::from_table(&table).unwrap();
    assert_eq!(read, c);
    let mut est = read.estimator::<22>().unwrap();
    let mut ovs = [
        read.exact_override(0.0).unwrap(),
        Override::new(m, Timing::Swept, Rule::Predict { steps: 3 }, 1, 0.0).unwrap(),
    ];
    let (mut overridden, mut total) = (0usize, 0usize);
    for i in 0..5_000u32 {
        let t = f64::from(i);
        let x = [
            -2000.0 + (t * 7.3) % 2600.0,
            350.0 + (t * 3.1) % 750.0,
            -2000.0 + (t * 11.7) % 2600.0,
            350.0 + (t * 5.9) % 750.0,
        ];
        let e = est.push(&m, x[2]);
        for ov in &mut ovs {
            let d = ov.decide(x, e, 100.0);
            overridden += usize::from(d.overridden);
            total += 1;
            std::hint::black_box(ov.in_capture(x, e));
        }
        std::hint::black_box(read.in_capture(x, &[0.0, 0.0, 0.0], Estimate::AB));
    }
    assert_eq!(ALLOCATIONS.load(Ordering::SeqCst), before, "the override or the table view allocated");
    assert!(overridden > 100 && overridden < total - 100, "both decisions exercised: {overridden} of {total}");
}

#[test]
fn the_safe_distance_and_the_acc_switch_allocate_nothing() {
    use reachtab_runtime::acc::switch::{Command, Observation, StepLimits, Switch};
    use reachtab_runtime::acc::{Profile, SafeDistance, SafeDistanceParams, SafeDistanceTable, f32_up};
    let sd = SafeDistance::new(SafeDistanceParams {
        lead_min_accel: -10.0,
        host_min_accel: -10.0,
        host_max_accel: 1.0,
        reaction_time: 0.2,
        margin: 1.0,
        profile: Profile::Mixed { base: 3.0 },
    })
    .unwrap();
    let axes = [reachtab_tables::Axis::bounded(0.0, 60.0, 121); 2];
    let values: Vec<f32> =
        (0..121 * 121).map(|k| f32_up(sd.d_safe(axes[0].node(k / 121), axes[1].node(k % 121)).unwrap())).collect();
    let bytes = reachtab_tables::TableBuilder::new(reachtab_tables::TableKind::SafeDistance, &axes)
        .model(0, &SafeDistanceTable::to_params(sd.params()))
        .section_f32(SectionKind::Value, &[121, 121], &values)
        .build()
        .unwrap();
    COUNTED.with(|k| k.set(true));
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let table = Table::from_bytes(&bytes).unwrap();
    let t = SafeDistanceTable::from_table(&table).unwrap();
    let mut switch = Switch::new(StepLimits { a_min: -10.0, a_max: 10.0, dt: 0.1 }).unwrap();
    let (mut sum, mut emergencies) = (0.0f64, 0usize);
    for i in 0..20_000u32 {
        let x = f64::from(i);
        let (vh, vl) = ((x * 0.37) % 60.0, (x * 0.73) % 60.0);
        sum += sd.d_safe(vh, vl).unwrap() + f64::from(t.upper(vh, vl).unwrap());
        let obs = Observation { gap: (x * 1.3) % 120.0, v_host: vh, a_host: (x * 0.11) % 2.0 - 1.0, v_lead: vl };
        let (cmd, _) = if i % 2 == 0 { switch.decide(&sd, &obs, 1.0) } else { switch.decide(&t, &obs, 1.0) };
        emergencies += usize::from(matches!(cmd, Command::Emergency { .. }));
    }
    assert_eq!(ALLOCATIONS.load(Ordering::SeqCst), before, "the safe distance or the switch allocated");
    assert!(sum > 0.0 && emergencies > 1000 && emergencies < 19_000, "both decisions exercised: {emergencies}");
}
