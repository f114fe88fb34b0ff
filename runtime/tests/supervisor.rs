//! The switching supervisor on synthetic air3D tables whose value is known in closed form:
//! where it enters and leaves avoidance (hysteresis), the evasive turn it commands, how it
//! treats states beyond the grid, and the clear errors for tables and thresholds it cannot use.

use reachtab_runtime::supervisor::{Mode, Supervisor, SupervisorError};
use reachtab_runtime::*;
use reachtab_tables::{AlignedBytes, TableBuilder};
use std::f64::consts::TAU;

const BETA: f64 = 0.05;
/// Toy-car game of Kogiso et al.: speeds 0.42 m/s, yaw rates 2.6 rad/s.
const PARAMS: [f64; 4] = [0.42, 0.42, 2.6, 2.6];

/// An air3D-shaped table on [-h, h]^2 x [0, 2π) with `V = |(x1, x2)| - β + c cos x3`.
fn table(h: f64, n: usize, c: f64, model: u32, control: Role, kind: TableKind) -> AlignedBytes {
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
        .model(model, if model == 2 { &PARAMS } else { &[1.0, 1.5, 0.0] })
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
    let mut sup = Supervisor::new(&t, 0.01, 0.08).unwrap();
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
    let mut sup = Supervisor::single_threshold(&t, 0.01).unwrap();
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
    let mut sup = Supervisor::new(&t, 0.01, 0.08).unwrap();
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
        let mut sup = Supervisor::new(&t, 0.04, 0.08).unwrap();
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
    let mut sup = Supervisor::new(&t, 0.01, 0.08).unwrap();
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
        let e = Supervisor::new(&t, a1, a2).unwrap_err();
        assert!(matches!(e, SupervisorError::Thresholds { .. }), "{a1} {a2}: {e:?}");
        assert!(e.to_string().contains("0 < alpha1 < alpha2"), "{e}");
    }
    assert!(matches!(Supervisor::single_threshold(&t, 0.0), Err(SupervisorError::Thresholds { .. })));

    let capture = table(0.6, 31, 0.0, 2, Role::Maximize, TableKind::CaptureSet);
    let e = Supervisor::new(&Table::from_bytes(&capture).unwrap(), 0.01, 0.08).unwrap_err();
    assert!(matches!(e, SupervisorError::View(ViewError::WrongKind { .. })), "{e:?}");

    let dubins = table(0.6, 31, 0.0, 5, Role::Maximize, TableKind::ValueFunction);
    let e = Supervisor::new(&Table::from_bytes(&dubins).unwrap(), 0.01, 0.08).unwrap_err();
    assert_eq!(e, SupervisorError::NotAir3d { model: 5 });
    assert!(e.to_string().contains("not air3d"), "{e}");

    let reach = table(0.6, 31, 0.0, 2, Role::Minimize, TableKind::ValueFunction);
    let e = Supervisor::new(&Table::from_bytes(&reach).unwrap(), 0.01, 0.08).unwrap_err();
    assert!(matches!(e, SupervisorError::Roles { control: Role::Minimize }), "{e:?}");

    // On [-0.1, 0.1]^2 the edge has V >= 0.05 only: the set S(0.08) reaches the edge.
    let small = table(0.1, 21, 0.0, 2, Role::Maximize, TableKind::ValueFunction);
    let e = Supervisor::new(&Table::from_bytes(&small).unwrap(), 0.01, 0.08).unwrap_err();
    match e {
        SupervisorError::DomainTooSmall { boundary_min, leave } => {
            assert!((boundary_min - 0.05).abs() < 1e-6 && leave == 0.08, "{e:?}")
        }
        other => panic!("{other:?}"),
    }
    assert!(Supervisor::new(&Table::from_bytes(&small).unwrap(), 0.01, 0.04).is_ok());

    let two_d = TableBuilder::new(TableKind::ValueFunction, &[Axis::bounded(0.0, 1.0, 3), Axis::bounded(0.0, 1.0, 3)])
        .section_f32(SectionKind::Value, &[3, 3], &[1.0; 9])
        .build()
        .unwrap();
    let e = Supervisor::new(&Table::from_bytes(&two_d).unwrap(), 0.01, 0.08).unwrap_err();
    assert!(matches!(e, SupervisorError::View(ViewError::Dimension { table: 2, view: 3 })), "{e:?}");
}

#[test]
fn the_lookahead_enters_before_a_head_on_pursuer_crosses_alpha1_and_goes_straight_in_a_tail_chase() {
    let bytes = cone();
    let t = Table::from_bytes(&bytes).unwrap();
    // Head-on at r = 0.07 (V = 0.02 > α1): closing at 0.84 m/s, one 80 ms period brings the
    // pursuer to r ≈ 0.003, V < 0. The sample-only rule keeps tracking; the look-ahead enters.
    let head_on = [0.07f32, 0.0, std::f32::consts::PI];
    let mut paper = Supervisor::new(&t, 0.01, 0.08).unwrap();
    assert_eq!(paper.filter(&head_on, 0.0).unwrap().mode, Mode::Track);
    let mut ahead = Supervisor::new(&t, 0.01, 0.08).unwrap().with_lookahead(0.08);
    assert_eq!(ahead.lookahead(), 0.08);
    assert_eq!(ahead.filter(&head_on, 0.0).unwrap().mode, Mode::Avoid);
    // Far away no prediction can reach α1: tracking, the nominal command passes through.
    let mut far = Supervisor::new(&t, 0.01, 0.08).unwrap().with_lookahead(0.08);
    let d = far.filter(&[0.4, 0.1, std::f32::consts::PI], 0.25).unwrap();
    assert_eq!((d.mode, d.control), (Mode::Track, 0.25));

    // Tail chase: the pursuer 6 cm right behind, same heading and speed (V = 0.01 <= α1). The
    // radial table gives no bang-bang preference (coefficient 0); of straight and the two
    // hard turns, holding straight keeps the distance and is chosen.
    let mut chase = Supervisor::new(&t, 0.01, 0.08).unwrap().with_lookahead(0.08);
    let v = chase.update(&[-0.06, 0.0, 0.0]).unwrap();
    assert_eq!((v.mode, v.evasive), (Mode::Avoid, Some(0.0)));
    // The paper's bang-bang rule turns hard here: the interpolant's one-sided gradient on the
    // symmetry line is not exactly radial (∂V/∂x2 = 0.04), so the switching coefficient is
    // not zero; held for 80 ms, such turns zig-zag.
    let mut plain = Supervisor::new(&t, 0.01, 0.08).unwrap();
    let u = plain.update(&[-0.06, 0.0, 0.0]).unwrap().evasive.unwrap();
    assert_eq!(u.abs(), 2.6, "{u}");
    // A period that is not positive and finite turns the look-ahead off.
    assert_eq!(Supervisor::new(&t, 0.01, 0.08).unwrap().with_lookahead(f32::NAN).lookahead(), 0.0);
    assert_eq!(Supervisor::new(&t, 0.01, 0.08).unwrap().with_lookahead(-1.0).lookahead(), 0.0);
}
