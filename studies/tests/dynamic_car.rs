//! FaSTrack's 5D car tracking a Dubins planner: the spec is read the way the docs say (the
//! relative model, the envelope in l, the planner's speed as the rest state), and specs that
//! cannot give a bound are refused at the key. The closed loops on the shipped tables are the
//! ignored tests at the end (their 5D solves take about 13 and 40 minutes) and `reachtab simulate
//! fastrack`.

use reachtab_precompute::Problem;
use reachtab_precompute::tracking::ENVELOPE_WEIGHT;
use reachtab_runtime::models::ModelId;

fn shipped() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/fastrack_car5d.toml")).unwrap()
}

fn fine() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/fastrack_car5d_fine.toml")).unwrap()
}

#[test]
fn the_fine_spec_is_the_shipped_one_on_a_finer_grid() {
    let (p, f) = (Problem::from_str(&shipped(), None).unwrap(), Problem::from_str(&fine(), None).unwrap());
    assert_eq!(p.model, f.model);
    assert_eq!(p.tracking, f.tracking);
    let (a, b) = (p.grid.axes(), f.grid.axes());
    // 1.5x finer in speed and turn rate, the axes that carry the resolution; position and
    // heading as shipped (docs/fastrack.md, "Under refinement").
    for k in 0..5 {
        assert_eq!((a[k].lo, a[k].hi, a[k].periodic), (b[k].lo, b[k].hi, b[k].periodic), "axis {k}");
        let ratio = a[k].spacing() / b[k].spacing();
        let want = if k < 3 { 1.0..=1.0 } else { 1.4..=1.6 };
        assert!(want.contains(&ratio), "axis {k}: {ratio}");
    }
}

#[test]
fn the_shipped_spec_is_the_planner_frame_game_with_the_envelope_in_l() {
    let p = Problem::from_str(&shipped(), None).unwrap();
    let m = p.model.as_ref().unwrap();
    assert_eq!(m.id, ModelId::DynamicCarRelative);
    // planner speed, a, alpha, planner turn, position, speed and turn-rate disturbances.
    assert_eq!(m.params, vec![0.1, 0.5, 6.0, 1.5, 0.02, 0.2, 0.02]);
    let t = p.tracking.as_ref().unwrap();
    assert_eq!(t.origin, vec![(3, 0.1)]);
    assert_eq!(t.envelope, vec![(3, 0.0, 0.25), (4, -2.0, 2.0)]);
    // l at grid nodes: the distance inside the envelope, the weighted excess outside.
    let periods: Vec<Option<f64>> = p.grid.axes().iter().map(|a| a.periodic.then_some(a.hi - a.lo)).collect();
    let l = |x: [f64; 5]| p.target.signed_distance(&x, &periods);
    assert!((l([0.3, -0.4, 1.0, 0.1, 1.0]) - 0.5).abs() < 1e-12);
    assert!((l([0.0, 0.0, 0.0, 0.3, 0.0]) - ENVELOPE_WEIGHT * 0.05).abs() < 1e-12);
    assert!((l([0.0, 0.0, 0.0, -0.1, 0.0]) - ENVELOPE_WEIGHT * 0.1).abs() < 1e-12);
    assert!((l([0.1, 0.0, 0.0, 0.1, -2.5]) - ENVELOPE_WEIGHT * 0.5).abs() < 1e-12);
}

#[test]
fn car_specs_that_cannot_give_a_bound_are_refused_at_the_key() {
    let err = |text: &str| Problem::from_str(text, None).unwrap_err().to_string();
    let base = shipped();
    let e = err(&base
        .replace("type = \"dubins\"\nspeed = 0.1\nmax_turn_rate = 1.5", "type = \"point\"\nmax_speed = [0.1, 0.1]"));
    assert!(e.contains("tracking.planner.type") && e.contains("Dubins planner"), "{e}");
    // The Dubins car (3D) follows point planners only.
    let dub = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/fastrack_dubins.toml")).unwrap();
    let e = err(&dub
        .replace("type = \"point\"\nmax_speed = [0.25, 0.25]", "type = \"dubins\"\nspeed = 0.2\nmax_turn_rate = 1.0"));
    assert!(e.contains("tracking.planner.type") && e.contains("point planner"), "{e}");
    // The car cannot match the planner's speed or turn.
    let e = err(&base.replace("max_speed = 0.25", "max_speed = 0.05"));
    assert!(e.contains("tracking.tracker.max_speed") && e.contains("planner's speed"), "{e}");
    let e = err(&base.replace("max_turn_rate = 2.0", "max_turn_rate = 1.0"));
    assert!(e.contains("tracking.tracker.max_turn_rate"), "{e}");
    // Speed disturbance as strong as the acceleration: the speed cannot be held.
    let e = err(&base.replace("max_accel_disturbance = 0.2", "max_accel_disturbance = 0.5"));
    assert!(e.contains("tracking.tracker.max_accel") && e.contains("cannot hold"), "{e}");
    // The heading axis must be periodic over 2 pi.
    let e = err(&base
        .replace("periodic = [false, false, true, false, false]", "periodic = [false, false, false, false, false]"));
    assert!(e.contains("grid.periodic[2]"), "{e}");
    // The grid must hold the limits with 3 cells to spare, and resolve them with 5.
    let e = err(&base.replace(
        "lo = [-0.4, -0.4, -3.141592653589793, -0.15, -3.2]",
        "lo = [-0.4, -0.4, -3.141592653589793, -0.05, -3.2]",
    ));
    assert!(e.contains("grid.lo[3]") && e.contains("speed"), "{e}");
    let coarse = base
        .replace(
            "lo = [-0.4, -0.4, -3.141592653589793, -0.15, -3.2]",
            "lo = [-0.4, -0.4, -3.141592653589793, -0.3, -3.2]",
        )
        .replace("hi = [0.4, 0.4, 3.141592653589793, 0.40, 3.2]", "hi = [0.4, 0.4, 3.141592653589793, 0.6, 3.2]")
        .replace("n = [21, 21, 20, 25, 37]", "n = [21, 21, 20, 10, 37]");
    // Every replacement took (a stale pattern would leave a spec refused for another reason).
    assert!(coarse.contains("n = [21, 21, 20, 10, 37]") && coarse.contains("0.6, 3.2]"), "{coarse}");
    let e = err(&coarse);
    assert!(e.contains("grid.n[3]") && e.contains("cells"), "{e}");
    // One position-disturbance bound in the turning frame.
    let e = err(&base.replace("disturbance = [0.02, 0.02]", "disturbance = [0.02, 0.03]"));
    assert!(e.contains("tracking.disturbance") && e.contains("sqrt(2)"), "{e}");
    // Limits that are not numbers, or upside down, or that exclude the planner from below.
    let e = err(&base.replace("max_turn_rate = 2.0", "max_turn_rate = nan"));
    assert!(e.contains("tracking.tracker.max_turn_rate") && e.contains("finite"), "{e}");
    let e = err(&base.replace("min_speed = 0.0", "min_speed = 0.3"));
    assert!(e.contains("tracking.tracker.max_speed") && e.contains("min_speed"), "{e}");
    let e = err(&base.replace("min_speed = 0.0", "min_speed = 0.15"));
    assert!(e.contains("tracking.tracker.min_speed") && e.contains("planner's speed"), "{e}");
    let e =
        err(&base
            .replace("hi = [0.4, 0.4, 3.141592653589793, 0.40, 3.2]", "hi = [0.4, 0.4, 3.141592653589793, 0.30, 3.2]"));
    assert!(e.contains("grid.hi[3]"), "{e}");
    let e = err(&base.replace("max_angular_accel = 6.0\n", ""));
    assert!(e.contains("max_angular_accel"), "{e}");
}

/// Solves a car spec, then 1000 closed-loop runs against the table's worst-case planner turn
/// and disturbances, in world coordinates: every run stays in the table, inside the car's
/// limits (to within `V / ENVELOPE_WEIGHT`), below the checked level `value_at_origin`, and
/// within `MAX_EXCESS_CELLS` position cells of the value it started at. Then 100 random worlds behind the
/// Dubins planner, obstacles inflated by the level V(start) + 0.05 m, worst-case disturbances:
/// no collision, every goal reached, the car never farther from the planner than the level.
fn car_table_holds_its_bound(text: &str) {
    let over = reachtab_studies::fastrack::car::MAX_EXCESS_CELLS;
    use reachtab_precompute::{SolveOptions, solve, table_builder, tracking};
    use reachtab_studies::fastrack::car::run_car_study;
    use reachtab_studies::fastrack::car_world::{CarWorldConfig, run_car_worlds};
    use reachtab_studies::fastrack::{Adversary, StudyConfig};
    let p = Problem::from_str(text, None).unwrap();
    let sol = solve(&p, &SolveOptions::default()).unwrap();
    let b = tracking::bound(&p.job(), p.tracking.as_ref().unwrap(), &sol).unwrap();
    let bytes = table_builder(&p, &sol).unwrap().build().unwrap();
    let table = reachtab_runtime::Table::from_bytes(&bytes).unwrap();
    let r = run_car_study(&table, &StudyConfig { runs: 1000, adversary: Adversary::Optimal, ..Default::default() })
        .unwrap();
    let cell = p.grid.spacing()[0];
    assert_eq!((r.runs, r.left_grid), (1000, 0), "{r:?}");
    assert!(r.max_tracking_error <= b.value_at_origin, "{r:?} vs {b:?}");
    assert!(r.max_excess <= over * cell, "{r:?}");
    let slack = b.value_at_origin / ENVELOPE_WEIGHT;
    assert!(r.max_speed_excess <= slack && r.max_turn_excess <= slack, "{r:?}");
    // Six times as long (120 s), from starts near the bottom of V (V <= teb + 0.01): the worst
    // case must not build the error up past the start's V with time. Tables that stopped on a
    // 0.5 s window failed this (+0.024 m, docs/fastrack.md, "Stopping rule").
    let long = StudyConfig { runs: 1000, duration: 120.0, start_margin: 0.01, ..Default::default() };
    let l = run_car_study(&table, &long).unwrap();
    assert_eq!((l.runs, l.left_grid), (1000, 0), "{l:?}");
    assert!(l.max_excess <= over * cell, "120 s runs: {l:?}");
    let w = run_car_worlds(&table, &CarWorldConfig::default(), None).unwrap();
    assert_eq!((w.runs, w.collisions, w.left_table, w.goals_reached), (100, 0, 0, 100), "{w:?}");
    assert!(w.max_tracking_error <= w.level, "{w:?}");
}

/// The shipped 5D solve (about 13 min on 2 cores, so not in the suite: run it with
/// `cargo test --release -p reachtab-precompute --test dynamic_car -- --ignored`). Measured by
/// the CLI on the same grid: no run above the value it started at (-0.0004 m in 20 s runs,
/// -0.0012 m in the 120 s runs from near the bottom; docs/fastrack.md); allowed a quarter of
/// its 4 cm cell. (The grid shipped before, with 17 speed and 25 turn-rate nodes, held too, on
/// a 5 s window; on a 0.5 s window it went +0.024 m in the 120 s runs; the one before that,
/// with 12 and 17 nodes, went 0.049 m, 1.2 cells, over in 20 s.) Passed on this grid in 1206 s
/// beside another 5D solve.
#[test]
#[ignore = "13 min 5D solve; run with --ignored"]
fn the_shipped_car_table_holds_its_bound_in_1000_worst_case_runs_and_100_worlds() {
    car_table_holds_its_bound(&shipped());
}

/// The fine grid (speed and turn rate 1.5x finer, 18.0 M nodes, about 40 min), the shipped
/// grid's refinement check. Measured by the CLI on the same grid: -0.0004 m over the start in
/// 20 s and in 120 s runs, -0.0012 m in the 120 s runs from near the bottom. Allowed: a
/// quarter of its 4 cm cell.
#[test]
#[ignore = "40 min 5D solve; run with --ignored"]
fn the_fine_car_table_holds_its_bound_in_1000_worst_case_runs_and_100_worlds() {
    car_table_holds_its_bound(&fine());
}
