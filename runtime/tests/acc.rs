//! The safe distance against an independent fine-step simulation, its monotonicity, the
//! table's conservative reading, and the emergency switch against adversarial leaders.

use proptest::prelude::*;
use reachtab_runtime::acc::switch::{
    Command, Observation, StepLimits, Switch, check_step, hold_jerk, hold_jerk_at, hold_jerk_path,
};
use reachtab_runtime::acc::{
    AccError, Case, Phase, Profile, SafeDistance, SafeDistanceParams, SafeDistanceTable, f32_up, simulate,
};
use reachtab_tables::{AlignedBytes, Axis, SectionKind, Table, TableBuilder, TableKind};
use std::collections::BTreeSet;

fn params(b_l: f64, b_h: f64, a: f64, rho: f64, margin: f64, profile: Profile) -> SafeDistanceParams {
    SafeDistanceParams {
        lead_min_accel: -b_l,
        host_min_accel: -b_h,
        host_max_accel: a,
        reaction_time: rho,
        margin,
        profile,
    }
}

/// The parameter sets the closed form is checked on: the paper's (both profiles), a host that
/// brakes harder than the leader (equal speeds before standstill), one that brakes more
/// weakly, and a reaction time with a margin.
fn cases() -> Vec<(&'static str, SafeDistanceParams)> {
    let mixed = Profile::Mixed { base: 2.5 };
    vec![
        ("paper mixed", params(10.0, 10.0, 0.0, 0.0, 0.0, mixed)),
        ("paper full", params(10.0, 10.0, 0.0, 0.0, 0.0, Profile::Full)),
        ("strong host mixed", params(8.0, 12.0, 0.0, 0.0, 0.0, mixed)),
        ("strong host full", params(8.0, 12.0, 0.0, 0.0, 0.0, Profile::Full)),
        ("much stronger host mixed", params(3.0, 12.0, 0.0, 0.0, 0.0, mixed)),
        ("weak host mixed", params(10.0, 6.0, 0.0, 0.0, 0.0, Profile::Mixed { base: 1.5 })),
        ("reaction and margin", params(10.0, 10.0, 2.0, 0.5, 2.0, Profile::Mixed { base: 4.0 })),
        ("reaction strong host", params(6.0, 9.0, 3.0, 0.3, 1.0, Profile::Full)),
    ]
}

/// Tolerance (m) between the closed form and the simulation at step 1 ms: the sampled
/// maximum misses at most `|Δa| h² / 8` (2.5e-6 m at 20 m/s²) and the midpoint rule's error
/// over 20 s stays below 1e-6 m; a wrong case is off by centimetres to metres.
const SIM_TOL: f64 = 1e-4;

#[test]
fn the_closed_form_matches_a_fine_step_simulation_in_every_case() {
    let speeds: Vec<f64> = (0..=40).map(|i| 1.5 * i as f64).collect();
    let mut seen = BTreeSet::new();
    for (name, p) in cases() {
        let sd = SafeDistance::new(p).unwrap();
        let mut worst_err = 0.0f64;
        for &vh in &speeds {
            for &vl in &speeds {
                let w = sd.worst(vh, vl).unwrap();
                let sim = simulate(&sd, vh, vl, 1e-3).unwrap();
                let err = w.d_safe - sim;
                assert!(
                    err.abs() <= SIM_TOL,
                    "{name}: v_host {vh}, v_lead {vl}: closed form {} ({}), simulation {sim}",
                    w.d_safe,
                    w.case.name()
                );
                worst_err = worst_err.max(err.abs());
                seen.insert(w.case.name());
            }
        }
        eprintln!("{name}: largest |closed form - simulation| {worst_err:.2e} m");
    }
    for case in [
        Case::Apart,
        Case::Standstill(Phase::Exponential),
        Case::Standstill(Phase::Full),
        Case::EqualSpeeds(Phase::Exponential),
        Case::EqualSpeeds(Phase::Full),
    ] {
        assert!(seen.contains(case.name()), "case {} never checked: {seen:?}", case.name());
    }
}

#[test]
fn both_speeds_at_standstill_and_known_values() {
    let full = SafeDistance::new(params(10.0, 10.0, 0.0, 0.0, 1.5, Profile::Full)).unwrap();
    // Both at rest: only the margin.
    assert_eq!(full.d_safe(0.0, 0.0).unwrap(), 1.5);
    // A leader at rest: the host's whole braking distance v²/(2 b_H).
    assert!((full.d_safe(20.0, 0.0).unwrap() - (1.5 + 20.0)).abs() < 1e-12);
    // Equal braking, full profile: v_h²/(2b) - v_l²/(2b) when the host is faster.
    assert!((full.d_safe(30.0, 10.0).unwrap() - (1.5 + (900.0 - 100.0) / 20.0)).abs() < 1e-12);
    // A host at rest or slower: the margin.
    assert_eq!(full.d_safe(0.0, 30.0).unwrap(), 1.5);
    assert_eq!(full.d_safe(10.0, 30.0).unwrap(), 1.5);
    // Stronger host brakes: closest at equal speeds, v_h - b_H t = v_l - b_L t.
    let strong = SafeDistance::new(params(8.0, 12.0, 0.0, 0.0, 0.0, Profile::Full)).unwrap();
    let t: f64 = (30.0 - 28.0) / 4.0;
    let d = (30.0 * t - 6.0 * t * t) - (28.0 * t - 4.0 * t * t);
    let w = strong.worst(30.0, 28.0).unwrap();
    assert!((w.d_safe - d).abs() < 1e-12 && (w.time - t).abs() < 1e-12, "{w:?}");
    assert_eq!(w.case, Case::EqualSpeeds(Phase::Full));
}

#[test]
fn bad_speeds_and_parameters_are_errors() {
    let sd = SafeDistance::new(params(10.0, 10.0, 0.0, 0.0, 0.0, Profile::Mixed { base: 2.5 })).unwrap();
    for (vh, vl) in [(f64::NAN, 1.0), (1.0, f64::INFINITY), (-1.0, 1.0), (1.0, -0.1), (2000.0, 1.0)] {
        assert_eq!(sd.d_safe(vh, vl), Err(AccError::Speed), "{vh} {vl}");
    }
    let bad = [
        params(0.0, 10.0, 0.0, 0.0, 0.0, Profile::Full),
        params(10.0, f64::NAN, 0.0, 0.0, 0.0, Profile::Full),
        params(10.0, 10.0, -1.0, 0.0, 0.0, Profile::Full),
        params(10.0, 10.0, 0.0, -0.1, 0.0, Profile::Full),
        params(10.0, 10.0, 0.0, 0.0, -1.0, Profile::Full),
        params(10.0, 10.0, 0.0, 0.0, 0.0, Profile::Mixed { base: 1.0 }),
        params(10.0, 10.0, 0.0, 0.0, 0.0, Profile::Mixed { base: f64::INFINITY }),
    ];
    for p in bad {
        assert!(matches!(SafeDistance::new(p), Err(AccError::Param { .. })), "{p:?}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// d_safe rises with the host's speed and falls with the leader's (the corner reading's
    /// premise), for every parameter set.
    #[test]
    fn d_safe_is_monotone(k in 0usize..8, vh in 0.0f64..60.0, vl in 0.0f64..60.0, dh in 0.0f64..5.0, dl in 0.0f64..5.0) {
        let (_, p) = cases()[k];
        let sd = SafeDistance::new(p).unwrap();
        let d = sd.d_safe(vh, vl).unwrap();
        prop_assert!(sd.d_safe(vh + dh, vl).unwrap() >= d - 1e-9);
        prop_assert!(sd.d_safe(vh, vl + dl).unwrap() <= d + 1e-9);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(5000))]

    /// The step motion exists for every finite state and jerk within the limits, never
    /// reverses, and ends where the position at the step's end says.
    #[test]
    fn holding_a_jerk_is_total(v0 in prop_oneof![Just(0.0), 0.0f64..60.0], a0 in -10.0f64..10.0, j in prop_oneof![-50.0f64..50.0, -0.5f64..0.5]) {
        let (s, v, a) = hold_jerk(v0, a0, j, &LIMITS).unwrap();
        prop_assert!(s >= -1e-12 && v >= 0.0 && (-10.0..=10.0).contains(&a));
        prop_assert!((hold_jerk_at(v0, a0, j, &LIMITS, 0.1).unwrap() - s).abs() < 1e-12);
    }
}

/// A safe-distance table of `p` with `n x n` nodes on `[0, 60]` m/s, as `solve` writes one.
fn table_bytes(p: &SafeDistanceParams, n: u64) -> AlignedBytes {
    let sd = SafeDistance::new(*p).unwrap();
    let axes = [Axis::bounded(0.0, 60.0, n), Axis::bounded(0.0, 60.0, n)];
    let mut values = Vec::new();
    for i in 0..n {
        for j in 0..n {
            values.push(f32_up(sd.d_safe(axes[0].node(i), axes[1].node(j)).unwrap()));
        }
    }
    TableBuilder::new(TableKind::SafeDistance, &axes)
        .model(0, &SafeDistanceTable::to_params(p))
        .section_f32(SectionKind::Value, &[n, n], &values)
        .build()
        .unwrap()
}

#[test]
fn the_corner_reading_is_never_below_the_closed_form() {
    for (name, p) in cases() {
        let bytes = table_bytes(&p, 61);
        let table = Table::from_bytes(&bytes).unwrap();
        let t = SafeDistanceTable::from_table(&table).unwrap();
        assert_eq!(t.check(), Ok(()));
        let sd = t.model();
        let mut rng = 0x1234_5678_9abc_def0u64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut slack = 0.0f64;
        for k in 0..20_000 {
            // Random speeds, and every tenth exactly on a node or just beside one.
            let (mut vh, mut vl) = (60.0 * next(), 60.0 * next());
            if k % 10 == 0 {
                vh = (vh.round()).min(60.0);
                vl = vl.round();
                if k % 20 == 0 {
                    vh = vh.next_up().min(60.0);
                    vl = vl.next_down().max(0.0);
                }
            }
            let up = f64::from(t.upper(vh, vl).unwrap());
            let exact = sd.d_safe(vh, vl).unwrap();
            assert!(up >= exact, "{name}: ({vh}, {vl}): table {up} < exact {exact}");
            slack = slack.max(up - exact);
        }
        eprintln!("{name}: 61 x 61 nodes, largest excess of the corner reading {slack:.3} m");
    }
}

#[test]
fn the_table_refuses_what_it_cannot_bound() {
    let p = cases()[0].1;
    let bytes = table_bytes(&p, 61);
    let table = Table::from_bytes(&bytes).unwrap();
    let t = SafeDistanceTable::from_table(&table).unwrap();
    assert_eq!(t.upper(60.5, 10.0), Err(AccError::OutOfDomain));
    assert_eq!(t.upper(f64::NAN, 10.0), Err(AccError::Speed));
    assert_eq!(t.upper(10.0, -1.0), Err(AccError::Speed));
    // A leader faster than the table reads the last node: conservative.
    assert_eq!(t.upper(30.0, 70.0).unwrap(), t.upper(30.0, 60.0).unwrap());
    // A table whose values are too small is caught by `check`.
    let sd = SafeDistance::new(p).unwrap();
    let axes = [Axis::bounded(0.0, 60.0, 5), Axis::bounded(0.0, 60.0, 5)];
    let mut values: Vec<f32> =
        (0..25).map(|k| f32_up(sd.d_safe(15.0 * (k / 5) as f64, 15.0 * (k % 5) as f64).unwrap())).collect();
    values[21] -= 0.01;
    let shifted = TableBuilder::new(TableKind::SafeDistance, &axes)
        .model(0, &SafeDistanceTable::to_params(&p))
        .section_f32(SectionKind::Value, &[5, 5], &values)
        .build()
        .unwrap();
    let table = Table::from_bytes(&shifted).unwrap();
    assert_eq!(SafeDistanceTable::from_table(&table).unwrap().check(), Err((4, 1)));
    // Another kind of table, or a wrong shape, is refused.
    let other = TableBuilder::new(TableKind::ValueFunction, &axes)
        .section_f32(SectionKind::Value, &[5, 5], &values)
        .build()
        .unwrap();
    assert!(SafeDistanceTable::from_table(&Table::from_bytes(&other).unwrap()).is_err());
}

const LIMITS: StepLimits = StepLimits { a_min: -10.0, a_max: 10.0, dt: 0.1 };

#[test]
fn holding_a_jerk_matches_fine_integration() {
    // Ramps into saturation, to standstill and out of it again.
    for (v0, a0, j) in [
        (10.0, 0.0, 2.0),
        (0.3, -5.0, 40.0),
        (0.05, -1.0, -2.0),
        (20.0, 9.9, 5.0),
        (0.0, 0.0, 2.0),
        // At rest with a slight brake that the jerk releases within the step (IDM met it).
        (0.0, -0.005768320446215336, 0.17609393473435375),
        (0.0, -1.0, 50.0),
    ] {
        let (s, v, a) = hold_jerk(v0, a0, j, &LIMITS).unwrap();
        let (mut fs, mut fv, mut fa) = (0.0, v0, a0);
        let h = 1e-6;
        for _ in 0..100_000 {
            let acc = if fv <= 0.0 && fa <= 0.0 { 0.0 } else { fa };
            fs += fv * h + 0.5 * acc * h * h;
            fv = (fv + acc * h).max(0.0);
            fa = (fa + j * h).clamp(-10.0, 10.0);
        }
        assert!(
            (s - fs).abs() < 1e-6 && (v - fv).abs() < 1e-5 && (a - fa).abs() < 1e-6,
            "{v0} {a0} {j}: {s} {v} {a} vs {fs} {fv} {fa}"
        );
        let mid = hold_jerk_at(v0, a0, j, &LIMITS, 0.1).unwrap();
        assert!((mid - s).abs() < 1e-12);
        // The sampled path gives each instant's position, the last the step's displacement.
        let mut path = [0.0; 11];
        hold_jerk_path(v0, a0, j, &LIMITS, &mut path).unwrap();
        for (i, p) in path.iter().enumerate() {
            assert_eq!(*p, hold_jerk_at(v0, a0, j, &LIMITS, 0.1 * i as f64 / 10.0).unwrap());
        }
        assert_eq!(path[10], s);
    }
}

/// One closed-loop run: a host behind an adversarial leader, an aggressive nominal input
/// (closing at full jerk, or random), the switch deciding. Returns the smallest gap seen at
/// 20 instants of every step and whether the switch ever engaged.
fn adversarial_run<S: reachtab_runtime::acc::switch::SafeDistanceSource>(src: &S, seed: u64) -> (f64, bool) {
    let sd = *src.model();
    let b_l = -sd.params().lead_min_accel;
    let mut rng = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut switch = Switch::new(LIMITS).unwrap();
    let (mut v_l, mut s_l) = (30.0 * next(), 0.0);
    let (mut v_h, mut a_h) = (30.0 * next(), 4.0 * next() - 2.0);
    let mut s_h = -(sd.d_safe(v_h, v_l).unwrap() + 5.0 * next());
    let mut engaged_at = (0.0, 0.0); // host position and speed when the emergency engaged
    let mut min_gap = f64::INFINITY;
    let mut ever = false;
    let aggressive = next() < 0.5;
    for _ in 0..400 {
        // The leader this step: constant acceleration, then from a random instant (or the
        // worst one, the start) full braking; sometimes accelerating; never reversing.
        let brake_at = match (next() * 4.0) as u32 {
            0 => 0.0,
            1 => LIMITS.dt * next(),
            _ => f64::INFINITY,
        };
        let a_free = 3.0 * next() - 1.5;
        let lead = |t: f64| -> (f64, f64) {
            // (displacement, speed) after t within the step.
            let free = |t: f64| {
                let t_stop = if a_free < 0.0 { v_l / -a_free } else { f64::INFINITY };
                let t = t.min(t_stop);
                (v_l * t + 0.5 * a_free * t * t, (v_l + a_free * t).max(0.0))
            };
            if t <= brake_at {
                return free(t);
            }
            let (s0, v0) = free(brake_at);
            let u = (t - brake_at).min(v0 / b_l);
            (s0 + v0 * u - 0.5 * b_l * u * u, (v0 - b_l * u).max(0.0))
        };
        let nominal = if aggressive { 2.0 } else { 4.0 * next() - 2.0 };
        let obs = Observation { gap: s_l - s_h, v_host: v_h, a_host: a_h, v_lead: v_l };
        let (cmd, _) = switch.decide(src, &obs, nominal);
        if let Command::Emergency { since } = cmd {
            ever = true;
            if since == 0.0 {
                engaged_at = (s_h, v_h);
            }
        }
        let host = |t: f64| -> (f64, f64, f64) {
            match cmd {
                Command::Nominal(j) => {
                    let (s, v, a) = hold_jerk(v_h, a_h, j, &StepLimits { dt: t.max(1e-12), ..LIMITS }).unwrap();
                    (s_h + s, v, a)
                }
                Command::Emergency { since } => {
                    let m = sd.host_motion(engaged_at.1, since + t);
                    (engaged_at.0 + m.s, m.v, m.a)
                }
            }
        };
        for k in 1..=20 {
            let t = LIMITS.dt * k as f64 / 20.0;
            let gap = s_l + lead(t).0 - host(t).0;
            min_gap = min_gap.min(gap - sd.params().margin);
        }
        let (ds, vl) = lead(LIMITS.dt);
        let (sh, vh, ah) = host(LIMITS.dt);
        s_l += ds;
        v_l = vl;
        (s_h, v_h, a_h) = (sh, vh, ah);
    }
    (min_gap, ever)
}

#[test]
fn the_switch_keeps_the_gap_against_adversarial_leaders() {
    for (name, p) in [cases()[0], cases()[1], cases()[6]] {
        let sd = SafeDistance::new(p).unwrap();
        let bytes = table_bytes(&p, 121);
        let table = Table::from_bytes(&bytes).unwrap();
        let t = SafeDistanceTable::from_table(&table).unwrap();
        let (mut worst, mut engaged) = (f64::INFINITY, 0);
        for seed in 0..1500 {
            let (g, e) = adversarial_run(&sd, seed);
            let (gt, et) = adversarial_run(&t, seed);
            worst = worst.min(g).min(gt);
            engaged += usize::from(e) + usize::from(et);
            assert!(g >= -1e-9 && gt >= -1e-9, "{name} seed {seed}: gap below the margin by {} / {}", -g, -gt);
        }
        assert!(engaged > 1000, "{name}: the emergency engaged in only {engaged} runs");
        eprintln!("{name}: 3000 runs, closest approach {worst:.4} m above the margin, emergency in {engaged}");
    }
}

#[test]
fn the_step_check_is_exact_where_the_gap_dips_within_a_step() {
    // A host that brakes harder than the leader closes, then opens, within one step: the
    // sampled ends are fine but the minimum between them is not.
    let p = params(2.0, 10.0, 0.0, 0.0, 0.0, Profile::Full);
    let sd = SafeDistance::new(p).unwrap();
    let lim = StepLimits { a_min: -10.0, a_max: 10.0, dt: 1.0 };
    let obs = Observation { gap: 2.2, v_host: 12.0, a_host: -10.0, v_lead: 6.0 };
    let c = check_step(&sd, &obs, 0.0, &lim).unwrap();
    // Host 12 - 10 t, leader 6 - 2 t: equal at t = 0.75, where the gap is 2.2 - 2.25.
    assert!((c.min_gap - (2.2 - (6.0 * 0.75 - 4.0 * 0.75 * 0.75))).abs() < 1e-12, "{c:?}");
    assert!(!c.pass);
    assert!(c.end_gap > 0.0);
    // Non-finite inputs never pass.
    for o in [Observation { gap: f64::NAN, ..obs }, Observation { v_host: f64::INFINITY, ..obs }] {
        assert!(check_step(&sd, &o, 0.0, &lim).is_err());
    }
    assert!(check_step(&sd, &obs, f64::NAN, &lim).is_err());
    let mut switch = Switch::new(lim).unwrap();
    let (cmd, c) = switch.decide(&sd, &Observation { gap: f64::NAN, ..obs }, 0.0);
    assert!(matches!(cmd, Command::Emergency { since: 0.0 }) && c.is_err());
}

/// A step whose first piece ends at the host's stop with a rounding residue of speed (the
/// case the proptest found: `v0` 0.396 m/s, `a0` -3.90, jerk -44.2) still has a motion.
#[test]
fn holding_a_jerk_through_a_stop_lands_at_rest() {
    let (v0, a0, j) = (0.39625123048962907, -3.9031474632566105, -44.1507106387954);
    let (s, v, a) = hold_jerk(v0, a0, j, &LIMITS).unwrap();
    assert_eq!(v, 0.0);
    assert!((-10.0..=10.0).contains(&a));
    // Distance to the stop from the cubic: v0 t + a0 t²/2 + j t³/6 at the stop time.
    let t = (-a0 - (a0 * a0 - 2.0 * j * v0).sqrt()) / j;
    let exact = v0 * t + 0.5 * a0 * t * t + j * t * t * t / 6.0;
    assert!((s - exact).abs() < 1e-12, "{s} vs {exact}");
}
