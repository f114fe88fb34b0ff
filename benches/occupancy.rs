//! Occupancy: the zonotope sets of a 4 s maneuver (400 steps of 0.01 s, the paper's vehicle,
//! initial set and noise; one thread), printed as a multiple of real time; the whole solve of
//! the shipped `evasive_left_15` spec (sets, polygons and stored zonotopes, as `reachtab
//! solve` computes them); and the run-time check of a 400-interval maneuver of 32-gons
//! against one oncoming car and the road.

use criterion::{Criterion, criterion_group, criterion_main};
use reachtab_precompute::occupancy_spec::{OccupancyProblem, solve};
use reachtab_precompute::reach::vehicle::{REFERENCE, STATES};
use reachtab_precompute::reach::{ClosedLoop, Interval, Settings, Vehicle, Zonotope};
use reachtab_runtime::occupancy::{ConvexPolygon, Oncoming, Pose, Rect, Road, SliceManeuver, first_conflict};
use std::hint::black_box;

const STEPS: usize = 400;
const R: f64 = 0.01;

/// A lane change at 15 m/s: lateral position `1.75 (1 - cos(π t / 2))` over 2 s, then straight.
fn lane_change(t: f64) -> [f64; REFERENCE] {
    use core::f64::consts::PI;
    let v = 15.0;
    let (y, dy, ddy) = if t < 2.0 {
        let a = PI * t / 2.0;
        (1.75 * (1.0 - a.cos()), 1.75 * PI / 2.0 * a.sin(), 1.75 * PI * PI / 4.0 * a.cos())
    } else {
        (3.5, 0.0, 0.0)
    };
    [v * t, y, (dy / v).atan(), ddy / v / (1.0 + (dy / v).powi(2)), v]
}

fn maneuver_sets() -> Zonotope {
    let noise = [0.088, 0.088, 9.2e-3, 0.0273, 0.088].map(Interval::symmetric);
    let cl = ClosedLoop::new(Vehicle::paper(), noise, R, Settings::default()).expect("closed loop");
    let lo = [-0.02, -0.05, -0.3, 14.8, -0.2, -0.5];
    let hi = [0.02, 0.05, 0.3, 15.2, 0.2, -0.1];
    let init: Vec<Interval> = lo.iter().zip(&hi).map(|(l, h)| Interval { lo: *l, hi: *h }).collect();
    let mut z = Zonotope::from_intervals(&init).expect("box");
    let mut guess = [Interval::point(0.0); STATES];
    for k in 0..STEPS {
        let s = cl.step(k, &z, &lane_change(k as f64 * R), &guess).expect("bounded");
        guess = s.remainder;
        z = s.time_point;
    }
    z
}

fn sets(c: &mut Criterion) {
    let mut g = c.benchmark_group("occupancy");
    g.sample_size(10);
    g.bench_function("sets, 4 s lane change (400 steps)", |b| b.iter(|| black_box(maneuver_sets())));
    g.finish();
    let t = std::time::Instant::now();
    let runs = 3;
    for _ in 0..runs {
        black_box(maneuver_sets());
    }
    let per = t.elapsed().as_secs_f64() / runs as f64;
    println!("sets of the 4 s maneuver: {per:.3} s, {:.1}x faster than real time (one thread)", 4.0 / per);
}

fn solve_spec(c: &mut Criterion) {
    let text = include_str!("../specs/occupancy/evasive_left_15.toml");
    let p = OccupancyProblem::from_str(text, None).expect("the shipped spec");
    let mut g = c.benchmark_group("occupancy");
    g.sample_size(10);
    g.bench_function("solve evasive_left_15 (sets, polygons, zonotopes)", |b| {
        b.iter(|| black_box(solve(&p, |_| {}).expect("solved")))
    });
    g.finish();
    let runs = 3;
    let per = (0..runs).map(|_| solve(&p, |_| {}).expect("solved").wall_time_s).sum::<f64>() / runs as f64;
    println!("solve of evasive_left_15: {per:.3} s, {:.1}x faster than real time (one thread)", p.duration() / per);
}

fn check(c: &mut Criterion) {
    // A 32-gon per interval: the car's 4.5 m x 1.8 m body widened by 0.3 m with rounded
    // corners, moving at 15 m/s along x.
    let n = 32;
    let mut times = Vec::with_capacity(STEPS + 1);
    let mut vertices = Vec::with_capacity(STEPS * n);
    let mut offsets = vec![0u32];
    for k in 0..STEPS {
        let x = 15.0 * k as f64 * R;
        for i in 0..n {
            let a = i as f64 * core::f64::consts::TAU / n as f64;
            let (cx, cy) = (if a.cos() >= 0.0 { 2.25 } else { -2.25 }, if a.sin() >= 0.0 { 0.9 } else { -0.9 });
            vertices.push([(x + cx + 0.3 * a.cos() + 0.15) as f32, (cy + 0.3 * a.sin()) as f32]);
        }
        offsets.push(vertices.len() as u32);
        times.push(k as f64 * R);
    }
    times.push(STEPS as f64 * R);
    let bounds: Vec<Rect> = (0..STEPS)
        .map(|k| ConvexPolygon::new(&vertices[offsets[k] as usize..offsets[k + 1] as usize]).expect("convex").bounds())
        .collect();
    let m = SliceManeuver::new(&times, &vertices, &offsets).expect("layout").with_bounds(&bounds).expect("bounds");
    let other = Oncoming {
        lane_y: (1.75, 5.25),
        direction: -1.0,
        position: (110.0, 120.0),
        speed: (13.0, 15.0),
        accel: (-8.0, 2.0),
        speed_max: 18.0,
        length: 5.0,
    };
    let road = Road { y_min: -1.75, y_max: 5.25 };
    let pose = Pose { x: 0.0, y: 0.0, heading: 0.0 };
    let mut g = c.benchmark_group("occupancy");
    g.bench_function("check, 400 intervals x 32-gon, one oncoming car", |b| {
        b.iter(|| black_box(first_conflict(&m, black_box(&pose), black_box(&[other]), &road)))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(3));
    targets = sets, solve_spec, check
}
criterion_main!(benches);
