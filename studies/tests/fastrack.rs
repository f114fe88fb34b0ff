//! FaSTrack tracking-error bounds end to end: the exact case of a stationary planner (the car
//! can do no better than circle it at its turning radius), monotonicity in the tracker's
//! authority and the planner's speed, the shipped spec's bound holding in 1000 closed-loop
//! runs against the table's worst-case planner, the shipped box not clipping the value, the
//! shipped bound moving by less than a cell on a finer grid, and the refusals (box too small,
//! planner too fast, specs that do not fit).

use reachtab_precompute::solver::settings::Mode;
use reachtab_precompute::tracking::{Bound, BoundError};
use reachtab_precompute::{Problem, SolveOptions, TableError, solve, table_builder, tracking};
use reachtab_runtime::Table;
use reachtab_studies::fastrack::dubins::{StudyReport, run_study};
use reachtab_studies::fastrack::{Adversary, StudyConfig};
use std::sync::OnceLock;

const SHIPPED: &str = include_str!("../../specs/fastrack_dubins.toml");
const DISTURBED: &str = include_str!("../../specs/fastrack_dubins_disturbed.toml");

/// A Dubins-vs-point tracking spec.
fn spec(half: f64, n: [u64; 3], turn: f64, planner: f64, tol: f64, horizon: f64) -> String {
    format!(
        r#"
[grid]
lo = [-{half}, -{half}, 0.0]
hi = [{half}, {half}, 6.283185307179586]
n = [{}, {}, {}]
periodic = [false, false, true]
[tracking.tracker]
type = "dubins_car"
speed = 1.0
max_turn_rate = {turn}
[tracking.planner]
type = "point"
max_speed = [{planner}, {planner}]
[solve]
horizon = {horizon}
dissipation = "local"
converge_tol = {tol}
converge_window = 0.5
"#,
        n[0], n[1], n[2]
    )
}

fn bound_of(text: &str) -> Result<Bound, BoundError> {
    let p = Problem::from_str(text, None).unwrap();
    let sol = solve(&p, &SolveOptions::default()).unwrap();
    tracking::bound(&p.job(), p.tracking.as_ref().unwrap(), &sol)
}

/// A spec's table bytes and bound, from one solve.
fn table_and_bound(text: &str) -> (reachtab_tables::AlignedBytes, Bound) {
    let p = Problem::from_str(text, None).unwrap();
    let sol = solve(&p, &SolveOptions::default()).unwrap();
    let b = tracking::bound(&p.job(), p.tracking.as_ref().unwrap(), &sol).unwrap();
    (table_builder(&p, &sol).unwrap().build().unwrap(), b)
}

/// The shipped spec, solved once per test binary.
fn shipped() -> &'static (reachtab_tables::AlignedBytes, Bound) {
    static T: OnceLock<(reachtab_tables::AlignedBytes, Bound)> = OnceLock::new();
    T.get_or_init(|| table_and_bound(SHIPPED))
}

/// The shipped spec with a position disturbance, solved once per test binary.
fn disturbed() -> &'static (reachtab_tables::AlignedBytes, Bound) {
    static T: OnceLock<(reachtab_tables::AlignedBytes, Bound)> = OnceLock::new();
    T.get_or_init(|| table_and_bound(DISTURBED))
}

#[test]
fn the_exact_case_matches_the_turning_radius() {
    // Stationary planner: the best the car (v = 1, ω = 1.5) can do is circle it at
    // r = v/ω = 2/3 m, so teb = 2/3; from r = 0 it must swing out to 2r = 4/3.
    let dx = 3.0 / 60.0;
    let b = bound_of(&spec(1.5, [61, 61, 81], 1.5, 0.0, 0.03, 10.0)).unwrap();
    let (teb, v0) = (2.0 / 3.0, 4.0 / 3.0);
    // V(0) lies within a cell of 4/3 (measured 1.3217: 0.23 cells).
    assert!((b.value_at_origin - v0).abs() <= dx, "{b:?}");
    // The TEB: numerical viscosity at the circling orbit (a kink of V that no characteristic
    // sweeps away) only raises V, so the estimate is conservative; measured 0.7497 = 1.66
    // cells above 2/3 at this grid (docs/fastrack.md: why, and how it moves with the grid).
    // The tolerance is 2 cells, not the issue's one: semi-Lagrangian steps meet one (below).
    assert!(b.teb >= teb - 0.01, "below the exact bound: {b:?}");
    assert!(b.teb - teb <= 2.0 * dx, "{b:?}");
    assert!(b.converged_at < 10.0 && b.residual < 0.03, "{b:?}");
}

/// The same spec solved by semi-Lagrangian steps of `cfl` CFL steps each.
fn semi_lagrangian(text: &str, cfl: f64) -> String {
    assert!(text.contains("dissipation = \"local\""));
    text.replace("dissipation = \"local\"", &format!("scheme = \"semi_lagrangian\"\ncfl = {cfl}"))
}

#[test]
fn semi_lagrangian_steps_match_the_turning_radius_within_a_cell() {
    // The exact case of the test above, on the same grid and stopping rule: the clamped cubic
    // read at the feet keeps the circling orbit's kink (measured teb 0.6986, 0.64 cells above
    // 2/3; V(0) 1.3305, 0.06 cells below 4/3; stops at τ 3.02 s).
    let dx = 3.0 / 60.0;
    let b = bound_of(&semi_lagrangian(&spec(1.5, [61, 61, 81], 1.5, 0.0, 0.03, 10.0), 4.0)).unwrap();
    let (teb, v0) = (2.0 / 3.0, 4.0 / 3.0);
    assert!(b.teb >= teb - 0.01, "below the exact bound: {b:?}");
    assert!(b.teb - teb <= dx, "{b:?}");
    assert!((b.value_at_origin - v0).abs() <= dx, "{b:?}");
    assert!(b.converged_at < 10.0 && b.residual < 0.03, "{b:?}");
}

#[test]
fn semi_lagrangian_tables_are_bit_identical_on_one_and_two_threads() {
    // A moving planner (four corners of its velocity box per control level); a stored time
    // inside the horizon, so the feet are rebuilt for the short step that lands on it and
    // back after it.
    // Whole and split into x, y and the heading (three sub-steps, both scratch grids).
    let whole = semi_lagrangian(&spec(1.5, [31, 29, 23], 1.5, 0.1, 0.05, 1.0), 3.0)
        .replace("[solve]", "[solve]\nsave_times = [0.5]");
    let split = whole.replace("[solve]", "[solve]\nsplit = [[0], [1], [2]]");
    let bits = |o: &reachtab_precompute::Solution| o.values().iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let mut finals = Vec::new();
    for text in [whole, split] {
        let p = Problem::from_str(&text, None).unwrap();
        let one = solve(&p, &SolveOptions { threads: Some(1) }).unwrap();
        let two = solve(&p, &SolveOptions { threads: Some(2) }).unwrap();
        assert!(one.state.steps > 3, "{}", one.state.steps);
        assert_eq!(one.state.slices.iter().map(|(t, _)| *t).collect::<Vec<_>>(), vec![0.5]);
        assert_eq!(bits(&one), bits(&two));
        assert_eq!(one.state.slices, two.state.slices);
        finals.push(one.values().to_vec());
    }
    // The split is a different scheme (not the whole one relabelled), and a consistent one:
    // the two agree to within a cell (0.1 m) everywhere on this short horizon (measured 0.076).
    let diff = finals[0].iter().zip(&finals[1]).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(diff > 0.0 && diff < 0.1, "max |whole - split| = {diff}");
}

#[test]
fn semi_lagrangian_is_refused_outside_its_reach() {
    let err = |text: &str| Problem::from_str(text, None).unwrap_err();
    // More than 8 CFL steps per step.
    let e = err(&semi_lagrangian(&spec(1.5, [31, 31, 21], 1.5, 0.0, 0.05, 1.0), 9.0));
    assert_eq!(e.key, "solve.cfl", "{e}");
    // Fewer than 4 nodes on an axis (the cubic's taps).
    let e = err(&semi_lagrangian(&spec(1.5, [31, 31, 3], 1.5, 0.0, 0.05, 1.0), 2.0));
    assert_eq!(e.key, "grid.n[2]", "{e}");
    // Feet beyond the memory limit: 1001 x 1001 x 401 nodes x 20 candidates x 3 floats (96 GB),
    // refused before anything is allocated.
    let e = err(&semi_lagrangian(&spec(1.5, [1001, 1001, 401], 1.5, 0.1, 0.05, 1.0), 2.0));
    assert_eq!(e.key, "solve.scheme", "{e}");
    assert!(e.to_string().contains("GiB"), "{e}");
    // Five dimensions: 1024 taps per foot, unless split.
    let car =
        include_str!("../../specs/fastrack_car5d.toml").replace("[solve]", "[solve]\nscheme = \"semi_lagrangian\"");
    let e = err(&car);
    assert_eq!(e.key, "solve.scheme", "{e}");
    assert!(e.to_string().contains("4 dimensions") && e.to_string().contains("solve.split"), "{e}");
    let split = |groups: &str| car.replace("[solve]", &format!("[solve]\nsplit = {groups}"));
    assert!(Problem::from_str(&split("[[0, 1, 2], [3], [4]]"), None).is_ok());
    // The planner's turn rate moves x, y and the heading: they cannot be split apart.
    let e = err(&split("[[0, 1], [2], [3], [4]]"));
    assert_eq!(e.key, "solve.split", "{e}");
    assert!(e.to_string().contains("disturbance 0 moves axes [0, 1, 2]"), "{e}");
    // Not a partition of the axes, or a group of more than 4.
    for (groups, why) in [
        ("[[0, 1, 2], [3]]", "axis 4 is in no group"),
        ("[[0, 1, 2], [3, 4], [4]]", "axis 4 is in two groups"),
        ("[[0, 1, 2], [3], [5]]", "axis 5 is not an axis"),
        ("[[0, 1, 2, 3, 4]]", "1 to 4 axes"),
        ("[[0, 1, 2], [], [3, 4]]", "1 to 4 axes"),
    ] {
        let e = err(&split(groups));
        assert_eq!(e.key, "solve.split", "{groups}: {e}");
        assert!(e.to_string().contains(why), "{groups}: {e}");
    }
    // A split without semi-Lagrangian steps.
    let e =
        err(&include_str!("../../specs/fastrack_car5d.toml")
            .replace("[solve]", "[solve]\nsplit = [[0, 1, 2], [3], [4]]"));
    assert_eq!(e.key, "solve.split", "{e}");
}

#[test]
fn split_semi_lagrangian_steps_match_the_turning_radius_within_a_cell() {
    // The exact case split into (x, y) and the heading (the planner's velocity moves x and y,
    // the turn rate the heading): each step a sub-step of x and y at the node's heading, then
    // one of the heading. Lie splitting is first order in the step; measured teb 0.7007 (0.68
    // cells above 2/3, the whole step's 0.64), V(0) 1.3249 (0.17 cells below 4/3), stop τ 3.02 s.
    let dx = 3.0 / 60.0;
    let text = semi_lagrangian(&spec(1.5, [61, 61, 81], 1.5, 0.0, 0.03, 10.0), 4.0)
        .replace("[solve]", "[solve]\nsplit = [[0, 1], [2]]");
    let b = bound_of(&text).unwrap();
    let (teb, v0) = (2.0 / 3.0, 4.0 / 3.0);
    assert!(b.teb >= teb - 0.01, "below the exact bound: {b:?}");
    assert!(b.teb - teb <= dx, "{b:?}");
    assert!((b.value_at_origin - v0).abs() <= dx, "{b:?}");
    assert!(b.converged_at < 10.0 && b.residual < 0.03, "{b:?}");
}

#[test]
fn more_authority_or_a_slower_planner_gives_a_smaller_bound() {
    // Finite differences, semi-Lagrangian steps of 4 CFL steps, and the same split into x, y
    // and the heading (the planner moves x and y in their own sub-steps, the car's turn the
    // heading in its own: a sub-step that dropped either input would fail one of the two).
    let split = |t: String| semi_lagrangian(&t, 4.0).replace("[solve]", "[solve]\nsplit = [[0], [1], [2]]");
    let schemes: [&dyn Fn(String) -> String; 3] = [&|t| t, &|t| semi_lagrangian(&t, 4.0), &split];
    for (i, scheme) in schemes.iter().enumerate() {
        let teb = |turn: f64, planner: f64| {
            bound_of(&scheme(spec(2.5, [51, 51, 41], turn, planner, 0.03, 15.0))).unwrap().teb
        };
        let (base, agile, fast) = (teb(1.5, 0.1), teb(2.5, 0.1), teb(1.5, 0.2));
        // Turning radius 0.4 m instead of 0.667: well apart.
        assert!(agile < base - 0.1, "scheme {i}: turn rate 2.5: {agile} vs 1.5: {base}");
        assert!(fast > base + 0.05, "scheme {i}: planner 0.2: {fast} vs 0.1: {base}");
    }
}

/// 1000 runs of a Dubins tracking table against its worst case and against random planners
/// (and disturbance): every run within the bound its own start promised, V(r0) <= teb + 0.05,
/// up to one `cell` for interpolation and the 10 ms hold; none leaves the grid.
fn closed_loops_hold(
    bytes: &reachtab_tables::AlignedBytes,
    b: &Bound,
    cell: f64,
    seed: u64,
) -> (StudyReport, StudyReport) {
    let t = Table::from_bytes(bytes).unwrap();
    assert_eq!(t.scalar("teb"), Some(b.teb));
    let cfg = StudyConfig { runs: 1000, seed, ..StudyConfig::default() };
    let opt = run_study(&t, &cfg).unwrap();
    let rnd = run_study(&t, &StudyConfig { adversary: Adversary::Random, ..cfg }).unwrap();
    for r in [&opt, &rnd] {
        assert_eq!((r.runs, r.left_grid), (1000, 0), "{r:?}");
        assert!(r.max_late_excess <= cell, "{r:?}");
        assert!(r.max_tracking_error <= b.teb + cfg.start_margin + cell, "{r:?}");
        assert!(r.max_start_value <= b.teb + cfg.start_margin + 1e-6, "{r:?}");
    }
    eprintln!("worst case {opt:?}\nrandom {rnd:?}");
    (opt, rnd)
}

#[test]
fn the_shipped_bound_holds_in_1000_runs_against_the_worst_case_planner() {
    let (bytes, b) = shipped();
    // Measured: 0.040 m inside the start's V after the first second against the worst case.
    let (opt, rnd) = closed_loops_hold(bytes, b, 5.0 / 80.0, 5);
    // The table's worst case pushes harder than random planners do.
    assert!(opt.max_late_excess > rnd.max_late_excess + 0.01, "{opt:?} {rnd:?}");
}

#[test]
fn the_disturbed_bound_holds_in_1000_runs_against_the_worst_case_planner_and_disturbance() {
    let (bytes, b) = disturbed();
    // Measured: 0.039 m inside against the worst case, 0.069 m against random ones.
    let (opt, rnd) = closed_loops_hold(bytes, b, 6.0 / 96.0, 6);
    assert!(opt.max_late_excess > rnd.max_late_excess, "{opt:?} {rnd:?}");
    // The disturbance costs bound: the undisturbed table's is lower.
    assert!(b.teb > shipped().1.teb + 0.02, "{b:?} vs {:?}", shipped().1);
}

/// The bound of `text` (box ±`half`, `n` nodes per position axis, spacing 2 half / (n - 1))
/// against the same spec on a box half a metre larger at the same spacing: the same `teb` and
/// `value_at_origin` to 5 mm, and at least 6 cells of clearance.
fn a_larger_box_agrees(text: &str, b: &Bound, half: f64, n: u64) {
    let grid = format!("lo = [-{half:.1}, -{half:.1}, 0.0]\nhi = [{half:.1}, {half:.1}, 6.283185307179586]");
    let nodes = format!("n = [{n}, {n}, 61]");
    assert!(text.contains(&grid) && text.contains(&nodes), "the spec's grid changed");
    let (big_half, big_n) = (half + 0.5, n + 16);
    let big = text
        .replace(
            &grid,
            &format!(
                "lo = [-{big_half:.1}, -{big_half:.1}, 0.0]\nhi = [{big_half:.1}, {big_half:.1}, 6.283185307179586]"
            ),
        )
        .replace(&nodes, &format!("n = [{big_n}, {big_n}, 61]"));
    let wide = bound_of(&big).unwrap();
    eprintln!("shipped {b:?}\nwide {wide:?}");
    assert!(b.clearance_cells >= 6, "{b:?}");
    assert!((wide.teb - b.teb).abs() < 0.005, "{wide:?} vs {b:?}");
    assert!((wide.value_at_origin - b.value_at_origin).abs() < 0.005, "{wide:?} vs {b:?}");
}

#[test]
fn the_disturbed_box_does_not_clip_the_value() {
    a_larger_box_agrees(DISTURBED, &disturbed().1, 3.0, 97);
}

#[test]
fn the_bound_at_the_stopping_rule_is_above_the_long_horizon_semi_lagrangian_one() {
    // V only grows with the horizon, so a bound read at the stopping rule could sit below the
    // infinite-horizon one. Semi-Lagrangian steps creep far less (no viscosity; their own
    // error, at V's kinks, is within a cell on the Dubins exact case): solved to
    // τ = 20 s on the shipped box at 61 x 61 x 41, their min V still rises by under 2 mm/s
    // (measured 1.4051 at 15 s, 1.4134 at 20 s; 1.4210 at 30 s in a longer solve), while
    // WENO5 + local LF stops at τ 7.6 s with teb 1.507. The shipped scheme's early stop must
    // stay above the slow one's long value (docs/fastrack.md, "Stopping rule").
    let grid = "n = [81, 81, 61]";
    assert!(SHIPPED.contains(grid), "specs/fastrack_dubins.toml changed");
    let coarse = SHIPPED.replace(grid, "n = [61, 61, 41]");
    let stopped = bound_of(&coarse).unwrap();
    let long = semi_lagrangian(&coarse, 4.0)
        .replace("horizon = 20.0", "horizon = 20.0\nsave_times = [15.0]")
        .replace("converge_tol = 0.02", "converge_tol = 1e-6");
    let p = Problem::from_str(&long, None).unwrap();
    let sol = solve(&p, &SolveOptions::default()).unwrap();
    let min = |v: &[f32]| f64::from(v.iter().fold(f32::INFINITY, |m, &x| m.min(x)));
    let (at15, at20) = (min(&sol.state.slices[0].1), min(sol.values()));
    eprintln!("local LF at its stop {stopped:?}; semi-Lagrangian min V {at15} (15 s), {at20} (20 s)");
    assert!(at20 - at15 < 0.01 && at20 >= at15, "the semi-Lagrangian value has settled to 2 mm/s: {at15} {at20}");
    assert!(stopped.teb > at20 + 0.05, "stopped {} vs long {at20}", stopped.teb);
}

#[test]
fn a_finer_grid_moves_the_shipped_bound_down_by_less_than_a_cell() {
    // The stated test of stability under refinement (docs/fastrack.md, "Under refinement"):
    // every spacing 1.5x finer, the same box and rule. Local LF's error is upward and falls
    // with the cell, so the finer bound must lie below the shipped one by less than a shipped
    // cell (0.0625 m). Measured: 1.4379 to 1.3981 m (0.64 cell); value_at_origin 2.0502 to
    // 2.0551.
    let grid = "n = [81, 81, 61]";
    assert!(SHIPPED.contains(grid), "specs/fastrack_dubins.toml changed");
    let fine = bound_of(&SHIPPED.replace(grid, "n = [121, 121, 91]")).unwrap();
    let b = &shipped().1;
    let cell = 5.0 / 80.0;
    eprintln!("shipped {b:?}\nfiner {fine:?}");
    assert!(fine.teb < b.teb && b.teb - fine.teb < cell, "teb {} -> {}", b.teb, fine.teb);
    assert!(
        (fine.value_at_origin - b.value_at_origin).abs() < cell / 3.0,
        "V(0) {} -> {}",
        b.value_at_origin,
        fine.value_at_origin
    );
}

#[test]
fn the_shipped_box_does_not_clip_the_value() {
    a_larger_box_agrees(SHIPPED, &shipped().1, 2.5, 81);
}

#[test]
fn a_box_too_small_for_the_bound_is_refused() {
    // V(0) = 4/3 does not fit in [-1, 1]^2 with 3 cells to spare.
    let e = bound_of(&spec(1.0, [41, 41, 41], 1.5, 0.0, 0.03, 10.0)).unwrap_err();
    assert!(matches!(e, BoundError::Clipped { .. }), "{e:?}");
    assert!(e.to_string().contains("Enlarge grid.lo/grid.hi"), "{e}");
    // And no table is built from it.
    let text = spec(1.0, [41, 41, 41], 1.5, 0.0, 0.03, 10.0);
    let p = Problem::from_str(&text, None).unwrap();
    let sol = solve(&p, &SolveOptions::default()).unwrap();
    assert!(matches!(table_builder(&p, &sol), Err(TableError::Bound(BoundError::Clipped { .. }))));
}

#[test]
fn a_planner_faster_than_the_car_can_follow_gives_no_bound() {
    // |v_planner| up to 0.8 sqrt 2 = 1.13 m/s > 1 m/s: the distance grows without limit.
    let e = bound_of(&spec(3.0, [41, 41, 21], 1.5, 0.8, 0.03, 12.0)).unwrap_err();
    let BoundError::NotConverged { min_value, .. } = e else { panic!("{e:?}") };
    // Refused because V grows, not only because it had not settled: from every start the
    // planner gains at least 1.13 - 1 = 0.13 m/s, so min V >= 0.13 x 12 s = 1.56 m at the
    // horizon (measured: 4.46). A car that can follow keeps min V near its bound: 2/3 m
    // against a stationary planner, below.
    eprintln!("{e}");
    assert!(min_value >= 1.5, "{e}");
    assert!(e.to_string().contains("faster than the tracker") && e.to_string().contains("min V is"), "{e}");
    // The same refusal for a solve that only ran out of horizon, but there min V stays low
    // (measured: 0.74 at 2 s on this 0.15 m grid).
    let e = bound_of(&spec(3.0, [41, 41, 21], 1.5, 0.0, 0.0001, 2.0)).unwrap_err();
    let BoundError::NotConverged { min_value, .. } = e else { panic!("{e:?}") };
    eprintln!("{e}");
    assert!(min_value < 1.0, "{e}");
}

#[test]
fn tracking_specs_that_do_not_fit_are_refused_at_the_key() {
    let good = spec(1.5, [21, 21, 11], 1.5, 0.1, 0.03, 1.0);
    assert_eq!(Problem::from_str(&good, None).unwrap().settings.mode, Mode::MaxOverTime);
    let named = good.replace("[solve]", "[solve]\nmode = \"max_over_time\"");
    assert_eq!(Problem::from_str(&named, None).unwrap().settings.mode, Mode::MaxOverTime);
    let cases = [
        (
            good.replace("max_speed = [0.1, 0.1]", "max_speed = [0.1, 0.1, 0.1]"),
            "tracking.planner.max_speed",
            "3 entries",
        ),
        (
            good.replace("max_speed = [0.1, 0.1]", "max_speed = [0.1, 0.2]"),
            "tracking.planner.max_speed",
            "one adversary bound",
        ),
        (good.replace("converge_tol = 0.03\n", ""), "solve", "converge_tol"),
        (good.replace("[solve]", "[model]\ntype = \"dubins_car\"\n[solve]"), "model", "derives its own"),
        (good.replace("[solve]", "[solve]\nmode = \"brt\""), "solve.mode", "max_over_time"),
        (good.replace("type = \"dubins_car\"", "type = \"air3d\""), "tracking.tracker.type", "no relative map"),
        (
            good.replace("max_turn_rate = 1.5", "max_turn_rate = 1.5\nmax_disturbance = 0.1"),
            "tracking.tracker.max_disturbance",
            "tracking.disturbance",
        ),
        (
            good.replace("[tracking.planner]", "[tracking]\ndisturbance = [0.1]\n[tracking.planner]"),
            "tracking.disturbance",
            "1 entries",
        ),
        (good.replace("lo = [-1.5, -1.5, 0.0]", "lo = [0.5, -1.5, 0.0]"), "grid.lo[0]", "contain 0"),
        (
            good.replace("n = [21, 21, 11]", "n = [21, 21]")
                .replace(", 6.283185307179586]", "]")
                .replace(", 0.0]", "]")
                .replace(", true]", "]"),
            "grid.lo",
            "relative state",
        ),
    ];
    for (text, key, words) in cases {
        let e = Problem::from_str(&text, None).unwrap_err();
        assert_eq!(e.key, key, "{e}");
        assert!(e.to_string().contains(words), "{e}");
    }
}

#[test]
fn planning_with_the_inflated_bound_never_collides_in_1000_worlds() {
    use reachtab_studies::fastrack::dubins_world::run_worlds;
    use reachtab_studies::world::{Disturbance, WorldConfig};
    // The disturbed spec: the car also fights 0.05 m/s per axis, here the table's worst case.
    let (bytes, _) = disturbed();
    let t = Table::from_bytes(bytes).unwrap();
    let cfg = WorldConfig {
        runs: 1000,
        seed: 2,
        disturbance: Disturbance::Optimal,
        obstacles: 5,
        size: [16.0, 11.0],
        max_time: 120.0,
        ..WorldConfig::default()
    };
    let r = run_worlds(&t, &cfg, None).unwrap();
    assert_eq!((r.runs, r.collisions, r.left_table), (1000, 0, 0), "{r:?}");
    // Starts have V(r0) <= teb + 0.05 = the level kept; one cell (0.0625 m) of tolerance.
    assert!(r.max_tracking_error <= r.level + 0.0625, "{r:?}");
    assert!(r.goals_reached >= 950, "the planner does get through: {r:?}");
    assert!(r.replan_ms_median > 0.0 && r.replans >= 1000, "{r:?}");
}

#[test]
fn decomposition_matches_the_whole_planar_problem() {
    // A planar double integrator (|a| <= 0.5 per axis) tracking a point planner (0.5 m/s per
    // axis) with the error max(|x|, |y|): the axes are independent, so the whole 4D value is
    // max(V_x, V_y) of the 1D (position, velocity) subproblems exactly; here the subproblems are
    // identical. Both solved to the same horizon on the same spacing (position 1/6 m,
    // velocity 0.15 m/s).
    let text = |d: usize| {
        let (lo, hi, n, ty, speed) = if d == 4 {
            ("[-2.0, -1.5, -2.0, -1.5]", "[2.0, 1.5, 2.0, 1.5]", "[25, 21, 25, 21]", "planar_point_mass", "[0.5, 0.5]")
        } else {
            ("[-2.0, -1.5]", "[2.0, 1.5]", "[25, 21]", "double_integrator", "[0.5]")
        };
        format!(
            "[grid]\nlo = {lo}\nhi = {hi}\nn = {n}\n[tracking]\nerror = \"max_axis\"\n[tracking.tracker]\ntype = \"{ty}\"\n\
             max_accel = 0.5\n[tracking.planner]\ntype = \"point\"\nmax_speed = {speed}\n[solve]\nhorizon = 6.0\n\
             dissipation = \"local\"\nconverge_tol = 1e-9\n"
        )
    };
    let run = |d: usize| {
        let p = Problem::from_str(&text(d), None).unwrap();
        solve(&p, &SolveOptions::default()).unwrap().state.value
    };
    let (whole, axis) = (run(4), run(2));
    let (n1, n2) = (25 * 21, 25 * 21 * 25 * 21);
    assert_eq!((axis.len(), whole.len()), (n1, n2));
    // Node (i, j, k, l) of the whole against max(V(i, j), V(k, l)), where that is at most 1.2 m
    // (twice the bound: the states a tracker visits). Beyond, near the velocity edges, the
    // extrapolated boundaries of the 4D and 2D grids differ and so do the values.
    let mut worst = 0f32;
    for (f, w) in whole.iter().enumerate() {
        let (a, b) = (f / n1, f % n1);
        let m = axis[a].max(axis[b]);
        if m <= 1.2 {
            worst = worst.max((w - m).abs());
        }
    }
    let min = |v: &[f32]| v.iter().fold(f32::INFINITY, |m, &x| m.min(x));
    let (teb_whole, teb_axes) = (min(&whole), min(&axis));
    eprintln!("teb whole {teb_whole}, decomposed {teb_axes}, max |V - max(Vx, Vy)| {worst}");
    // Measured: teb 0.628 whole vs 0.588 decomposed (a quarter cell; the whole is the higher:
    // 4D steps are 2x shorter and smooth the kink of max(V_x, V_y) where the axes tie, which
    // raises V there: 0.19 m = 1.2 cells at most).
    let cell = 4.0 / 24.0;
    assert!((teb_whole - teb_axes).abs() <= 0.5 * cell, "whole {teb_whole} vs decomposed {teb_axes}");
    assert!(worst <= 1.5 * cell, "max |V_whole - max(V_x, V_y)| = {worst}");
}
