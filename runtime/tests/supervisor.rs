//! The switching supervisor on synthetic air3D tables whose value is known in closed form:
//! where it enters and leaves avoidance (hysteresis), the evasive turn it commands, how it
//! treats states beyond the grid, and the clear errors for tables and thresholds it cannot use.

use reachtab_runtime::models::Air3d;
use reachtab_runtime::supervisor::{Air3dSupervisor, Mode, SupervisorError};
use reachtab_runtime::*;
use reachtab_tables::{AlignedBytes, TableBuilder};
use std::f64::consts::TAU;

const BETA: f64 = 0.05;
/// Toy-car game of Kogiso et al.: speeds 0.42 m/s, yaw rates 2.6 rad/s.
const PARAMS: [f64; 4] = [0.42, 0.42, 2.6, 2.6];

/// An air3D-shaped table on [-h, h]^2 x [0, 2π) with `V = |(x1, x2)| - β + c cos x3`.
fn table(h: f64, n: usize, c: f64, model: u32, control: Role, kind: TableKind) -> AlignedBytes {
    game_table(h, n, c, model, if model == 2 { &PARAMS } else { &[1.0, 1.5, 0.0] }, control, kind)
}

/// [`table`] for the model parameters `params`.
fn game_table(h: f64, n: usize, c: f64, model: u32, params: &[f64], control: Role, kind: TableKind) -> AlignedBytes {
    let nt = 36;
    let axes = [Axis::bounded(-h, h, n as u64), Axis::bounded(-h, h, n as u64), Axis::periodic(0.0, TAU, nt)];
    let dx = 2.0 * h / (n - 1) as f64;
    let mut values = Vec::with_capacity(n * n * nt as usize);
    for i in 0..n {
        for j in 0..n {
            for k in 0..nt {
                let (x1, x2, x3) = (-h + i as f64 * dx, -h + j as f64 * dx, k as f64 * TAU / nt as f64);
                values.push((x1.hypot(x2) - BETA + c * x3.cos()) as f32);
            }
        }
    }
    TableBuilder::new(kind, &axes)
        .model(model, params)
        .roles(control, Role::Minimize)
        .section_f32(SectionKind::Value, &[n as u64, n as u64, nt], &values)
        .build()
        .unwrap()
}

fn cone() -> AlignedBytes {
    table(0.6, 241, 0.0, 2, Role::Maximize, TableKind::ValueFunction)
}

#[test]
fn hysteresis_enters_at_alpha1_and_leaves_past_alpha2() {
    let bytes = cone();
    let t = Table::from_bytes(&bytes).unwrap();
    let mut sup = Air3dSupervisor::new(&t, 0.01, 0.08).unwrap();
    assert_eq!(sup.thresholds(), (0.01, 0.08));
    // The pursuer straight ahead; V = r - 0.05 up to interpolation error (< 1e-4 m on this
    // 5 mm grid away from r = 0). Radii step by 2.5 mm; the thresholds fall at r = 0.06 and
    // r = 0.13, 1.25 mm from the nearest radius visited.
    let mut modes = Vec::new();
    let path: Vec<f64> =
        (0..=100).map(|i| 0.30125 - 0.0025 * i as f64).chain((0..=100).map(|i| 0.05125 + 0.0025 * i as f64)).collect();
    for &r in &path {
        let d = sup.filter(&[r as f32, 0.0, 1.0], 0.7).unwrap();
        assert!((f64::from(d.value) - (r - BETA)).abs() < 1e-4, "V at r = {r}: {}", d.value);
        modes.push((r, d.mode, d.switched, d.control));
    }
    // Tracking on the way in until V <= 0.01, i.e. r <= 0.06.
    for &(r, mode, _, control) in &modes[..101] {
        let want = if r < 0.06 { Mode::Avoid } else { Mode::Track };
        assert_eq!(mode, want, "inbound r = {r}");
        if mode == Mode::Track {
            assert_eq!(control, 0.7, "the nominal command passes through");
        }
    }
    // Avoiding on the way out until V > 0.08, i.e. r > 0.13.
    for &(r, mode, _, _) in &modes[101..] {
        let want = if r > 0.13 { Mode::Track } else { Mode::Avoid };
        assert_eq!(mode, want, "outbound r = {r}");
    }
    assert_eq!(modes.iter().filter(|m| m.2).count(), 2, "one switch each way");
}

#[test]
fn without_hysteresis_the_mode_follows_the_single_level() {
    let bytes = cone();
    let t = Table::from_bytes(&bytes).unwrap();
    let mut sup = Air3dSupervisor::single_threshold(&t, 0.01).unwrap();
    assert_eq!(sup.thresholds(), (0.01, 0.01));
    let mut switches = 0;
    // Hovering around r = 0.06: +-2 mm.
    for i in 0..40 {
        let r = 0.06 + if i % 2 == 0 { 0.002 } else { -0.002 };
        let d = sup.filter(&[0.0, r, 0.5], 0.0).unwrap();
        assert_eq!(d.mode, if i % 2 == 0 { Mode::Track } else { Mode::Avoid });
        switches += usize::from(d.switched);
    }
    assert_eq!(switches, 39, "every tick after the first switches");
    // With hysteresis the same hovering switches once.
    let mut sup = Air3dSupervisor::new(&t, 0.01, 0.08).unwrap();
    let n = (0..40)
        .filter(|i| sup.filter(&[0.0, 0.06 + if i % 2 == 0 { 0.002 } else { -0.002 }, 0.5], 0.0).unwrap().switched)
        .count();
    assert_eq!(n, 1);
}

#[test]
fn the_evasive_turn_is_bang_bang_from_the_gradient() {
    // V = r - β + 0.02 cos x3: ∂V/∂x3 = -0.02 sin x3, and the evader's coefficient in
    // p · f is p1 x2 - p2 x1 - p3 = -p3 for a radial part (p ∥ x). The evader maximizes:
    // ue = 2.6 sign(0.02 sin x3).
    let bytes = table(0.6, 121, 0.02, 2, Role::Maximize, TableKind::ValueFunction);
    let t = Table::from_bytes(&bytes).unwrap();
    for (x3, want) in [(1.2f32, 2.6f32), (2.0, 2.6), (4.0, -2.6), (5.5, -2.6)] {
        let mut sup = Air3dSupervisor::new(&t, 0.04, 0.08).unwrap();
        let d = sup.filter(&[0.03, 0.04, x3], 0.1).unwrap(); // r = 0.05: V ~ 0.02 cos x3 <= 0.04
        assert_eq!(d.mode, Mode::Avoid, "x3 = {x3}");
        assert_eq!(d.control, want, "x3 = {x3}");
        let v = sup.update(&[0.03, 0.04, x3]).unwrap();
        assert_eq!(v.evasive, Some(want));
    }
}

#[test]
fn beyond_the_grid_is_far_and_a_nan_state_is_an_error() {
    let bytes = cone();
    let t = Table::from_bytes(&bytes).unwrap();
    let mut sup = Air3dSupervisor::new(&t, 0.01, 0.08).unwrap();
    let d = sup.filter(&[2.0, -3.0, 0.0], 0.3).unwrap();
    assert_eq!((d.mode, d.control, d.value), (Mode::Track, 0.3, f32::MAX));
    // Enter avoidance, then a pursuer beyond the grid ends it (V = f32::MAX > alpha2).
    assert_eq!(sup.filter(&[0.055, 0.0, 0.0], 0.3).unwrap().mode, Mode::Avoid);
    assert!(matches!(sup.filter(&[f32::NAN, 0.0, 0.0], 0.3), Err(QueryError::NonFiniteState { axis: 0 })));
    assert_eq!(sup.mode(), Mode::Avoid, "an error leaves the mode as it was");
    assert!(matches!(sup.filter(&[0.1, 0.0, f32::INFINITY], 0.3), Err(QueryError::NonFiniteState { axis: 2 })));
    // A NaN nominal command never passes through as the command to apply.
    for bad in [f32::NAN, f32::NEG_INFINITY] {
        let e = sup.filter(&[0.055, 0.0, 0.0], bad);
        assert_eq!(e, Err(QueryError::NonFiniteInput { what: "nominal command" }));
        assert_eq!(
            sup.clone().filter(&[2.0, -3.0, 0.0], bad),
            Err(QueryError::NonFiniteInput { what: "nominal command" })
        );
    }
    assert_eq!(sup.filter(&[0.0, 0.9, 0.0], 0.3).unwrap().mode, Mode::Track);
    sup.reset();
    assert_eq!(sup.mode(), Mode::Track);
}

#[test]
fn tables_and_thresholds_it_cannot_use_are_refused_clearly() {
    let good = cone();
    let t = Table::from_bytes(&good).unwrap();
    for (a1, a2) in [(0.08, 0.01), (0.05, 0.05), (0.0, 0.08), (-0.01, 0.08), (f32::NAN, 0.08), (0.01, f32::INFINITY)] {
        let e = Air3dSupervisor::new(&t, a1, a2).unwrap_err();
        assert!(matches!(e, SupervisorError::Thresholds { .. }), "{a1} {a2}: {e:?}");
        assert!(e.to_string().contains("0 < alpha1 < alpha2"), "{e}");
    }
    assert!(matches!(Air3dSupervisor::single_threshold(&t, 0.0), Err(SupervisorError::Thresholds { .. })));

    let capture = table(0.6, 31, 0.0, 2, Role::Maximize, TableKind::CaptureSet);
    let e = Air3dSupervisor::new(&Table::from_bytes(&capture).unwrap(), 0.01, 0.08).unwrap_err();
    assert!(matches!(e, SupervisorError::View(ViewError::WrongKind { .. })), "{e:?}");

    let dubins = table(0.6, 31, 0.0, 5, Role::Maximize, TableKind::ValueFunction);
    let e = Air3dSupervisor::new(&Table::from_bytes(&dubins).unwrap(), 0.01, 0.08).unwrap_err();
    assert_eq!(e, SupervisorError::NotAir3d { model: 5 });
    assert!(e.to_string().contains("not air3d"), "{e}");

    let reach = table(0.6, 31, 0.0, 2, Role::Minimize, TableKind::ValueFunction);
    let e = Air3dSupervisor::new(&Table::from_bytes(&reach).unwrap(), 0.01, 0.08).unwrap_err();
    assert!(matches!(e, SupervisorError::Roles { control: Role::Minimize }), "{e:?}");

    // On [-0.1, 0.1]^2 the edge has V >= 0.05 only: the set S(0.08) reaches the edge.
    let small = table(0.1, 21, 0.0, 2, Role::Maximize, TableKind::ValueFunction);
    let e = Air3dSupervisor::new(&Table::from_bytes(&small).unwrap(), 0.01, 0.08).unwrap_err();
    match e {
        SupervisorError::DomainTooSmall { boundary_min, leave } => {
            assert!((boundary_min - 0.05).abs() < 1e-6 && leave == 0.08, "{e:?}")
        }
        other => panic!("{other:?}"),
    }
    assert!(Air3dSupervisor::new(&Table::from_bytes(&small).unwrap(), 0.01, 0.04).is_ok());

    let two_d = TableBuilder::new(TableKind::ValueFunction, &[Axis::bounded(0.0, 1.0, 3), Axis::bounded(0.0, 1.0, 3)])
        .section_f32(SectionKind::Value, &[3, 3], &[1.0; 9])
        .build()
        .unwrap();
    let e = Air3dSupervisor::new(&Table::from_bytes(&two_d).unwrap(), 0.01, 0.08).unwrap_err();
    assert!(matches!(e, SupervisorError::View(ViewError::Dimension { table: 2, view: 3 })), "{e:?}");
}

#[test]
fn the_lookahead_enters_before_a_head_on_pursuer_crosses_alpha1_and_goes_straight_in_a_tail_chase() {
    let bytes = cone();
    let t = Table::from_bytes(&bytes).unwrap();
    // Head-on at r = 0.07 (V = 0.02 > α1): closing at 0.84 m/s, one 80 ms period brings the
    // pursuer to r ≈ 0.003, V < 0. The sample-only rule keeps tracking; the look-ahead enters.
    let head_on = [0.07f32, 0.0, std::f32::consts::PI];
    let mut paper = Air3dSupervisor::new(&t, 0.01, 0.08).unwrap();
    assert_eq!(paper.filter(&head_on, 0.0).unwrap().mode, Mode::Track);
    let mut ahead = Air3dSupervisor::new(&t, 0.01, 0.08).unwrap().with_lookahead(0.08);
    assert_eq!(ahead.lookahead(), 0.08);
    assert_eq!(ahead.filter(&head_on, 0.0).unwrap().mode, Mode::Avoid);
    // Far away no prediction can reach α1: tracking, the nominal command passes through.
    let mut far = Air3dSupervisor::new(&t, 0.01, 0.08).unwrap().with_lookahead(0.08);
    let d = far.filter(&[0.4, 0.1, std::f32::consts::PI], 0.25).unwrap();
    assert_eq!((d.mode, d.control), (Mode::Track, 0.25));

    // Tail chase: the pursuer 6 cm right behind, same heading and speed (V = 0.01 <= α1). The
    // radial table gives no bang-bang preference (coefficient 0); of straight and the two
    // hard turns, holding straight keeps the distance and is chosen.
    let mut chase = Air3dSupervisor::new(&t, 0.01, 0.08).unwrap().with_lookahead(0.08);
    let v = chase.update(&[-0.06, 0.0, 0.0]).unwrap();
    assert_eq!((v.mode, v.evasive), (Mode::Avoid, Some(0.0)));
    // The paper's bang-bang rule turns hard here: the interpolant's one-sided gradient on the
    // symmetry line is not exactly radial (∂V/∂x2 = 0.04), so the switching coefficient is
    // not zero; held for 80 ms, such turns zig-zag.
    let mut plain = Air3dSupervisor::new(&t, 0.01, 0.08).unwrap();
    let u = plain.update(&[-0.06, 0.0, 0.0]).unwrap().evasive.unwrap();
    assert_eq!(u.abs(), 2.6, "{u}");
    // A period that is not positive and finite turns the look-ahead off.
    assert_eq!(Air3dSupervisor::new(&t, 0.01, 0.08).unwrap().with_lookahead(f32::NAN).lookahead(), 0.0);
    assert_eq!(Air3dSupervisor::new(&t, 0.01, 0.08).unwrap().with_lookahead(-1.0).lookahead(), 0.0);
}

/// The relative state one period on with both turn rates held, by RK4 on the air3D dynamics
/// (400 steps): the independent check of the supervisor's closed-form arcs.
fn integrated(game: &Air3d<f32>, x: [f32; 3], ue: f64, up: f64, period: f64) -> [f32; 3] {
    let m = Air3d {
        evader_speed: f64::from(game.evader_speed),
        pursuer_speed: f64::from(game.pursuer_speed),
        evader_turn_rate: f64::from(game.evader_turn_rate),
        pursuer_turn_rate: f64::from(game.pursuer_turn_rate),
    };
    let f = |s: &[f64; 3]| models::dynamics(&m, s, &[ue], &[up]);
    let h = period / 400.0;
    let mut s = x.map(f64::from);
    for _ in 0..400 {
        let k1 = f(&s);
        let k2 = f(&core::array::from_fn(|i| s[i] + 0.5 * h * k1[i]));
        let k3 = f(&core::array::from_fn(|i| s[i] + 0.5 * h * k2[i]));
        let k4 = f(&core::array::from_fn(|i| s[i] + h * k3[i]));
        s = core::array::from_fn(|i| s[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    s.map(|v| v as f32)
}

#[test]
fn the_lookahead_predicts_what_integrating_the_game_gives() {
    // V = r - β + 0.02 cos x3: the heading matters, so the pursuer's arcs must end at the
    // right heading as well as the right place. On each random state, the worst V one period
    // on (three held pursuer turns, by RK4) decides the look-ahead's mode, and in avoidance
    // the best held turn of (bang-bang, straight, opposite); states whose deciding margin is
    // under 2e-4 m (rounding of the arcs in f32) are skipped.
    // The toy cars, and a pursuer that can barely turn (its arcs are then straight lines: the
    // closed form divides by the turn rate).
    for (game, states) in [(PARAMS, 2000), ([0.42, 0.42, 2.6, 1e-6], 600)] {
        lookahead_against_rk4(&game_table(0.6, 121, 0.02, 2, &game, Role::Maximize, TableKind::ValueFunction), states);
    }
}

fn lookahead_against_rk4(bytes: &AlignedBytes, states: usize) {
    let t = Table::from_bytes(bytes).unwrap();
    let view = ValueTable::<3>::new(&t).unwrap().with_policy(DomainPolicy::Reject);
    let (enter, leave, period) = (0.01f32, 0.08f32, 0.08f32);
    let game = *Air3dSupervisor::new(&t, enter, leave).unwrap().game();
    let (we, wp) = (game.evader_turn_rate, game.pursuer_turn_rate);
    let worst = |x: [f32; 3], ue: f32| {
        [-wp, 0.0, wp]
            .into_iter()
            .filter_map(|up| view.value(&integrated(&game, x, f64::from(ue), f64::from(up), f64::from(period))).ok())
            .fold(f32::MAX, f32::min)
    };
    let mut seed = 0x2545_F491_4F6C_DD1Du64;
    let mut uniform = |lo: f32, hi: f32| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        lo + (hi - lo) * ((seed >> 40) as f32 / (1u32 << 24) as f32)
    };
    let (mut predicted, mut entered, mut turns) = (0, 0, 0);
    let mut sup = Air3dSupervisor::new(&t, enter, leave).unwrap().with_lookahead(period);
    let mut plain = Air3dSupervisor::new(&t, enter, leave).unwrap();
    let mut blind = Air3dSupervisor::new(&t, enter, leave).unwrap().with_lookahead(period);
    for _ in 0..states {
        let (r, bearing) = (uniform(0.02, 0.3), uniform(-std::f32::consts::PI, std::f32::consts::PI));
        let x = [r * bearing.cos(), r * bearing.sin(), uniform(0.0, std::f32::consts::TAU)];
        let nominal = uniform(-we, we);
        let value = view.value(&x).unwrap();
        sup.reset();
        let d = sup.filter(&x, nominal).unwrap();
        if value > enter {
            let w = worst(x, nominal);
            if value > enter + 2.0 * (game.evader_speed + game.pursuer_speed) * period {
                // The cut-off: so far from the set that no prediction reaches the threshold.
                assert!(w > enter, "x={x:?}: beyond the cut-off, yet V one period on is {w}");
            }
            if (w - enter).abs() > 2e-4 {
                let want = if w <= enter { Mode::Avoid } else { Mode::Track };
                assert_eq!(d.mode, want, "x={x:?} u={nominal}: worst V one period on {w}, enter {enter}");
                predicted += 1;
                entered += usize::from(want == Mode::Avoid);
            }
            // Without a nominal command, the look-ahead assumes the worse of the two hard turns.
            let w = worst(x, we).min(worst(x, -we));
            if (w - enter).abs() > 2e-4 {
                blind.reset();
                let want = if w <= enter { Mode::Avoid } else { Mode::Track };
                assert_eq!(blind.update(&x).unwrap().mode, want, "x={x:?}: worse hard turn gives V {w}");
            }
        }
        if d.mode == Mode::Avoid {
            plain.reset();
            let bang = plain.update(&x).unwrap().evasive;
            if let Some(bang) = bang.filter(|_| value <= enter) {
                let order = if bang == 0.0 { [0.0, we, -we] } else { [bang, 0.0, -bang] };
                let mut scored: Vec<(f32, f32)> = order.iter().map(|&u| (u, worst(x, u))).collect();
                let best = scored.iter().fold(scored[0], |b, &c| if c.1 > b.1 { c } else { b });
                scored.sort_by(|a, b| b.1.total_cmp(&a.1));
                if scored[0].1 - scored[1].1 > 2e-4 {
                    assert_eq!(d.control, best.0, "x={x:?}: turns scored {scored:?}");
                    turns += 1;
                }
            }
        }
    }
    assert!(
        predicted > states / 2 && entered > states / 40 && turns > states / 40,
        "{states} states: {predicted} predicted, {entered} entered, {turns} turns"
    );
}

/// A toy-car table on a 41 x 41 x 12 grid over [-1, 1]^2 x [0, 2π) (nodes 0.05 m apart),
/// its value given per node by the position indices `(a, b)` counted from the centre.
fn node_table(value: impl Fn(i64, i64) -> f32) -> AlignedBytes {
    let n = 41u64;
    let axes = [Axis::bounded(-1.0, 1.0, n), Axis::bounded(-1.0, 1.0, n), Axis::periodic(0.0, TAU, 12)];
    let values: Vec<f32> = (0..n * n * 12).map(|i| value((i / 12 / n) as i64 - 20, (i / 12 % n) as i64 - 20)).collect();
    TableBuilder::new(TableKind::ValueFunction, &axes)
        .model(2, &PARAMS)
        .roles(Role::Maximize, Role::Minimize)
        .section_f32(SectionKind::Value, &[n, n, 12], &values)
        .build()
        .unwrap()
}

#[test]
fn equal_predictions_keep_the_documented_order() {
    // V = 0 over the middle of the grid (a plateau), 1 near its edges: in avoidance every held
    // turn predicts V = 0 and the gradient is zero, so the order (straight, left, right)
    // decides: straight.
    let plateau = |a: i64, b: i64| if a.abs().max(b.abs()) < 16 { 0.0 } else { 1.0 };
    let bytes = node_table(plateau);
    let t = Table::from_bytes(&bytes).unwrap();
    let mut sup = Air3dSupervisor::new(&t, 0.01, 0.08).unwrap().with_lookahead(0.08);
    let v = sup.update(&[0.1, 0.05, 1.0]).unwrap();
    assert_eq!((v.mode, v.evasive), (Mode::Avoid, Some(0.0)));
    // Leaving needs V > α2: at V = α2 exactly (a node whose neighbours are all α2), the
    // supervisor stays in avoidance; just above it, it leaves.
    let ringed = |level: f32| {
        node_table(move |a, b| if (8..16).contains(&a.abs().max(b.abs())) { level } else { plateau(a, b) })
    };
    let at = |x: &[f32; 3], bytes: &AlignedBytes| {
        let t = Table::from_bytes(bytes).unwrap();
        let mut sup = Air3dSupervisor::new(&t, 0.01, 0.08).unwrap();
        assert_eq!(sup.update(&[0.0, 0.0, 0.0]).unwrap().mode, Mode::Avoid);
        sup.update(x).unwrap()
    };
    // Node (a, b) = (12, 0) lies at x = 12 * 0.05 = 0.6, y = 0; heading at a node too.
    let node = [0.6f32, 0.0, 0.0];
    let v = at(&node, &ringed(0.08));
    assert_eq!((v.value, v.mode), (0.08, Mode::Avoid));
    assert_eq!(at(&node, &ringed(0.080_001)).mode, Mode::Track);
}

#[test]
fn with_no_bang_bang_preference_a_strictly_better_hard_turn_is_taken() {
    // V = max(0, |x2| - 0.1) + 5 max(0, |x1| - 0.7): flat (zero gradient, so the bang-bang
    // coefficient is 0) in the band |x2| < 0.1 where the pursuer sits at x2 = 0.09. Turning one
    // way rotates it out of the band (V > 0 one period on), straight and the other way keep it
    // in (V = 0): the look-ahead must try the hard turns, not only going straight.
    // From the node indices, so that the band is exactly flat.
    let bytes = node_table(|a, b| (0.05 * ((b.abs() - 2).max(0) as f64 + 5.0 * (a.abs() - 14).max(0) as f64)) as f32);
    let t = Table::from_bytes(&bytes).unwrap();
    let view = ValueTable::<3>::new(&t).unwrap().with_policy(DomainPolicy::Reject);
    let x = [0.5f32, 0.09, 0.0];
    let mut sup = Air3dSupervisor::new(&t, 0.01, 0.08).unwrap().with_lookahead(0.08);
    let game = *sup.game();
    let v = sup.update(&x).unwrap();
    assert_eq!(v.mode, Mode::Avoid);
    let s = view.value_and_gradient(&x).unwrap();
    assert_eq!(s.gradient, [0.0; 3], "the pursuer sits on the flat band");
    let worst = |ue: f32| {
        [-game.pursuer_turn_rate, 0.0, game.pursuer_turn_rate]
            .into_iter()
            .map(|up| view.value(&integrated(&game, x, f64::from(ue), f64::from(up), 0.08)).unwrap())
            .fold(f32::MAX, f32::min)
    };
    let we = game.evader_turn_rate;
    let (left, straight, right) = (worst(we), worst(0.0), worst(-we));
    let best = if left > right { we } else { -we };
    assert!(left.max(right) > straight.max(left.min(right)) + 0.01, "{left} {straight} {right}");
    assert_eq!(v.evasive, Some(best), "predicted V: left {left}, straight {straight}, right {right}");
}
