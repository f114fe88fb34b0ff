//! The pursuit-evasion study of Kogiso et al. end to end on a table solved here from the
//! shipped spec (coarser: 81 x 81 x 48 nodes, 1.5 s, where the tube has long stopped
//! growing): no collision from outside S(α1) against the optimal pursuer, the look-ahead and
//! the hysteresis earning their place, the set capturing from inside, and the MPC's QP
//! against brute force.

use reachtab_precompute::{Problem, SolveOptions, solve, write_table};
use reachtab_runtime::TableFile;
use reachtab_runtime::supervisor::SupervisorError;
use reachtab_studies::pursuit_evasion::{
    Evader, MpcSettings, Oval, PERIOD, Pursuer, StartSet, StudyConfig, StudyError, TrackingMpc, run_study, trace_trial,
};
use std::sync::OnceLock;

/// The shipped spec at a test size (with another pursuer speed), solved and written.
fn solve_shipped(n: [usize; 3], pursuer_speed: f64, name: &str) -> std::path::PathBuf {
    let shipped = include_str!("../../specs/pursuit_evasion.toml");
    let (grid, horizon, vp) = ("n = [121, 121, 72]", "horizon = 4.0", "pursuer_speed = 0.42");
    assert!(
        shipped.contains(grid) && shipped.contains(horizon) && shipped.contains(vp),
        "specs/pursuit_evasion.toml changed"
    );
    let text = shipped
        .replace(grid, &format!("n = [{}, {}, {}]", n[0], n[1], n[2]))
        .replace(horizon, "horizon = 1.5")
        .replace(vp, &format!("pursuer_speed = {pursuer_speed}"))
        .lines()
        .filter(|l| !l.starts_with("converge_"))
        .collect::<Vec<_>>()
        .join("\n");
    let problem = Problem::from_str(&text, None).unwrap();
    let solution = solve(&problem, &SolveOptions::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("reachtab-pe-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    write_table(&problem, &solution, &path).unwrap();
    path
}

/// The shipped game (ve = vp) at 81 x 81 x 48, solved once per test binary.
fn table_path() -> &'static std::path::Path {
    static PATH: OnceLock<std::path::PathBuf> = OnceLock::new();
    PATH.get_or_init(|| solve_shipped([81, 81, 48], 0.42, "pe.rtab"))
}

fn study(cfg: &StudyConfig) -> reachtab_studies::pursuit_evasion::StudyReport {
    let file = TableFile::open(table_path()).unwrap();
    run_study(&file.table(), cfg).unwrap()
}

#[test]
fn no_collision_from_outside_s_alpha1_against_the_optimal_pursuer() {
    let cfg = StudyConfig { trials: 1000, seed: 11, ..StudyConfig::default() };
    let r = study(&cfg);
    assert_eq!(r.trials, 1000);
    assert_eq!(r.collisions, 0, "{r:?}");
    assert!(r.min_distance > 0.05, "{r:?}");
    assert!(r.avoid_fraction > 0.01, "the pursuer did force evasions: {r:?}");
    // The paper's rule, checked only at the 80 ms samples, lets V jump from above α1 into
    // the tube between two samples: collisions.
    let paper = study(&StudyConfig { lookahead: false, ..cfg });
    eprintln!("look-ahead: {r:?}\npaper's rule: {paper:?}");
    assert!(paper.collisions >= 20, "{paper:?}");
}

#[test]
fn a_slower_pursuer_never_collides_either_and_forces_less_evasion() {
    // vp = 0.3 < ve = 0.42: a smaller tube (the game the paper's assumption vp <= ve allows).
    let path = solve_shipped([61, 61, 36], 0.3, "pe_slow.rtab");
    let file = TableFile::open(&path).unwrap();
    let cfg = StudyConfig { trials: 1000, seed: 12, ..StudyConfig::default() };
    let slow = run_study(&file.table(), &cfg).unwrap();
    eprintln!("vp = 0.3: {slow:?}");
    assert_eq!(slow.collisions, 0, "{slow:?}");
    let equal = study(&cfg);
    assert!(slow.avoid_fraction < equal.avoid_fraction, "{slow:?} vs {equal:?}");
}

#[test]
fn hysteresis_switches_far_less_at_no_collision() {
    for pursuer in [Pursuer::Optimal, Pursuer::Random] {
        let base = StudyConfig { trials: 300, seed: 5, pursuer, ..StudyConfig::default() };
        let two = study(&base);
        // One threshold at α2: as safe, but the mode flips whenever V hovers near it.
        let one = study(&StudyConfig { alpha1: 0.08, alpha2: 0.08, hysteresis: false, ..base.clone() });
        eprintln!("{pursuer:?}: hysteresis {two:?}\n  one threshold {one:?}");
        assert_eq!((two.collisions, one.collisions), (0, 0), "{pursuer:?}: {two:?} {one:?}");
        assert!(
            two.switches_per_minute * 3.0 < one.switches_per_minute,
            "{pursuer:?}: {} vs {} switches per minute",
            two.switches_per_minute,
            one.switches_per_minute
        );
    }
}

#[test]
fn from_inside_the_tube_the_optimal_pursuer_captures() {
    // The evader plays the table's evasion at every tick; the set is not vacuous if the
    // optimal pursuer still catches it from most states with V <= 0 (outside G0).
    let cfg = StudyConfig {
        trials: 300,
        seed: 3,
        evader: Evader::AlwaysEvade,
        start: StartSet::InsideTube,
        start_distance: (0.05, 0.3),
        duration: 4.0,
        ..StudyConfig::default()
    };
    let r = study(&cfg);
    let captured = r.collisions as f64 / r.trials as f64;
    eprintln!("captured from inside the tube: {} of {}", r.collisions, r.trials);
    assert!(captured >= 0.9, "captured {captured} of starts inside the tube: {r:?}");
    // And from outside S(α1), the same evader is never caught.
    let outside = study(&StudyConfig { start: StartSet::OutsideEnter, start_distance: (0.15, 0.5), ..cfg });
    assert_eq!(outside.collisions, 0, "{outside:?}");
}

#[test]
fn bad_input_is_refused_clearly() {
    let file = TableFile::open(table_path()).unwrap();
    let table = file.table();
    let e = run_study(&table, &StudyConfig { alpha1: 0.08, alpha2: 0.01, ..StudyConfig::default() }).unwrap_err();
    assert!(matches!(e, StudyError::Air3dSupervisor(SupervisorError::Thresholds { .. })), "{e}");
    assert!(e.to_string().contains("alpha1"), "{e}");
    let e = run_study(&table, &StudyConfig { trials: 0, ..StudyConfig::default() }).unwrap_err();
    assert!(e.to_string().contains("trial"), "{e}");
    let e = run_study(&table, &StudyConfig { duration: f64::NAN, ..StudyConfig::default() }).unwrap_err();
    assert!(e.to_string().contains("duration"), "{e}");
    let e = run_study(
        &table,
        &StudyConfig { mpc: MpcSettings { horizon: 11, ..MpcSettings::default() }, ..StudyConfig::default() },
    )
    .unwrap_err();
    assert!(e.to_string().contains("horizon"), "{e}");

    // A table of another model (the double integrator, 2D): a view error, not a panic.
    let di = "name = \"di\"\n[grid]\nlo = [-1.0, -1.0]\nhi = [1.0, 1.0]\nn = [21, 21]\n[model]\ntype = \"double_integrator\"\nmax_accel = 1.0\nmax_disturbance = 0.0\n[game]\ncontrol = \"minimize\"\n[target]\ntype = \"ball\"\ncenter = [0.0, 0.0]\nradius = 0.2\n[solve]\nhorizon = 0.2\n";
    let p = Problem::from_str(di, None).unwrap();
    let sol = solve(&p, &SolveOptions::default()).unwrap();
    let path = table_path().with_file_name("di.rtab");
    write_table(&p, &sol, &path).unwrap();
    let f = TableFile::open(&path).unwrap();
    let e = run_study(&f.table(), &StudyConfig::default()).unwrap_err();
    assert!(matches!(e, StudyError::Air3dSupervisor(SupervisorError::View(_))), "{e}");
}

#[test]
fn traces_record_the_paths_and_the_avoidance() {
    let file = TableFile::open(table_path()).unwrap();
    let cfg = StudyConfig { trials: 20, seed: 11, ..StudyConfig::default() };
    let t = trace_trial(&file.table(), &cfg, 0).unwrap();
    let ticks = (cfg.duration / PERIOD).round() as usize;
    assert!(t.collided || t.evader.len() == ticks + 1, "{}", t.evader.len());
    assert_eq!(t.evader.len(), t.pursuer.len());
    assert_eq!(t.avoid.len() + 1, t.evader.len());
    // Consecutive positions are one period apart at 0.42 m/s: at most 0.0336 m.
    for w in t.evader.windows(2) {
        let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        assert!(d <= 0.42 * PERIOD + 1e-9 && d > 0.42 * PERIOD * 0.9, "{d}");
    }
}

#[test]
fn the_mpc_solves_its_qp_and_tracks_the_oval() {
    // The QP's first input against brute force over a fine grid of (u0, u1) for N = 2.
    let mpc = TrackingMpc::new(MpcSettings::default(), 0.42, 2.6, PERIOD).unwrap();
    let x = [0.3, -0.45, 0.4];
    let prev = ([0.28, -0.46, 0.35], 0.5);
    let refs = [[0.33, -0.43, 0.9], [0.36, -0.41, 1.1]];
    let u = mpc.control(x, prev, &refs).unwrap();
    let (s0, c0) = prev.0[2].sin_cos();
    let (v, ts) = (0.42, PERIOD);
    let predict = |x: [f64; 3], u: f64| -> [f64; 3] {
        // The same linearized Euler model, written out.
        [
            x[0] + ts * (v * c0 - v * s0 * (x[2] - prev.0[2])),
            x[1] + ts * (v * s0 + v * c0 * (x[2] - prev.0[2])),
            x[2] + ts * u,
        ]
    };
    let cost = |u0: f64, u1: f64| {
        let x1 = predict(x, u0);
        let x2 = predict(x1, u1);
        let q = [50.0, 50.0, 1.0];
        (0..3).map(|k| q[k] * ((x1[k] - refs[0][k]).powi(2) + (x2[k] - refs[1][k]).powi(2))).sum::<f64>()
    };
    let mut best = (0.0, 0.0, f64::INFINITY);
    let n = 1000;
    for i in 0..=n {
        for j in 0..=n / 10 {
            let (u0, u1) = (-2.6 + 5.2 * i as f64 / n as f64, -2.6 + 5.2 * j as f64 / (n / 10) as f64);
            let c = cost(u0, u1);
            if c < best.2 {
                best = (u0, u1, c);
            }
        }
    }
    assert!((u - best.0).abs() < 0.02, "QP {u} vs brute force {}", best.0);

    // Alone on the oval (no pursuer: the nominal loop), the car settles onto it.
    let oval = Oval::default();
    let mut car = [0.538, -0.462, oval.heading(oval.nearest([0.538, -0.462]).0)];
    let mut prev = (car, 0.0);
    let mut late = 0.0f64;
    for k in 0..150 {
        let refs = oval.references(car, 0.42, 2);
        let u = mpc.control(car, prev, &refs).unwrap();
        prev = (car, u);
        let h = car[2] + u * PERIOD;
        car = [car[0] + 0.42 / u * (h.sin() - car[2].sin()), car[1] - 0.42 / u * (h.cos() - car[2].cos()), h];
        if k >= 75 {
            late = late.max(oval.nearest([car[0], car[1]]).1);
        }
    }
    assert!(late < 0.01, "cross-track error after 6 s: {late} m");
}
