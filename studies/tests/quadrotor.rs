//! FaSTrack's 10D near-hover quadrotor by decomposition, end to end: each chain's bound holds
//! in 1000 closed-loop runs against the table's worst-case adversary, the vertical bound moves
//! the right way with the thrust and the planner's speed, the lateral one with the tilt and
//! the planner's speed, the 10D
//! quadrotor flies 3D rooms on the three chain tables without a collision, and specs that do
//! not fit are refused at the key.

use reachtab_precompute::rng::SplitMix64;
use reachtab_precompute::tracking::{Bound, attitude_box};
use reachtab_precompute::{Problem, SolveOptions, solve, table_builder, tracking};
use reachtab_runtime::Table;
use reachtab_runtime::models::InputVec;
use reachtab_runtime::tracker::Tracker;
use reachtab_studies::fastrack::quad_world::run_quad_worlds;
use reachtab_studies::world::WorldConfig;
use std::sync::OnceLock;

/// The near-hover quadrotor block (FaSTrack's published parameters unless overridden).
fn tracker_block(sub: &str, max_angle: f64, max_thrust: f64) -> String {
    format!(
        r#"
[tracking.tracker]
type = "near_hover_quadrotor"
subsystem = "{sub}"
gravity = 9.81
d0 = 10.0
d1 = 8.0
n0 = 10.0
max_angle = {max_angle}
thrust_gain = 0.91
max_thrust = {max_thrust}
"#
    )
}

const ANGLE: f64 = 0.3490658503988659;
const THRUST: f64 = 14.715;

/// A lateral (x) chain spec on the shipped spacing (smaller box). The attitude axes need
/// about the shipped resolution (23 nodes each): with 15-17 nodes the closed loop ran 0.17 m
/// past V(0), and the bound moved by 0.2 m between two such grids (docs/fastrack.md).
fn lateral(max_angle: f64, planner: f64) -> String {
    lateral_on(max_angle, planner, 0)
}

/// [`lateral`] with the attitude axes widened by `more` nodes a side at the same spacing (a
/// larger tilt needs a larger attitude box).
fn lateral_on(max_angle: f64, planner: f64, more: usize) -> String {
    let (dth, dom) = (1.1 / 22.0, 8.0 / 22.0);
    let (th, om) = (0.55 + more as f64 * dth, 4.0 + more as f64 * dom);
    let n = 23 + 2 * more;
    format!(
        r#"
[grid]
lo = [-1.125, -1.5, -{th:?}, -{om:?}]
hi = [1.125, 1.5, {th:?}, {om:?}]
n = [31, 31, {n}, {n}]
[tracking]
disturbance = [0.1, 0.1, 0.1]
{}
[tracking.planner]
type = "point"
max_speed = [{planner}, {planner}, {planner}]
[solve]
horizon = 15.0
dissipation = "local"
converge_tol = 0.01
converge_window = 0.5
"#,
        tracker_block("x", max_angle, 14.715)
    )
}

/// A vertical (z) chain spec.
fn vertical(max_thrust: f64, planner: f64) -> String {
    format!(
        r#"
[grid]
lo = [-1.5, -2.0]
hi = [1.5, 2.0]
n = [61, 61]
[tracking]
disturbance = [0.1, 0.1, 0.1]
{}
[tracking.planner]
type = "point"
max_speed = [{planner}, {planner}, {planner}]
[solve]
horizon = 15.0
dissipation = "local"
converge_tol = 0.005
converge_window = 0.5
"#,
        tracker_block("z", ANGLE, max_thrust)
    )
}

fn solved(text: &str) -> (reachtab_tables::AlignedBytes, Bound) {
    let p = Problem::from_str(text, None).unwrap();
    let sol = solve(&p, &SolveOptions::default()).unwrap();
    let b = tracking::bound(&p.job(), p.tracking.as_ref().unwrap(), &sol).unwrap();
    (table_builder(&p, &sol).unwrap().build().unwrap(), b)
}

/// The base x and z chains, solved once per test binary.
fn base() -> &'static ((reachtab_tables::AlignedBytes, Bound), (reachtab_tables::AlignedBytes, Bound)) {
    static T: OnceLock<((reachtab_tables::AlignedBytes, Bound), (reachtab_tables::AlignedBytes, Bound))> =
        OnceLock::new();
    T.get_or_init(|| (solved(&lateral(ANGLE, 0.5)), solved(&vertical(THRUST, 0.5))))
}

/// Closed loop of one chain in relative coordinates: the tracker's optimal control against
/// the table's worst-case adversary (planner plus disturbance at their bound), from `runs`
/// random starts with `V <= level` (inside the attitude box where there is one), `secs` each
/// at a `hold` of the inputs (RK4, 8 substeps; the suite's runs hold them 10 ms). Returns the
/// largest `|r|` seen and the largest rise of `V` along the runs. With `switching = Some(c)` the adversary is the closed form's instead
/// (docs/fastrack.md, "The z chain's exact bound"): `r' = v + c` pushed at `+c` until the
/// velocity is down to `-c`, then at `-c` until it is up to `+c`, and so on.
fn chain_loop<const D: usize>(
    table: &Table<'_>,
    runs: usize,
    seed: u64,
    attitude: Option<(f64, f64)>,
    secs: f64,
    hold: f32,
    switching: Option<f32>,
) -> (f64, f64, f32) {
    let tracker = Tracker::<D>::new(table).unwrap();
    let level = tracker.value_at_origin();
    let tracker = tracker.with_level(level).unwrap();
    let view = *tracker.table();
    let model = *view.model().unwrap();
    let axes = table.axes();
    let mut rng = SplitMix64::new(seed);
    let (mut worst, mut rise) = (0.0f64, 0.0f64);
    for run in 0..runs {
        // Run 0 starts at rest at the planner; the others anywhere in {V <= level}.
        let mut r = [0f32; D];
        if run > 0 {
            // {V <= level} may be a thin shell when teb is close to V(0): give up after a
            // while and start at rest.
            for _ in 0..20_000 {
                for (k, a) in axes.iter().enumerate() {
                    let (mut lo, mut hi) = (a.lo, a.hi);
                    if let (Some((th, om)), 2 | 3) = (attitude, k) {
                        let b = if k == 2 { th } else { om };
                        (lo, hi) = (-b, b);
                    }
                    r[k] = (lo + (hi - lo) * rng.next_f64()) as f32;
                }
                if view.value(&r).is_ok_and(|v| v <= level) {
                    break;
                }
                r = [0f32; D];
            }
        }
        let v0 = view.value(&r).unwrap();
        let mut push = 1.0f32;
        for _ in 0..(secs / f64::from(hold)).round() as usize {
            let u = tracker.control(&r).unwrap().control;
            let mut d = view.optimal_disturbance(&r).unwrap();
            if let Some(c) = switching {
                if push * r[1] <= -c {
                    push = -push;
                }
                d = InputVec::new(&[push * c]);
            }
            let f = |x: &[f32; D]| {
                let mut out = [0f32; D];
                model.dynamics(x, u.as_slice(), d.as_slice(), &mut out).unwrap();
                out
            };
            let h = hold / 8.0;
            for _ in 0..8 {
                let k1 = f(&r);
                let k2 = f(&std::array::from_fn(|i| r[i] + h / 2.0 * k1[i]));
                let k3 = f(&std::array::from_fn(|i| r[i] + h / 2.0 * k2[i]));
                let k4 = f(&std::array::from_fn(|i| r[i] + h * k3[i]));
                r = std::array::from_fn(|i| r[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
                worst = worst.max(f64::from(r[0].abs()));
            }
            let v = view.value(&r).expect("the relative state stays on the grid");
            rise = rise.max(f64::from(v - v0));
        }
    }
    (worst, rise, level)
}

#[test]
fn each_chain_bound_holds_in_1000_runs_against_the_worst_case_adversary() {
    let ((xb, x), (zb, z)) = base();
    let (tx, tz) = (Table::from_bytes(xb).unwrap(), Table::from_bytes(zb).unwrap());
    let att = attitude_box(10.0, 8.0, 10.0, ANGLE);
    let (wx, rx, lx) = chain_loop::<4>(&tx, 1000, 7, att, 6.0, 0.01, None);
    let (wz, rz, lz) = chain_loop::<2>(&tz, 1000, 8, None, 6.0, 0.01, None);
    // The error stays within the level kept plus an interpolation tolerance of a third of a
    // position cell (x: 0.075 m cells, z: 0.05 m). Measured: x 0.6050 against 0.6083, z
    // 0.1023 against 0.1319; V rose by at most 0.027 (x) and 0.005 (z) along a run.
    let (tol_x, tol_z) = (0.075 / 3.0, 0.05 / 3.0);
    assert!(wx <= f64::from(lx) + tol_x, "x: max |r| {wx} vs level {lx} ({x:?})");
    assert!(wz <= f64::from(lz) + tol_z, "z: max |r| {wz} vs level {lz} ({z:?})");
    // V itself rises by no more than half a cell along the way.
    assert!(rx <= 0.075 / 2.0 && rz <= 0.05 / 2.0, "V rose by {rx} (x) / {rz} (z)");
    // The worst case is felt: the error comes close to the level, not far below it.
    assert!(wx >= 0.7 * f64::from(lx) && wz >= 0.7 * f64::from(lz), "x {wx}/{lx}, z {wz}/{lz}");
}

#[test]
fn more_thrust_or_a_slower_planner_gives_a_smaller_vertical_bound() {
    // The z chain; the lateral chain's test is the next one.
    let (_, z) = &base().1;
    let thrust = solved(&vertical(1.8 * 9.81, 0.5)).1;
    let slow = solved(&vertical(THRUST, 0.3)).1;
    assert!(thrust.teb < z.teb - 0.005 && slow.teb < z.teb - 0.02, "base {z:?}, thrust {thrust:?}, slow {slow:?}");
}

#[test]
fn more_tilt_or_a_slower_planner_gives_a_smaller_lateral_bound() {
    // The lateral chain on the test grid (its spacing is the shipped one's): a planner at
    // 0.3 m/s instead of 0.5, and a tilt of 25 degrees instead of 20 (its attitude box,
    // 0.45 rad and 3.6 rad/s, needs two more nodes a side on the attitude axes). Measured
    // on the shipped grid by hand before: 0.3506 and 0.5645 against 0.6179 m; here (test
    // grid): 0.3294 and 0.5428 against 0.6083.
    let (_, x) = &base().0;
    let slow = solved(&lateral(ANGLE, 0.3)).1;
    let tilt = solved(&lateral_on(25f64.to_radians(), 0.5, 2)).1;
    eprintln!("lateral teb: base {}, planner 0.3 m/s {}, tilt 25 deg {}", x.teb, slow.teb, tilt.teb);
    assert!(slow.teb < x.teb - 0.1, "base {x:?}, slow {slow:?}");
    assert!(tilt.teb < x.teb - 0.02, "base {x:?}, tilt {tilt:?}");
}

#[test]
fn the_quadrotor_flies_3d_rooms_on_its_chain_tables_without_collisions() {
    let ((xb, _), (zb, _)) = base();
    let (tx, tz) = (Table::from_bytes(xb).unwrap(), Table::from_bytes(zb).unwrap());
    let cfg = WorldConfig::<3> { runs: 40, seed: 3, ..WorldConfig::<3>::default() };
    let r = run_quad_worlds([&tx, &tx, &tz], &cfg, None).unwrap();
    assert_eq!((r.runs, r.collisions, r.left_table), (40, 0, 0), "{r:?}");
    assert!(r.goals_reached >= 36, "{r:?}");
    for k in 0..3 {
        // Per axis within the level kept (plus the margin the obstacles are inflated by).
        assert!(r.max_error_axis[k] <= r.level[k] + cfg.margin, "axis {k}: {r:?}");
    }
    assert!(r.replans > 0 && r.replan_ms_median > 0.0, "{r:?}");
}

#[test]
fn the_attitude_box_is_the_impulse_response_bound() {
    // Overdamped loop s^2 + 8 s + 10: the angle's impulse response is positive, so its L1
    // norm is its integral, 1/d0; from rest |θ| <= n0 s_max / d0 (padded by 1%).
    let (th, om) = attitude_box(10.0, 8.0, 10.0, ANGLE).unwrap();
    assert!((th / 1.01 - ANGLE).abs() < 1e-4, "{th}");
    // ω = θ' + d1 θ has the response 10 (s + 8) / ((s + p1)(s + p2)) = A e^(-p1 t) + B e^(-p2 t)
    // with A = 10 (8 - p1) / (p2 - p1) > |B|, positive for all t: its L1 norm is its DC gain
    // n0 d1 / d0 = 8.
    assert!((om / 1.01 - 8.0 * ANGLE).abs() < 1e-3, "{om} vs {}", 1.01 * 8.0 * ANGLE);
    // An underdamped loop rings: the L1 norm exceeds the DC gain.
    let (th_u, _) = attitude_box(10.0, 1.0, 10.0, ANGLE).unwrap();
    assert!(th_u / 1.01 > 1.5 * ANGLE, "{th_u}");
    assert!(attitude_box(-1.0, 8.0, 10.0, ANGLE).is_none());
}

#[test]
fn quadrotor_specs_that_do_not_fit_are_refused_at_the_key() {
    let err = |text: &str| Problem::from_str(text, None).unwrap_err().to_string();
    let base = lateral(ANGLE, 0.5);
    let e = err(&base.replace("subsystem = \"x\"\n", ""));
    assert!(e.contains("tracking.tracker") && e.contains("subsystem"), "{e}");
    let e = err(&base.replace("subsystem = \"x\"", "subsystem = \"w\""));
    assert!(e.contains("tracking.tracker.subsystem") && e.contains("x, y or z"), "{e}");
    let e = err(&base.replace("max_speed = [0.5, 0.5, 0.5]", "max_speed = [0.5, 0.5]"));
    assert!(e.contains("tracking.planner.max_speed") && e.contains("3 position coordinates"), "{e}");
    // The attitude box (|θ| <= 0.353) does not fit with 3 cells to spare.
    let e = err(&base.replace("lo = [-1.125, -1.5, -0.55, -4.0]", "lo = [-1.125, -1.5, -0.4, -4.0]"));
    assert!(e.contains("grid.lo[2]") && e.contains("angle"), "{e}");
    let e = err(&base.replace("max_angle = 0.3490658503988659", "max_angle = 1.7"));
    assert!(e.contains("tracking.tracker.max_angle"), "{e}");
    let e = err(&base.replace("n = [31, 31, 23, 23]", "n = [31, 31, 23]"));
    assert!(e.contains("grid"), "{e}");
    // The z chain on a 4D grid.
    let e = err(&base.replace("subsystem = \"x\"", "subsystem = \"z\""));
    assert!(e.contains("grid.lo") && e.contains("subsystem z"), "{e}");
    let e = err(&vertical(THRUST, 0.5).replace("d0 = 10.0", "d0 = 10.0\nmass = 1.3"));
    assert!(e.contains("tracking.tracker.mass"), "{e}");
}

#[test]
fn quadrotor_chains_that_cannot_work_are_refused() {
    let err = |text: &str| Problem::from_str(text, None).unwrap_err().to_string();
    // A quadrotor that cannot hover.
    let e = err(&vertical(10.0, 0.5));
    assert!(e.contains("tracking.tracker.max_thrust") && e.contains("hover"), "{e}");
    // An attitude box narrower than a cell (no node inside it but 0).
    let tiny = lateral(0.01, 0.5);
    let e = err(&tiny);
    assert!(e.contains("grid.n[2]") && e.contains("narrower than a cell"), "{e}");
    // A loop too slow to settle.
    let e = err(&lateral(ANGLE, 0.5).replace("d1 = 8.0", "d1 = 1e-9"));
    assert!(e.contains("tracking.tracker.d0"), "{e}");
}

/// The shipped chain tables (the x chain is a 4D solve of about 8 min on 2 cores; the whole
/// test took 1115 s beside a 5D solve, so not in the suite: run it with `cargo test --release -p
/// reachtab-precompute --test quadrotor -- --ignored`). Each chain's closed loop, 1000 runs
/// of 6 s and 1000 of 60 s, within a third of its position cell of the level it keeps, and
/// 1000 rooms without a collision, within the level plus the margin per axis. Measured (1115 s
/// beside a 5D solve): x 0.5379 m (60 s: 0.5379) against its level 0.5783, V rising by 0.011;
/// z 0.0992 (60 s: 0.0991) against 0.1091; in the rooms 0 collisions, 1000 goals, per axis
/// 0.5414 / 0.5469 / 0.1108 m against 0.5783 / 0.5783 / 0.1091 (the margin is 0.05 m).
#[test]
#[ignore = "8 min 4D solve plus the runs; run with --ignored"]
fn the_shipped_chain_tables_hold_their_bounds_in_1000_runs_and_1000_rooms() {
    let (xb, x) = solved(include_str!("../../specs/fastrack_quad10d_x.toml"));
    let (zb, z) = shipped_z();
    let (tx, tz) = (Table::from_bytes(&xb).unwrap(), Table::from_bytes(zb).unwrap());
    let att = attitude_box(10.0, 8.0, 10.0, ANGLE);
    let (wx, rx, lx) = chain_loop::<4>(&tx, 1000, 7, att, 6.0, 0.01, None);
    let (wz, rz, lz) = chain_loop::<2>(&tz, 1000, 8, None, 6.0, 0.01, None);
    eprintln!("x: {x:?}\n   max |r| {wx} level {lx} V rise {rx}\nz: {z:?}\n   max |r| {wz} level {lz} V rise {rz}");
    // Shipped position cells: x 3/60 = 0.05 m, z 3/240 = 0.0125 m.
    let (cell_x, cell_z) = (0.05, 0.0125);
    let (tol_x, tol_z) = (cell_x / 3.0, cell_z / 3.0);
    assert!(wx <= f64::from(lx) + tol_x, "x: max |r| {wx} vs level {lx}");
    assert!(wz <= f64::from(lz) + tol_z, "z: max |r| {wz} vs level {lz}");
    // V itself rises by at most a cell along a run.
    assert!(rx <= cell_x && rz <= cell_z, "V rose by {rx} (x) / {rz} (z)");
    // Ten times as long: the worst case does not build the error up past the level with time
    // (a table stopped on a 0.5 s window did: x +0.019 m in 60 s runs, docs/fastrack.md).
    let (wx, rx, _) = chain_loop::<4>(&tx, 1000, 9, att, 60.0, 0.01, None);
    let (wz, rz, _) = chain_loop::<2>(&tz, 1000, 10, None, 60.0, 0.01, None);
    eprintln!("60 s runs: x max |r| {wx} V rise {rx}, z max |r| {wz} V rise {rz}");
    assert!(wx <= f64::from(lx) + tol_x && wz <= f64::from(lz) + tol_z, "60 s: x {wx} / {lx}, z {wz} / {lz}");
    let cfg = WorldConfig::<3> { runs: 1000, seed: 1, ..WorldConfig::<3>::default() };
    let r = run_quad_worlds([&tx, &tx, &tz], &cfg, None).unwrap();
    eprintln!("{r:?}");
    assert_eq!((r.runs, r.collisions, r.left_table), (1000, 0, 0), "{r:?}");
    assert!(r.goals_reached >= 990, "{r:?}");
    for k in 0..3 {
        assert!(r.max_error_axis[k] <= r.level[k] + cfg.margin, "axis {k}: {r:?}");
    }
}

/// The z chain's closed form (docs/fastrack.md, "The z chain's exact bound"): with C the
/// planner's speed plus the disturbance and A = kT T_max - g the climb, the adversary forces
/// an error span of (2C)^2 / (2 min(A, g)) and a tracker keeps half of it, so
/// teb = value_at_origin = C^2 / min(A, g).
fn z_exact(max_thrust: f64, planner: f64) -> f64 {
    let c = planner + 0.1;
    let climb = 0.91 * max_thrust - 9.81;
    c * c / climb.min(9.81)
}

/// The shipped z chain, solved once per test binary.
fn shipped_z() -> &'static (reachtab_tables::AlignedBytes, Bound) {
    static T: OnceLock<(reachtab_tables::AlignedBytes, Bound)> = OnceLock::new();
    T.get_or_init(|| solved(include_str!("../../specs/fastrack_quad10d_z.toml")))
}

#[test]
fn the_z_chain_keeps_its_level_against_the_closed_forms_switching_adversary() {
    let (bytes, b) = shipped_z();
    let t = Table::from_bytes(bytes).unwrap();
    let (exact, cell, c) = (z_exact(THRUST, 0.5), 3.0 / 240.0, 0.6);
    // Run 0 alone starts at rest at the planner: no tracker keeps less than the closed form
    // against this adversary, and this one keeps its level (measured 0.1056 at a 3 ms hold).
    let (w0, _, level) = chain_loop::<2>(&t, 1, 8, None, 6.0, 0.003, Some(c));
    assert!(w0 >= exact - 1e-4 && w0 <= f64::from(level), "from rest {w0}, exact {exact}, level {level} ({b:?})");
    // 1000 starts with V <= level, 3 ms hold: within the level plus a third of a cell
    // (measured 0.1057 against 0.1091).
    let (w, _, _) = chain_loop::<2>(&t, 1000, 8, None, 6.0, 0.003, Some(c));
    assert!(w <= f64::from(level) + cell / 3.0, "3 ms hold: {w} vs level {level}");
    // At a 10 ms hold the reversal catches the tracker braking: up to about C g h / A = 0.016 m
    // more (measured 0.1183, 0.009 past the level). Within a cell of the level.
    let (w10, _, _) = chain_loop::<2>(&t, 1000, 8, None, 6.0, 0.01, Some(c));
    assert!(w10 <= f64::from(level) + cell, "10 ms hold: {w10} vs level {level}");
}

#[test]
fn the_shipped_z_chain_matches_its_closed_form_within_a_cell_and_from_above() {
    // The shipped spec, then more thrust (the climb 6.26 m/s^2) and a slower planner, on the
    // shipped grid (cell 3/240 m). Local LF's viscosity errs upward, so each table is at or
    // above the exact value (less 5 % of a cell for f32) and within one cell of it.
    let shipped = include_str!("../../specs/fastrack_quad10d_z.toml");
    let cell = 3.0 / 240.0;
    for (thrust, planner) in [(THRUST, 0.5), (1.8 * 9.81, 0.5), (THRUST, 0.3)] {
        let spec = shipped
            .replace("max_thrust = 14.715", &format!("max_thrust = {thrust}"))
            .replace("max_speed = [0.5, 0.5, 0.5]", &format!("max_speed = [{planner}, {planner}, {planner}]"));
        assert!(shipped.contains("n = [241, 241]") && (spec != shipped) == (thrust != THRUST || planner != 0.5));
        let b = if spec == shipped { shipped_z().1.clone() } else { solved(&spec).1 };
        let exact = z_exact(thrust, planner);
        eprintln!(
            "thrust {thrust} planner {planner}: exact {exact:.4}, teb {:.4}, V(0) {:.4}",
            b.teb, b.value_at_origin
        );
        for (name, got) in [("teb", b.teb), ("value_at_origin", b.value_at_origin)] {
            assert!(got >= exact - 0.05 * cell && got <= exact + cell, "{name} {got} vs exact {exact} ({b:?})");
        }
    }
}

#[test]
fn a_semi_lagrangian_z_table_pinned_at_l_is_flagged_and_the_local_lf_one_is_not() {
    // The z chain on 121 x 121: local LF's minimum (0.1311 m, 5.2 cells of 0.025 m) lies above l at
    // its node; semi-Lagrangian whole steps stop at 0.0750 m = l at 3 cells, a table whose
    // own worst case went 0.0154 m past its level (docs/fastrack.md). The flag must tell them
    // apart, and only the semi-Lagrangian one gets the warning.
    let shipped = include_str!("../../specs/fastrack_quad10d_z.toml");
    // The grid this was measured on, coarser than the shipped 241 x 241.
    let text = shipped.replace("n = [241, 241]", "n = [121, 121]");
    let sl = text.replace("dissipation = \"local\"", "scheme = \"semi_lagrangian\"\ncfl = 4");
    assert!(text != shipped && sl != text, "specs/fastrack_quad10d_z.toml changed");
    for (spec, pinned) in [(text.to_string(), false), (sl, true)] {
        let p = Problem::from_str(&spec, None).unwrap();
        let sol = solve(&p, &SolveOptions::default()).unwrap();
        let b = tracking::bound(&p.job(), p.tracking.as_ref().unwrap(), &sol).unwrap();
        assert_eq!(b.min_at_l, pinned, "{b:?}");
        let w = tracking::pinned_warning(&p.job(), &b);
        assert_eq!(w.is_some(), pinned, "{w:?}");
        if pinned {
            // l at the minimizing node: a whole number of z cells from the planner.
            let cells = b.teb / 0.025;
            assert!((cells - cells.round()).abs() < 1e-3, "{b:?}");
        }
    }
}
