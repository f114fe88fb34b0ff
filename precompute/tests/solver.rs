//! The HJ solver against exact solutions, invariants and itself: the double integrator's
//! minimum-time sets, observed orders of accuracy on a rigid rotation and a translation, air3D's
//! monotonicity, symmetry and closed-loop safety, thread-count determinism, and exact resume.
#![allow(clippy::needless_range_loop)] // index loops read clearer in these tests

#[path = "../../tests/common/mod.rs"]
mod common;
use common::air3d_spec;

use reachtab_precompute::solver::{self, Control, Silent, SolveState};
use reachtab_precompute::{Problem, SolveOptions, checkpoint, solve, solve_with};
use reachtab_runtime::models::{Air3d, Bounds, ControlAffine, dynamics};
use reachtab_runtime::{DomainPolicy, Table, ValueTable};
use std::sync::atomic::{AtomicBool, Ordering};

fn problem(text: &str) -> Problem {
    Problem::from_str(text, None).expect("valid spec")
}

fn run(problem: &Problem, state: SolveState) -> SolveState {
    let mut silent = Silent;
    let mut control = Control { observer: &mut silent, interrupt: None, checkpoint: None, simd: None };
    solver::run(&problem.job(), state, 1, &mut control).state
}

// ---------------------------------------------------------------------------------------
// Double integrator: minimum time to the origin is known in closed form.

/// Minimum time for x'' = u, |u| <= 1, from (x, v) to rest at the origin. The switching curve
/// is x = -v|v|/2: above it, brake with u = -1 first.
fn min_time(x: f64, v: f64) -> f64 {
    let s = x + v * v.abs() / 2.0;
    if s > 0.0 {
        v + 2.0 * (x + v * v / 2.0).sqrt()
    } else if s < 0.0 {
        -v + 2.0 * (-x + v * v / 2.0).sqrt()
    } else {
        v.abs()
    }
}

fn di_spec(n: usize, horizon: f64, dissipation: &str) -> String {
    format!(
        r#"
[grid]
lo = [-2.0, -2.0]
hi = [2.0, 2.0]
n = [{n}, {n}]
[model]
type = "double_integrator"
max_accel = 1.0
max_disturbance = 0.0
[game]
control = "minimize"
[target]
type = "ball"
center = [0.0, 0.0]
radius = 0.1
[solve]
mode = "brt"
horizon = {horizon}
dissipation = "{dissipation}"
"#
    )
}

/// Points of the curve {t* = t1}, densely: for each v, the x on either side of the switching
/// curve with that minimum time.
fn min_time_level(t1: f64) -> Vec<(f64, f64)> {
    let mut pts = Vec::new();
    for k in 0..=20_000 {
        let v = -t1 + 2.0 * t1 * k as f64 / 20_000.0;
        let above = ((t1 - v) / 2.0).powi(2) - v * v / 2.0; // s > 0 branch
        if above + v * v.abs() / 2.0 >= 0.0 {
            pts.push((above, v));
        }
        let below = -((t1 + v) / 2.0).powi(2) + v * v / 2.0; // s < 0 branch
        if below + v * v.abs() / 2.0 <= 0.0 {
            pts.push((below, v));
        }
    }
    pts
}

/// Starting from the sublevel set {t* <= T0} (as l = t* - T0), the tube after T is exactly
/// {t* <= T0 + T}. Returns the largest distance, in grid cells, from a misclassified node to
/// that set's boundary. (Distances, not times: t* has an infinite slope across the switching
/// curve, so a time error says little there.)
fn di_worst_error(n: usize, dissipation: &str) -> f64 {
    let (t0, horizon) = (0.5, 1.0);
    let p = problem(&di_spec(n, horizon, dissipation));
    let mut state = solver::initial_state(&p.job());
    let mut x = [0.0; 2];
    for (i, v) in state.value.iter_mut().enumerate() {
        p.grid.coords(i, &mut x);
        *v = (min_time(x[0], x[1]) - t0) as f32;
    }
    let out = run(&p, state);
    let level = min_time_level(t0 + horizon);
    let dx = 4.0 / (n - 1) as f64;
    let mut worst = 0.0f64;
    for (i, v) in out.value.iter().enumerate() {
        p.grid.coords(i, &mut x);
        if (*v <= 0.0) != (min_time(x[0], x[1]) <= t0 + horizon) {
            let d = level.iter().map(|(a, b)| (a - x[0]).hypot(b - x[1])).fold(f64::INFINITY, f64::min);
            worst = worst.max(d / dx);
        }
    }
    worst
}

#[test]
fn double_integrator_tube_matches_the_minimum_time_set_and_converges() {
    // Global Lax–Friedrichs (the default) and Godunov's flux (the double integrator's
    // Hamiltonian is separable: u moves v only).
    for dissipation in ["global", "godunov"] {
        let cells: Vec<f64> = [41, 81, 161].iter().map(|&n| di_worst_error(n, dissipation)).collect();
        let dist: Vec<f64> = cells.iter().zip([41, 81, 161]).map(|(c, n)| c * 4.0 / (n - 1) as f64).collect();
        eprintln!(
            "double integrator, {dissipation}: misclassified nodes lie within {cells:?} cells ({dist:?}) of the true boundary"
        );
        // The value has an infinite slope across the switching curve (t* ~ sqrt there), so the
        // zero level converges slower than first order near where it meets the curve; elsewhere
        // nodes are classified right. Bound the worst distance and require it to shrink.
        assert!(dist[2] < 0.2, "{dissipation}: {dist:?}");
        assert!(dist[1] < dist[0] && dist[2] < dist[1], "{dissipation}: {dist:?}");
    }
}

#[test]
fn double_integrator_reach_from_a_small_ball_lies_between_analytic_inner_and_outer_sets() {
    // The shipped kind of problem: target a small ball; the tube at T must contain every
    // state whose minimum time to the origin is <= T (reaching the origin reaches the ball),
    // away from the grid's resolution.
    let p = problem(&di_spec(121, 1.0, "global"));
    let sol = solve(&p, &SolveOptions { threads: Some(2) }).unwrap();
    let mut x = [0.0; 2];
    let dx = 4.0 / 120.0;
    for (i, v) in sol.values().iter().enumerate() {
        p.grid.coords(i, &mut x);
        if min_time(x[0], x[1]) <= 1.0 - 4.0 * dx {
            assert!(*v <= 0.0, "state {x:?} reaches the origin by t* = {} but V = {v}", min_time(x[0], x[1]));
        }
    }
    // And the other side: a state that cannot reach the ball by T is outside. With |u| <= 1,
    // after t the speed lies within t of v and the position in [x + v t - t^2/2, x + v t +
    // t^2/2]; where that interval stays more than 4 cells from [-0.1, 0.1] for every t <= T,
    // or the speed cannot fall to 0.1 in time, the ball is out of reach.
    let margin = 4.0 * dx;
    let unreachable = |x: f64, v: f64| {
        v.abs() - 1.0 > 0.1 + margin
            || (0..=1000).all(|k| {
                let t = f64::from(k) / 1000.0;
                let (lo, hi) = (x + v * t - t * t / 2.0, x + v * t + t * t / 2.0);
                lo > 0.1 + margin || hi < -0.1 - margin
            })
    };
    let mut outside = 0;
    for (i, v) in sol.values().iter().enumerate() {
        p.grid.coords(i, &mut x);
        if unreachable(x[0], x[1]) {
            assert!(*v > 0.0, "state {x:?} cannot reach the ball by T = 1 but V = {v}");
            outside += 1;
        }
    }
    assert!(outside > 121 * 121 / 4, "the check reaches a quarter of the grid: {outside} nodes");
}

// ---------------------------------------------------------------------------------------
// Orders of accuracy on smooth transport with exact solutions.

/// Rigid rotation x' = omega (-y, x): no inputs.
struct Rotation {
    omega: f32,
}

impl ControlAffine<f32, 2, 0, 0> for Rotation {
    fn drift(&self, x: &[f32; 2]) -> [f32; 2] {
        [-self.omega * x[1], self.omega * x[0]]
    }
    fn control_matrix(&self, _: &[f32; 2]) -> [[f32; 0]; 2] {
        [[]; 2]
    }
    fn disturbance_matrix(&self, _: &[f32; 2]) -> [[f32; 0]; 2] {
        [[]; 2]
    }
    fn control_bounds(&self) -> Bounds<f32, 0> {
        Bounds { lo: [], hi: [] }
    }
    fn disturbance_bounds(&self) -> Bounds<f32, 0> {
        Bounds { lo: [], hi: [] }
    }
}

fn bump(x: f64, y: f64) -> f64 {
    (-((x - 0.3).powi(2) + (y - 0.1).powi(2)) / 0.15).exp()
}

/// Max error over |x| <= 0.8 after rotating the bump by a quarter turn (BRS: V(x, τ) =
/// V0(R(ωτ) x)).
/// `rms`: root-mean-square error instead of the maximum.
fn rotation_error(n: usize, scheme: &str, integrator: &str, rms: bool) -> f64 {
    // A wide bump keeps the first-order scheme in its asymptotic range on these grids.
    let angle = std::f64::consts::FRAC_PI_2;
    let text = format!(
        "[grid]\nlo = [-1.0, -1.0]\nhi = [1.0, 1.0]\nn = [{n}, {n}]\n[target]\ntype = \"ball\"\ncenter = [0.0, 0.0]\nradius = 0.5\n[solve]\nmode = \"brs\"\nscheme = \"{scheme}\"\nintegrator = \"{integrator}\"\ncfl = 0.5\n"
    );
    let mut p = problem(&text);
    p.settings.horizon = angle; // omega = 1
    let mut state = solver::initial_state(&p.job());
    let mut x = [0.0; 2];
    for (i, v) in state.value.iter_mut().enumerate() {
        p.grid.coords(i, &mut x);
        *v = bump(x[0], x[1]) as f32;
    }
    let mut silent = Silent;
    let mut control = Control { observer: &mut silent, interrupt: None, checkpoint: None, simd: None };
    let out = solver::run_with_model(&p.job(), &Rotation { omega: 1.0 }, state, 1, &mut control).state;
    let (c, s) = (angle.cos(), angle.sin());
    let (mut worst, mut sq, mut count) = (0.0f64, 0.0f64, 0usize);
    for (i, v) in out.value.iter().enumerate() {
        p.grid.coords(i, &mut x);
        if x[0].hypot(x[1]) <= 0.8 {
            let want = bump(c * x[0] - s * x[1], s * x[0] + c * x[1]);
            let e = (f64::from(*v) - want).abs();
            worst = worst.max(e);
            sq += e * e;
            count += 1;
        }
    }
    if rms { (sq / count as f64).sqrt() } else { worst }
}

fn orders(errors: &[f64]) -> Vec<f64> {
    errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

#[test]
fn rigid_rotation_converges_at_the_schemes_orders() {
    // First order is pre-asymptotic on coarse grids; measured in RMS on finer ones. WENO5 on
    // coarser grids, so its error stays above the f32 rounding floor (~1e-5 here).
    let first: Vec<f64> = [81, 161, 321].iter().map(|&n| rotation_error(n, "upwind1", "rk1", true)).collect();
    let high: Vec<f64> = [31, 61, 121].iter().map(|&n| rotation_error(n, "weno5", "rk3", false)).collect();
    let eno3: Vec<f64> = [31, 61, 121].iter().map(|&n| rotation_error(n, "eno3", "rk3", false)).collect();
    let (o1, o3, o5) = (orders(&first), orders(&eno3), orders(&high));
    eprintln!(
        "rotation: upwind1+rk1 RMS errors {first:?} orders {o1:?}; eno3+rk3 orders {o3:?}; weno5+rk3 max errors {high:?} orders {o5:?}"
    );
    assert!(o1.iter().all(|o| (0.75..=1.25).contains(o)), "upwind1 orders {o1:?}");
    assert!(o3.iter().all(|o| *o >= 2.5), "eno3 orders {o3:?}");
    assert!(o5.iter().all(|o| *o >= 2.5), "weno5 orders {o5:?}");
}

/// Dubins car with no turning: every heading slice translates by v τ along its heading.
fn translation_error(n: usize, scheme: &str, integrator: &str, dissipation: &str) -> f64 {
    let tau = 0.4;
    let text = format!(
        "[grid]\nlo = [-1.0, -1.0, 0.0]\nhi = [1.0, 1.0, 6.283185307179586]\nn = [{n}, {n}, 4]\nperiodic = [false, false, true]\n[model]\ntype = \"dubins_car\"\nspeed = 1.0\nmax_turn_rate = 1e-9\nmax_disturbance = 0.0\n[game]\ncontrol = \"maximize\"\n[target]\ntype = \"ball\"\naxes = [0, 1]\ncenter = [0.0, 0.0]\nradius = 0.5\n[solve]\nmode = \"brs\"\nhorizon = {tau}\nscheme = \"{scheme}\"\nintegrator = \"{integrator}\"\ncfl = 0.5\ndissipation = \"{dissipation}\"\n"
    );
    let p = problem(&text);
    let mut state = solver::initial_state(&p.job());
    let mut x = [0.0; 3];
    let g = |x: f64, y: f64| (-((x + 0.1).powi(2) + (y - 0.05).powi(2)) / 0.08).exp();
    for (i, v) in state.value.iter_mut().enumerate() {
        p.grid.coords(i, &mut x);
        *v = g(x[0], x[1]) as f32;
    }
    let out = run(&p, state);
    let mut worst = 0.0f64;
    for (i, v) in out.value.iter().enumerate() {
        p.grid.coords(i, &mut x);
        if x[0].abs() <= 0.5 && x[1].abs() <= 0.5 {
            let want = g(x[0] + tau * x[2].cos(), x[1] + tau * x[2].sin());
            worst = worst.max((f64::from(*v) - want).abs());
        }
    }
    worst
}

#[test]
fn translation_converges_at_the_schemes_orders() {
    let first: Vec<f64> = [81, 161, 321].iter().map(|&n| translation_error(n, "upwind1", "rk1", "global")).collect();
    let high: Vec<f64> = [41, 81, 161].iter().map(|&n| translation_error(n, "weno5", "rk3", "global")).collect();
    // ENO with global Lax–Friedrichs loses accuracy at smooth extrema of slices whose real
    // speed along an axis is far below the global bound (here: the heading slices moving
    // along x get y-dissipation of speed 1); local dissipation restores the order.
    let eno2: Vec<f64> = [41, 81, 161].iter().map(|&n| translation_error(n, "eno2", "rk2", "local")).collect();
    let eno3: Vec<f64> = [41, 81, 161].iter().map(|&n| translation_error(n, "eno3", "rk3", "local")).collect();
    let god: Vec<f64> = [41, 81, 161].iter().map(|&n| translation_error(n, "weno5", "rk3", "godunov")).collect();
    let (o1, o2, o3, o5) = (orders(&first), orders(&eno2), orders(&eno3), orders(&high));
    let og = orders(&god);
    eprintln!(
        "translation orders: upwind1 {o1:?} eno2 {o2:?} eno3 {o3:?} weno5 {o5:?}, weno5 godunov {og:?}; weno5 errors \
         {high:?}, godunov {god:?}"
    );
    assert!(og.iter().all(|o| *o >= 2.5), "weno5 + godunov orders {og:?}");
    assert!(o1.iter().all(|o| (0.75..=1.25).contains(o)), "upwind1 orders {o1:?}");
    assert!(o2.iter().all(|o| *o >= 1.6), "eno2 orders {o2:?}");
    assert!(o3.iter().all(|o| *o >= 2.5), "eno3 orders {o3:?}");
    assert!(o5.iter().all(|o| *o >= 2.5), "weno5 orders {o5:?}");
}

// ---------------------------------------------------------------------------------------
// air3D: invariants and closed-loop safety.

#[test]
fn air3d_tube_never_grows() {
    let p = problem(&air3d_spec([51, 40, 50], 2.8, "save_times = [1.4]"));
    let sol = solve(&p, &SolveOptions::default()).unwrap();
    let (t_half, half) = &sol.state.slices[0];
    assert_eq!(*t_half, 1.4);
    let full = sol.values();
    // V non-increasing in time (min(H, 0)); f32 RK combinations may round by an ulp.
    let l = p.initial_value();
    for i in 0..full.len() {
        let tol = 1e-5 * full[i].abs().max(1.0);
        assert!(
            half[i] <= l[i] + tol && full[i] <= half[i] + tol,
            "node {i}: l {} V(1.4) {} V(2.8) {}",
            l[i],
            half[i],
            full[i]
        );
    }
    // The tube really grew (not vacuous).
    let inside = |v: &[f32]| v.iter().filter(|&&x| x <= 0.0).count();
    assert!(inside(full) > inside(half) && inside(half) > inside(&l));
}

/// `(near, relative)`: the largest |V(x, y, θ) - V(x, -y, -θ)| over nodes with |V| < 2 (near
/// the zero level), and the largest relative to max(1, |V|) over all nodes, on the
/// 51 x 40 x 50 grid (node (i, j, k) mirrors to (i, 39 - j, (50 - k) % 50)).
fn asymmetry(v: &[f32]) -> (f32, f32) {
    let (n1, n2) = (40, 50);
    let (mut near, mut relative) = (0.0f32, 0.0f32);
    for i in 0..51 {
        for j in 0..n1 {
            for k in 0..n2 {
                let a = v[(i * n1 + j) * n2 + k];
                let b = v[(i * n1 + (n1 - 1 - j)) * n2 + (n2 - k) % n2];
                let d = (a - b).abs();
                if a.abs() < 2.0 {
                    near = near.max(d);
                }
                relative = relative.max(d / a.abs().max(1.0));
            }
        }
    }
    (near, relative)
}

#[test]
fn air3d_is_symmetric_under_mirroring_y_and_heading() {
    // The scheme is mirror-symmetric in exact arithmetic; in f32 the mirrored heading nodes
    // differ by an ulp (sin(2π - θ) vs -sin θ) and mirrored stencils sum in another order.
    // Near the zero level that stays at the rounding floor. Far from it (V ~ 15, next to the
    // x = 20 boundary, heading near 0) WENO5's weights amplify such differences around the
    // ghost extrapolation's kink to ~5e-4 of |V|; the first-order scheme shows the floor.
    let first =
        solve(&problem(&air3d_spec([51, 40, 50], 2.8, "scheme = \"upwind1\"")), &SolveOptions::default()).unwrap();
    let weno = solve(&problem(&air3d_spec([51, 40, 50], 2.8, "")), &SolveOptions::default()).unwrap();
    let (n1, r1) = asymmetry(first.values());
    let (n5, r5) = asymmetry(weno.values());
    eprintln!("asymmetry near the zero level / relative: upwind1 {n1:.2e} / {r1:.2e}, weno5 {n5:.2e} / {r5:.2e}");
    assert!(n1 < 1e-4 && r1 < 1e-4, "upwind1 asymmetry {n1} / {r1}");
    assert!(n5 < 1e-4, "weno5 asymmetry near the zero level {n5}");
    assert!(r5 < 2e-3, "weno5 relative asymmetry {r5}");
}

/// Both players play the table's optimal inputs (held for 10 ms, RK4) from `x0` for `steps`
/// steps. Returns the closest approach and whether the pursuer captured (distance <= 5).
fn play(view: &ValueTable<'_, 3>, model: &Air3d<f64>, x0: [f64; 3], steps: usize) -> (f64, bool) {
    let dt = 0.01;
    let mut x = x0;
    let mut closest = x0[0].hypot(x0[1]);
    for _ in 0..steps {
        let xf = [x[0] as f32, x[1] as f32, x[2] as f32];
        let s = view.value_and_gradient(&xf).unwrap();
        let u = f64::from(view.optimal_control_for(&xf, &s.gradient).unwrap().as_slice()[0]);
        let d = f64::from(view.optimal_disturbance_for(&xf, &s.gradient).unwrap().as_slice()[0]);
        let f = |y: &[f64; 3]| dynamics(model, y, &[u], &[d]);
        let k1 = f(&x);
        let k2 = f(&std::array::from_fn(|i| x[i] + 0.5 * dt * k1[i]));
        let k3 = f(&std::array::from_fn(|i| x[i] + 0.5 * dt * k2[i]));
        let k4 = f(&std::array::from_fn(|i| x[i] + dt * k3[i]));
        x = std::array::from_fn(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        x[2] = x[2].rem_euclid(std::f64::consts::TAU);
        closest = closest.min(x[0].hypot(x[1]));
        if closest <= 5.0 {
            return (closest, true);
        }
    }
    (closest, false)
}

#[test]
fn air3d_closed_loop_from_the_table_escapes_outside_and_is_caught_inside() {
    let p = problem(&air3d_spec([51, 40, 50], 2.8, ""));
    let sol = solve(&p, &SolveOptions::default()).unwrap();
    let bytes = reachtab_precompute::table_builder(&p, &sol).unwrap().build().unwrap();
    let table = Table::from_bytes(&bytes).unwrap();
    let view = ValueTable::<3>::new(&table).unwrap().with_policy(DomainPolicy::Conservative);
    let model = Air3d { evader_speed: 5.0f64, pursuer_speed: 5.0, evader_turn_rate: 1.0, pursuer_turn_rate: 1.0 };
    let mut seed: u64 = 7;
    let mut rand = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut sample = |accept: &dyn Fn(f32, f64) -> bool| loop {
        let x0 = [-6.0 + 26.0 * rand(), -10.0 + 20.0 * rand(), std::f64::consts::TAU * rand()];
        let v = view.value(&[x0[0] as f32, x0[1] as f32, x0[2] as f32]).unwrap();
        if accept(v, x0[0].hypot(x0[1])) {
            return (x0, v);
        }
    };
    // Outside the tube by a margin (and near enough to matter): the evader escapes for the
    // whole horizon against the table's pursuer.
    const MARGIN: f32 = 0.25;
    let mut closest = f64::INFINITY;
    for _ in 0..1000 {
        let (x0, v) = sample(&|v, r| v >= MARGIN && r <= 12.0);
        let (c, captured) = play(&view, &model, x0, 280);
        assert!(!captured, "captured from {x0:?} (V = {v}), closest {c}");
        closest = closest.min(c);
    }
    eprintln!("1000 trials from V >= {MARGIN}: closest approach {closest:.3} m (capture radius 5)");
    // The set is not vacuous: from V <= -0.25 the table's pursuer captures the table's evader
    // within the horizon.
    let captured = (0..300).filter(|_| play(&view, &model, sample(&|v, r| v <= -0.25 && r > 5.0).0, 290).1).count();
    eprintln!("captured {captured} of 300 from V <= -0.25");
    assert!(captured >= 285, "captured {captured} of 300");
}

// ---------------------------------------------------------------------------------------
// Determinism and resume.

#[test]
fn one_and_two_threads_give_bit_identical_tables() {
    for extra in ["", "dissipation = \"local_local\"\ntime_to_reach = true", "dissipation = \"local\"\nmode = \"brs\""]
    {
        let p = problem(&air3d_spec([27, 21, 20], 0.6, extra));
        let one = solve(&p, &SolveOptions { threads: Some(1) }).unwrap();
        let two = solve(&p, &SolveOptions { threads: Some(2) }).unwrap();
        assert_eq!(one.state, two.state, "spec extra {extra:?}");
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(one.values()), bits(two.values()));
    }
}

/// A Dubins car that avoids a disc: separable, so Godunov's flux applies.
fn dubins_godunov_spec(n: [u64; 3]) -> String {
    format!(
        "[grid]\nlo = [-2.0, -2.0, 0.0]\nhi = [2.0, 2.0, 6.283185307179586]\nn = [{}, {}, {}]\nperiodic = [false, false, true]\n\
         [model]\ntype = \"dubins_car\"\nspeed = 1.0\nmax_turn_rate = 1.0\nmax_disturbance = 0.1\n[game]\ncontrol = \
         \"maximize\"\ndisturbance = \"minimize\"\n[target]\ntype = \"ball\"\naxes = [0, 1]\ncenter = [0.0, 0.0]\nradius = \
         0.5\n[solve]\nhorizon = 0.5\ndissipation = \"godunov\"\n",
        n[0], n[1], n[2]
    )
}

#[test]
fn godunov_gives_bit_identical_tables_on_any_threads_and_kernel_build() {
    // Rows of 37 nodes: a 16-node block, an overlapping one and an 8-node tail (AVX-512).
    let p = problem(&dubins_godunov_spec([31, 29, 37]));
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let one = solve(&p, &SolveOptions { threads: Some(1) }).unwrap();
    let two = solve(&p, &SolveOptions { threads: Some(2) }).unwrap();
    assert_eq!(bits(one.values()), bits(two.values()));
    for level in solver::simd_levels() {
        let mut silent = Silent;
        let mut control = Control { observer: &mut silent, interrupt: None, checkpoint: None, simd: Some(level) };
        let out = solver::run(&p.job(), solver::initial_state(&p.job()), 2, &mut control);
        assert_eq!(bits(&out.state.value), bits(one.values()), "{level:?}");
    }
}

#[test]
fn godunov_is_refused_for_a_hamiltonian_that_couples_axes() {
    // air3D's turn rates move x, y and the heading at once.
    let err = Problem::from_str(&air3d_spec([27, 21, 20], 0.6, "dissipation = \"godunov\""), None).unwrap_err();
    assert_eq!(err.key, "solve.dissipation", "{err}");
    assert!(err.to_string().contains("separable"), "{err}");
    Problem::from_str(&dubins_godunov_spec([21, 21, 20]), None).expect("the Dubins car is separable");
}

#[test]
fn semi_lagrangian_steps_are_refused_for_a_tube() {
    let err = Problem::from_str(&air3d_spec([27, 21, 20], 0.6, "scheme = \"semi_lagrangian\""), None).unwrap_err();
    assert_eq!(err.key, "solve.scheme", "{err}");
    assert!(err.to_string().contains("max_over_time"), "{err}");
}

#[test]
fn every_kernel_build_the_cpu_runs_gives_bit_identical_tables() {
    // Rows of 37 nodes: two 16-node blocks and an 8-node tail past the row's end in the
    // AVX-512 build, five 8-node blocks in the AVX2 one.
    let levels = solver::simd_levels();
    for extra in [
        "",
        "scheme = \"eno3\"\ndissipation = \"local\"",
        "scheme = \"upwind1\"\nintegrator = \"rk1\"\ndissipation = \"local_local\"\ntime_to_reach = true",
    ] {
        let p = problem(&air3d_spec([27, 21, 37], 0.4, extra));
        let runs: Vec<_> = levels
            .iter()
            .map(|&level| {
                let mut silent = Silent;
                let mut control =
                    Control { observer: &mut silent, interrupt: None, checkpoint: None, simd: Some(level) };
                let out = solver::run(&p.job(), solver::initial_state(&p.job()), 2, &mut control);
                assert_eq!(out.info.simd, level);
                out.state
            })
            .collect();
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for (level, run) in levels.iter().zip(&runs).skip(1) {
            assert_eq!(bits(&run.value), bits(&runs[0].value), "{level:?} vs baseline, spec extra {extra:?}");
            assert_eq!(run.time_to_reach, runs[0].time_to_reach, "{level:?}");
        }
    }
}

struct StopAfter<'a> {
    steps: u64,
    flag: &'a AtomicBool,
}
impl solver::Observer for StopAfter<'_> {
    fn stepped(&mut self, p: &solver::Progress) {
        if p.steps >= self.steps {
            self.flag.store(true, Ordering::SeqCst);
        }
    }
}

#[test]
fn an_interrupted_and_resumed_solve_equals_an_uninterrupted_one() {
    let p = problem(&air3d_spec(
        [27, 21, 20],
        0.8,
        "time_to_reach = true\nsave_times = [0.2, 0.5]\nconverge_tol = 1e-9\nconverge_window = 0.1",
    ));
    let whole = solve(&p, &SolveOptions { threads: Some(2) }).unwrap();

    let dir = std::env::temp_dir().join(format!("reachtab-resume-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ckpt = checkpoint::path_for(&dir.join("t.rtab"));
    let flag = AtomicBool::new(false);
    let mut observer = StopAfter { steps: 17, flag: &flag };
    let mut save = |s: &SolveState| checkpoint::write(&p, s, &ckpt).unwrap();
    let mut control =
        Control { observer: &mut observer, interrupt: Some(&flag), checkpoint: Some((3600.0, &mut save)), simd: None };
    let first = solve_with(&p, &SolveOptions { threads: Some(1) }, None, &mut control).unwrap();
    assert_eq!(first.status, reachtab_tables::SolveStatus::Interrupted);
    assert_eq!(first.state.steps, 17);
    assert!(first.state.slices.len() == 1, "one stored time passed before the stop");

    let resumed_state = checkpoint::read(&p, &ckpt).unwrap();
    assert_eq!(resumed_state, first.state, "the checkpoint holds the state exactly");
    let mut silent = Silent;
    let mut control = Control { observer: &mut silent, interrupt: None, checkpoint: None, simd: None };
    let rest = solve_with(&p, &SolveOptions { threads: Some(2) }, Some(resumed_state), &mut control).unwrap();
    assert_eq!(rest.state, whole.state);
    assert_eq!(rest.status, whole.status);

    // A checkpoint of another spec is refused.
    let other = problem(&air3d_spec([27, 21, 20], 0.9, ""));
    assert!(matches!(checkpoint::read(&other, &ckpt), Err(checkpoint::CheckpointError::OtherSpec(_))));

    // So is one written by another solver version (the metadata's solver string patched, the
    // checksum sealed again), naming both versions.
    let mut bytes = std::fs::read(&ckpt).unwrap();
    let name = reachtab_precompute::SOLVER.as_bytes();
    let at = bytes.windows(name.len()).position(|w| w == name).expect("the solver is named in the metadata");
    let last = at + name.len() - 1;
    bytes[last] = if bytes[last] == b'9' { b'8' } else { b'9' };
    let c = reachtab_tables::checksum(&bytes);
    bytes[reachtab_tables::OFF_CHECKSUM..reachtab_tables::OFF_CHECKSUM + 4].copy_from_slice(&c.to_le_bytes());
    std::fs::write(&ckpt, &bytes).unwrap();
    let err = checkpoint::read(&p, &ckpt).unwrap_err();
    assert!(matches!(err, checkpoint::CheckpointError::OtherSolver { .. }), "{err}");
    assert!(err.to_string().contains(reachtab_precompute::SOLVER), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_non_finite_value_is_reported_as_divergence() {
    let p = problem(&air3d_spec([27, 21, 20], 0.5, ""));
    let mut state = solver::initial_state(&p.job());
    state.value[5000] = f32::NAN;
    let out = {
        let mut silent = Silent;
        let mut control = Control { observer: &mut silent, interrupt: None, checkpoint: None, simd: None };
        solver::run(&p.job(), state, 2, &mut control)
    };
    assert_eq!(out.ending, solver::Ending::Diverged);
    assert_eq!(out.state.steps, 1, "stops at the first step that sees it");

    // No table is made of it: the error names the first bad node, its coordinates and time.
    let mut state = solver::initial_state(&p.job());
    state.value[5000] = f32::NAN;
    let mut silent = Silent;
    let mut control = Control { observer: &mut silent, interrupt: None, checkpoint: None, simd: None };
    let sol = reachtab_precompute::solve_with(&p, &SolveOptions::default(), Some(state), &mut control).unwrap();
    assert_eq!(sol.status, reachtab_precompute::SolveStatus::Diverged);
    let bad = reachtab_precompute::first_non_finite(&p, &sol.state).expect("a non-finite node");
    let first = sol.state.value.iter().position(|v| !v.is_finite()).unwrap();
    assert_eq!(bad.node, first);
    assert!(first <= 5000, "the NaN spreads only to its stencil: first bad node {first}");
    let mut x = vec![0.0; 3];
    p.grid.coords(first, &mut x);
    assert_eq!(bad.coords, x);
    assert_eq!((bad.tau, bad.steps), (sol.state.tau, 1));
    let path = std::env::temp_dir().join(format!("reachtab-diverged-{}.rtab", std::process::id()));
    let _ = std::fs::remove_file(&path);
    let err = reachtab_precompute::write_table(&p, &sol, &path).unwrap_err();
    // (NaN != NaN, so compare where, not the value.)
    let same = |b: &reachtab_precompute::NonFinite| (b.node, &b.coords, b.tau) == (bad.node, &bad.coords, bad.tau);
    assert!(matches!(err, reachtab_precompute::TableError::NonFinite(ref b) if same(b) && b.value.is_nan()), "{err}");
    let msg = err.to_string();
    assert!(msg.contains(&format!("node {first}")) && msg.contains("after 1 steps"), "{msg}");
    assert!(!path.exists(), "nothing is written for a diverged solve");
}

#[test]
fn global_dissipation_steps_obey_the_cfl_bound_of_its_own_coefficients() {
    // air3D on [-6, 20] x [-10, 10] x [0, 2π): the largest |∂H/∂p_i| bounds over the grid are
    // α1 = |−ve + vp cos θ| + we |x2| <= 10 + 10, α2 = vp |sin θ| + we |x1| <= 5 + 20,
    // α3 = wp + we = 2. Global LF is stable for dt Σ α_i / dx_i <= CFL; a bound from
    // max_x Σ a_i(x) / dx_i would be larger (the maxima of a1 and a2 sit at different nodes).
    let p = problem(&air3d_spec([51, 40, 50], 0.5, ""));
    let sol = solve(&p, &SolveOptions::default()).unwrap();
    let dx = p.grid.spacing();
    // The grid has θ nodes at multiples of 2π/50, where cos θ = -1 is hit (θ = π) and
    // |sin θ| = 1 is not exactly: take the grid's own maximum for α2.
    let sin_max = (0..50).map(|k| (k as f64 * std::f64::consts::TAU / 50.0).sin().abs()).fold(0.0, f64::max);
    let alphas = [20.0, 5.0 * sin_max + 20.0, 2.0];
    let want = 0.75 / alphas.iter().zip(&dx).map(|(a, d)| a / d).sum::<f64>();
    let rel = (sol.info.dt - want).abs() / want;
    assert!(rel < 1e-5, "dt {} vs {want}", sol.info.dt);
}

#[test]
fn a_resumed_solve_converges_where_an_uninterrupted_one_does() {
    // A FaSTrack problem that stops on convergence; interrupted in the middle of a window, so
    // the window's starting value must come back from the checkpoint.
    let text = r#"
[grid]
lo = [-1.5, -1.5, 0.0]
hi = [1.5, 1.5, 6.283185307179586]
n = [31, 31, 21]
periodic = [false, false, true]
[tracking.tracker]
type = "dubins_car"
speed = 1.0
max_turn_rate = 1.5
[tracking.planner]
type = "point"
max_speed = [0.0, 0.0]
[solve]
horizon = 10.0
dissipation = "local"
converge_tol = 0.05
converge_window = 0.5
"#;
    // Finite differences, and semi-Lagrangian steps (whose feet are rebuilt on resuming).
    let sl = text.replace("dissipation = \"local\"", "scheme = \"semi_lagrangian\"\ncfl = 2.0");
    for (text, stop) in [(text, 37), (sl.as_str(), 13)] {
        resumed_converges_as_whole(text, stop);
    }
}

fn resumed_converges_as_whole(text: &str, stop: u64) {
    let p = problem(text);
    let whole = solve(&p, &SolveOptions { threads: Some(2) }).unwrap();
    assert_eq!(whole.status, reachtab_tables::SolveStatus::Converged);
    let (at, _) = whole.converged.unwrap();

    let dir = std::env::temp_dir().join(format!("reachtab-resume-conv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ckpt = checkpoint::path_for(&dir.join("t.rtab"));
    let flag = AtomicBool::new(false);
    let mut observer = StopAfter { steps: stop, flag: &flag };
    let mut save = |s: &SolveState| checkpoint::write(&p, s, &ckpt).unwrap();
    let mut control =
        Control { observer: &mut observer, interrupt: Some(&flag), checkpoint: Some((3600.0, &mut save)), simd: None };
    let first = solve_with(&p, &SolveOptions { threads: Some(1) }, None, &mut control).unwrap();
    assert_eq!(first.status, reachtab_tables::SolveStatus::Interrupted);
    assert!(first.state.tau > first.state.window_start && first.state.tau < at, "stopped inside a window");
    let resumed = checkpoint::read(&p, &ckpt).unwrap();
    assert_eq!(resumed.window_value, first.state.window_value, "the window's start survives the checkpoint");
    let mut silent = Silent;
    let mut control = Control { observer: &mut silent, interrupt: None, checkpoint: None, simd: None };
    let rest = solve_with(&p, &SolveOptions { threads: Some(2) }, Some(resumed), &mut control).unwrap();
    assert_eq!((rest.status, rest.converged), (whole.status, whole.converged));
    assert_eq!(rest.state.value, whole.state.value);
    std::fs::remove_dir_all(&dir).unwrap();
}
