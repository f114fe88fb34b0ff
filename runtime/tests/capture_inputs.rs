//! `capture` for any input: the parameter checks of `Intersection::new` and
//! `CaptureTable::new`, and every public query fed NaN, ±inf, ±f64::MAX, subnormals and
//! ordinary values, on every model `new` accepts: no panic, and the answer on the unsafe side
//! wherever a coordinate is not finite.

use proptest::prelude::*;
use reachtab_runtime::capture::*;

/// Values that break arithmetic: not numbers, infinities, the largest and smallest
/// magnitudes, signed zeros.
const SPECIAL: [f64; 18] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MAX,
    f64::MIN,
    1e308,
    -1e308,
    1e300,
    -1e300,
    1e150,
    1e-150,
    1e-300,
    f64::MIN_POSITIVE,
    5e-324,
    -5e-324,
    0.0,
    -0.0,
    -1.0,
];

fn special() -> impl Strategy<Value = f64> {
    prop::sample::select(SPECIAL.to_vec())
}

/// A special value, any bit pattern, or an ordinary number.
fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![3 => special(), 1 => any::<f64>(), 2 => -1e4..1e4f64]
}

/// Ordinary parameters near the paper's (almost always accepted), in the order of
/// `CaptureTable::from_params`, scaled (positions, speeds, accelerations), then up to three
/// of them replaced by wild values.
fn raw_params() -> impl Strategy<Value = [f64; 14]> {
    let speeds = (0.001..1.0f64, 1.0..800.0f64, 500.0..3000.0f64);
    let inputs = (-1000.0..0.0f64, 0.0..1000.0f64);
    let modes = (-500.0..800.0f64, 0.0..300.0f64, -500.0..300.0f64, 0.0..300.0f64, 0.0..5.0f64);
    let bad = (-1000.0..500.0f64, 1.0..2000.0f64, -1000.0..500.0f64, 1.0..2000.0f64);
    let scale = prop_oneof![6 => Just(1.0), 1 => Just(1e-100), 1 => Just(1e100), 1 => Just(1e290)];
    let edits = prop::collection::vec((0..14usize, wild()), 0..4);
    (speeds, inputs, modes, bad, (scale.clone(), scale.clone(), scale), edits).prop_map(
        |((dt, vmin, vmax), (ul, uh), (ba, ga, bb, gb, d), (l1, w1, l2, w2), (sp, sv, sa), edits)| {
            let mut p = [
                dt,
                vmin * sv,
                vmax * sv,
                ul * sa,
                uh * sa,
                ba * sa,
                ga * sa,
                bb * sa,
                gb * sa,
                d,
                l1 * sp,
                (l1 + w1) * sp,
                l2 * sp,
                (l2 + w2) * sp,
            ];
            for (i, v) in edits {
                p[i] = v;
            }
            p
        },
    )
}

fn params_of(p: [f64; 14]) -> IntersectionParams {
    IntersectionParams::from_array(p)
}

/// A number in the model's terms (`lo + (hi - lo) t`), or a wild value.
#[derive(Clone, Copy, Debug)]
enum Coord {
    Frac(f64),
    Raw(f64),
}

fn coord(lo: f64, hi: f64) -> impl Strategy<Value = Coord> {
    prop_oneof![4 => (lo..hi).prop_map(Coord::Frac), 1 => wild().prop_map(Coord::Raw)]
}

fn at(c: Coord, lo: f64, hi: f64) -> f64 {
    match c {
        Coord::Frac(t) => lo + (hi - lo) * t,
        Coord::Raw(v) => v,
    }
}

#[derive(Clone, Debug)]
struct Case {
    params: [f64; 14],
    /// p1, v1, p2, v2: positions as fractions of the bad interval, speeds of [vmin, vmax].
    state: [Coord; 4],
    /// Fractions of [uL, uH].
    input: Coord,
    flight: Vec<Coord>,
    nominal: Coord,
    initial: Coord,
    delay: usize,
    predict: usize,
    /// The table's timing, delay, window and tolerance codes.
    table: [f64; 4],
    tolerance: f64,
    /// Vehicle 2's acceleration (fraction of its band) and the broken sample, if any.
    driver: (f64, Option<(usize, f64)>),
}

fn case() -> impl Strategy<Value = Case> {
    let state = [coord(-4.0, 2.0), coord(-0.1, 1.1), coord(-4.0, 2.0), coord(-0.1, 1.1)];
    let inputs = (coord(-0.2, 1.2), prop::collection::vec(coord(-0.2, 1.2), 0..12), coord(-0.5, 1.5), coord(-0.5, 1.5));
    let table = (
        prop_oneof![4 => prop::sample::select(vec![0.0, 1.0]), 1 => wild()],
        prop_oneof![4 => (0..=MAX_DELAY).prop_map(|d| d as f64), 1 => wild()],
        prop_oneof![4 => Just(20.0), 2 => (1..40usize).prop_map(|w| w as f64), 1 => wild()],
        prop_oneof![4 => Just(1e-6), 1 => wild()],
    )
        .prop_map(|(t, d, w, tol)| [t, d, w, tol]);
    let tolerance = prop_oneof![3 => Just(1e-6), 1 => wild()];
    let driver = (0.0..1.0f64, prop::option::weighted(0.3, (0..26usize, special())));
    (raw_params(), state, inputs, (0..=MAX_DELAY, 1..=MAX_PREDICT), table, tolerance, driver).prop_map(
        |(params, state, (input, flight, nominal, initial), (delay, predict), table, tolerance, driver)| Case {
            params,
            state,
            input,
            flight,
            nominal,
            initial,
            delay,
            predict,
            table,
            tolerance,
            driver,
        },
    )
}

fn check_model(m: &Intersection, c: &Case) {
    let p = m.params();
    assert_eq!(Intersection::new(p), Ok(*m), "params() gives back the model");
    let [[lo1, hi1], [lo2, hi2]] = m.bad();
    let (vmin, vmax, ul, uh) = (m.vmin(), m.vmax(), m.u_low(), m.u_high());
    let x =
        [at(c.state[0], lo1, hi1), at(c.state[1], vmin, vmax), at(c.state[2], lo2, hi2), at(c.state[3], vmin, vmax)];
    let finite = x.iter().all(|v| v.is_finite());
    let u = at(c.input, ul, uh);
    let flight: Vec<f64> = c.flight.iter().map(|&f| at(f, ul, uh)).collect();
    let flight_finite = flight.iter().all(|v| v.is_finite());

    // The bands: finite, ordered, {A, B} the hull.
    let [ab, a, b] = Estimate::ALL.map(|e| m.band(e));
    for band in [ab, a, b] {
        assert!(band[0].is_finite() && band[1].is_finite() && band[0] <= band[1], "{band:?}");
    }
    assert!(ab[0] <= a[0].min(b[0]) && ab[1] >= a[1].max(b[1]));

    // Membership: definitions hold, and a non-finite coordinate, input or input in flight is
    // inside.
    for e in Estimate::ALL {
        assert_eq!(m.in_pre(x, u, e), m.in_pre_after(x, &[], u, e, Timing::Sampled));
        assert_eq!(m.in_capture(x, e), m.in_capture_after(x, &[], e, Timing::Sampled));
        for timing in [Timing::Sampled, Timing::Swept] {
            let pre = m.in_pre_after(x, &flight, u, e, timing);
            let cap = m.in_capture_after(x, &flight, e, timing);
            assert_eq!(cap, m.in_pre_after(x, &flight, ul, e, timing) && m.in_pre_after(x, &flight, uh, e, timing));
            if !finite || !flight_finite {
                assert!(pre && cap, "{x:?} {flight:?}: a non-finite coordinate or input in flight is inside");
            }
            if !u.is_finite() {
                assert!(pre, "{u}: a non-finite held input is inside");
            }
        }
    }
    if !(x[0].is_finite() && x[2].is_finite()) {
        assert!(m.is_bad(x[0], x[2]), "{x:?}: a non-finite position is in the bad set");
    }

    // One step: for finite speed and input the speed stays in [vmin, vmax].
    for (v, acc) in [(x[1], u), (x[3], u), (x[1], a[0]), (x[3], ab[1])] {
        let (p1, v1) = m.step(x[0], v, acc);
        if v.is_finite() && acc.is_finite() {
            assert!(v1.is_finite() && (vmin..=vmax).contains(&v1), "step({v}, {acc}) speed {v1}");
            if x[0].is_finite() && x[0].abs() <= 0.25 * f64::MAX && (m.dt() * v).abs() <= 0.25 * f64::MAX {
                assert!(p1.is_finite(), "step from {} at {v}: {p1}", x[0]);
            }
        }
    }

    // The overrides, a few samples each.
    let nominal = at(c.nominal, ul, uh);
    let initial = at(c.initial, ul, uh);
    for rule in [Rule::Exact, Rule::Predict { steps: c.predict }] {
        for timing in [Timing::Sampled, Timing::Swept] {
            let made = Override::new(*m, timing, rule, c.delay, initial);
            assert_eq!(made.is_ok(), initial.is_finite(), "{initial}");
            let Ok(mut ov) = made else { continue };
            let mut y = x;
            for (k, e) in Estimate::ALL.into_iter().enumerate() {
                let y_finite = y.iter().all(|v| v.is_finite());
                if !y_finite {
                    assert!(ov.in_capture(y, e), "{y:?}");
                }
                let d = ov.decide(y, e, if k == 1 { u } else { nominal });
                for v in [d.applied, d.commanded] {
                    assert!(v.is_finite() && (ul..=uh).contains(&v), "{d:?}");
                }
                if !y_finite {
                    assert!(d.overridden && d.captured && d.commanded == ul, "{y:?}: {d:?}");
                }
                if !(if k == 1 { u } else { nominal }).is_finite() {
                    assert!(d.overridden, "a non-finite nominal input is overridden: {d:?}");
                }
                assert_eq!(ov.in_flight().len(), c.delay);
                let (p1, v1) = m.step(y[0], y[1], d.applied);
                let (p2, v2) = m.step(y[2], y[3], 0.5 * (ab[0] + ab[1]));
                y = [p1, v1, p2, v2];
            }
        }
    }

    // The estimator: a driver in a band, perhaps with one broken sample.
    let (frac, broken) = c.driver;
    let accel = a[0] + (a[1] - a[0]) * frac;
    let (mut q, mut w) = (x[2], x[3]);
    let mut e22 = ModeEstimator::<22>::new(c.tolerance);
    let mut e3 = ModeEstimator::<3>::new(c.tolerance);
    let mut e0 = ModeEstimator::<0>::new(c.tolerance);
    let mut seen_broken = c.tolerance.is_nan() || c.tolerance < 0.0;
    for i in 0..26 {
        let pos = match broken {
            Some((j, v)) if j == i => v,
            _ => q,
        };
        seen_broken |= !pos.is_finite();
        let est = e22.push(m, pos);
        e3.push(m, pos);
        assert_eq!(e0.push(m, pos), Estimate::AB);
        let _ = (e22.mean_accel(m), e3.mean_accel(m), e0.mean_accel(m));
        if seen_broken {
            for f in [e22.fault(), e3.fault(), e0.fault()] {
                assert!(f, "sample {i} at {pos}, tolerance {}: a broken input is a fault", c.tolerance);
            }
            assert_eq!(est, Estimate::AB);
            assert_eq!(e3.estimate(), Estimate::AB);
        }
        (q, w) = m.step(q, w, accel);
    }

    // The table's parameters.
    let [timing, delay, window, tol] = c.table;
    let mut stored = [0.0; CAPTURE_PARAMS];
    stored[..14].copy_from_slice(&c.params);
    stored[14..].copy_from_slice(&[timing, delay, window, tol]);
    let Ok(t) = CaptureTable::from_params(&stored) else { return };
    assert_eq!(t.to_params(), stored);
    assert_eq!(CaptureTable::new(*t.model(), t.timing(), t.delay(), t.window(), t.tolerance()), Ok(t));
    assert!(t.delay() <= MAX_DELAY && (1..=MAX_WINDOW).contains(&t.window()) && t.tolerance() >= 0.0);
    for e in Estimate::ALL {
        let inside = t.in_capture(x, &flight, e);
        if flight.len() != t.delay() || !finite || !flight_finite {
            assert!(inside, "{x:?} {flight:?}");
        }
    }
    assert_eq!(t.exact_override(initial).is_ok(), initial.is_finite());
    assert_eq!(t.estimator::<22>().is_ok(), t.window() == 20);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn every_query_is_total_and_never_optimistic(c in case()) {
        if let Ok(m) = Intersection::new(params_of(c.params)) {
            check_model(&m, &c);
        } else {
            let p = c.params;
            let mut stored = [0.0; CAPTURE_PARAMS];
            stored[..14].copy_from_slice(&p);
            stored[14..].copy_from_slice(&[0.0, 0.0, 20.0, 1e-6]);
            prop_assert!(matches!(CaptureTable::from_params(&stored), Err(CaptureTableError::Model(_))));
        }
    }
}

fn paper_with(f: impl FnOnce(&mut IntersectionParams)) -> Result<Intersection, IntersectionError> {
    let mut p = Intersection::paper().params();
    f(&mut p);
    Intersection::new(p)
}

#[test]
fn the_paper_model_passes_its_checks() {
    let m = Intersection::paper();
    assert_eq!(Intersection::new(m.params()), Ok(m));
    assert_eq!(
        (m.dt(), m.vmin(), m.vmax(), m.u_low(), m.u_high(), m.d_bar()),
        (0.1, 350.0, 1100.0, -400.0, 400.0, 3.0)
    );
    assert_eq!((m.mode_a(), m.mode_b()), (Mode { beta: 350.5, gamma: 139.6 }, Mode { beta: -282.7, gamma: 106.6 }));
    assert_eq!(m.bad(), [[0.0, 500.0], [0.0, 500.0]]);
}

#[test]
fn new_refuses_each_bad_parameter_by_name() {
    type Edit = fn(&mut IntersectionParams);
    let cases: &[(&str, Edit)] = &[
        ("dt", |p| p.dt = f64::NAN),
        ("vmin", |p| p.vmin = f64::INFINITY),
        ("vmax", |p| p.vmax = f64::NEG_INFINITY),
        ("u_low", |p| p.u_low = f64::NAN),
        ("u_high", |p| p.u_high = f64::INFINITY),
        ("mode_a.beta", |p| p.mode_a.beta = f64::NAN),
        ("mode_a.gamma", |p| p.mode_a.gamma = f64::INFINITY),
        ("mode_b.beta", |p| p.mode_b.beta = f64::NEG_INFINITY),
        ("mode_b.gamma", |p| p.mode_b.gamma = f64::NAN),
        ("d_bar", |p| p.d_bar = f64::NAN),
        ("bad[0][0]", |p| p.bad[0][0] = f64::NAN),
        ("bad[0][1]", |p| p.bad[0][1] = f64::INFINITY),
        ("bad[1][0]", |p| p.bad[1][0] = f64::NEG_INFINITY),
        ("bad[1][1]", |p| p.bad[1][1] = f64::NAN),
        ("dt", |p| p.dt = 0.0),
        ("dt", |p| p.dt = -0.1),
        // dt * dt subnormal (the estimator divides by it), or infinite.
        ("dt", |p| p.dt = 1e-160),
        ("dt", |p| p.dt = 1e160),
        ("vmin", |p| p.vmin = 0.0),
        ("vmin", |p| p.vmin = 1100.0),
        ("vmin", |p| p.vmin = 2000.0),
        // dt * vmin rounds to zero: no step would move a vehicle.
        ("vmin", |p| p.vmin = 5e-324),
        // (MAX_STEPS + 2) dt vmax overflows.
        ("vmax", |p| p.vmax = 1e306),
        ("bad[0]", |p| p.bad[0] = [500.0, 500.0]),
        ("bad[1]", |p| p.bad[1] = [600.0, 500.0]),
        // |lo| plus the farthest displacement overflows.
        ("bad[0]", |p| {
            (p.dt, p.vmax) = (1.0, 1e303);
            p.bad[0][0] = -1.7e308;
        }),
        ("bad[1]", |p| {
            (p.dt, p.vmax) = (1.0, 1e303);
            p.bad[1][1] = 1.7e308;
        }),
        ("u_low", |p| p.u_low = 400.0),
        ("u_low", |p| p.u_low = 500.0),
        ("u_high", |p| (p.u_low, p.u_high) = (-1e308, 1e308)),
        ("d_bar", |p| p.d_bar = -1.0),
        ("mode_a.gamma", |p| p.mode_a.gamma = -1.0),
        ("mode_b.gamma", |p| p.mode_b.gamma = -0.5),
        // Band ends beyond f64::MAX / 2, or an infinite gamma * d_bar.
        ("mode_a", |p| p.mode_a.beta = 1e308),
        ("mode_b", |p| p.mode_b.beta = -1e308),
        ("mode_a", |p| (p.mode_a.gamma, p.mode_b.gamma, p.d_bar) = (1e200, 0.0, 1e200)),
        ("mode_b", |p| (p.mode_b.gamma, p.d_bar) = (1e300, 1e8)),
    ];
    for (want, edit) in cases {
        let mut p = Intersection::paper().params();
        edit(&mut p);
        let e = Intersection::new(p).expect_err(want);
        let IntersectionError::Param { name, why } = e;
        assert_eq!(name, *want, "{p:?}: {e}");
        assert!(!why.is_empty());
        assert!(e.to_string().starts_with(&format!("{want}: ")), "{e}");
        // The stored form refuses it the same way.
        let mut stored = CaptureTable::new(Intersection::paper(), Timing::Swept, 0, 20, 1e-6).unwrap().to_params();
        stored[..14].copy_from_slice(&[
            p.dt,
            p.vmin,
            p.vmax,
            p.u_low,
            p.u_high,
            p.mode_a.beta,
            p.mode_a.gamma,
            p.mode_b.beta,
            p.mode_b.gamma,
            p.d_bar,
            p.bad[0][0],
            p.bad[0][1],
            p.bad[1][0],
            p.bad[1][1],
        ]);
        assert_eq!(CaptureTable::from_params(&stored), Err(CaptureTableError::Model(e)));
    }
}

#[test]
fn new_accepts_extreme_magnitudes_that_cannot_overflow() {
    // The checks are on what the arithmetic needs, not on the paper's scale.
    for edit in [
        (|p: &mut IntersectionParams| p.dt = 1e-150) as fn(&mut IntersectionParams),
        |p| p.bad = [[1e308, 1.5e308], [-1.7e308, -1.6e308]],
        |p| (p.vmin, p.vmax) = (1e-100, 1e300),
        |p| (p.u_low, p.u_high) = (-8e307, 8e307),
        |p| p.mode_a.beta = 8e307,
    ] {
        let m = paper_with(edit).unwrap();
        let x = [-100.0, 500.0, -100.0, 500.0];
        for e in Estimate::ALL {
            let _ = (m.in_capture(x, e), m.in_capture_after(x, &[1e308, -1e308], e, Timing::Swept));
        }
    }
}

#[test]
fn a_first_step_whose_displacement_overflows_is_inside() {
    // Vehicle 1 at -1e308 mm, so fast that dT v1 overflows: exactly it lands at about
    // 0.9e308 mm, still before its bad interval [1e308, 1.5e308], and the slow steps after
    // never reach it within MAX_STEPS. An overflowed displacement must not read as "past".
    let m = paper_with(|p| {
        p.dt = 10.0;
        p.bad[0] = [1e308, 1.5e308];
    })
    .unwrap();
    let x = [-1e308, 1.9e307, -1e6, 500.0];
    assert!((m.dt() * x[1]).is_infinite());
    for e in Estimate::ALL {
        for u in [m.u_low(), m.u_high()] {
            assert!(m.in_pre(x, u, e), "{e:?} {u}");
        }
        assert!(m.in_capture(x, e));
    }
    // A speed above vmax that overflows nothing is used for the first step: vehicle 1 is
    // 9.5 m past the area after it.
    assert!(!Intersection::paper().in_pre([-1000.0, 1e5, -1e6, 500.0], 0.0, Estimate::AB));
}

#[test]
fn non_finite_states_are_inside_and_overridden() {
    let m = Intersection::paper();
    let mut ov = Override::new(m, Timing::Swept, Rule::Exact, 2, 0.0).unwrap();
    let mut predict = Override::new(m, Timing::Swept, Rule::Predict { steps: 3 }, 0, 0.0).unwrap();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for i in 0..4 {
            let mut x = [-2000.0, 500.0, 600.0, 500.0];
            assert!(!m.in_capture(x, Estimate::AB));
            x[i] = bad;
            for e in Estimate::ALL {
                assert!(m.in_capture(x, e) && m.in_pre(x, 0.0, e));
                for o in [&mut ov, &mut predict] {
                    assert!(o.in_capture(x, e));
                    let d = o.decide(x, e, 0.0);
                    assert!(d.overridden && d.captured && d.commanded == m.u_low(), "{x:?} {d:?}");
                }
            }
        }
        assert!(m.is_bad(bad, 250.0) && m.is_bad(250.0, bad));
        assert!(m.in_pre_after([-2000.0, 500.0, -2000.0, 500.0], &[0.0, bad], 0.0, Estimate::AB, Timing::Swept));
        assert!(m.in_pre([-2000.0, 500.0, -2000.0, 500.0], bad, Estimate::AB));
    }
    assert!(!m.is_bad(-1.0, 250.0) && m.is_bad(0.0, 500.0));
}

#[test]
fn a_broken_position_anywhere_in_the_window_is_a_fault() {
    let m = Intersection::paper();
    // A driver at 300 mm/s², in band A only: the estimate narrows to {A}.
    let drive = |broken: Option<(usize, f64)>| {
        let mut est = ModeEstimator::<22>::new(1e-6);
        let (mut p, mut v) = (-1500.0, 400.0);
        for i in 0..22 {
            let pos = broken.filter(|&(j, _)| j == i).map_or(p, |(_, b)| b);
            est.push(&m, pos);
            (p, v) = m.step(p, v, 300.0);
        }
        est
    };
    let clean = drive(None);
    assert!(clean.estimate() == Estimate::A && !clean.fault());
    // Sample 5 is none of the four the telescoped mean reads.
    for b in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for at in [0, 5, 21] {
            let est = drive(Some((at, b)));
            assert!(est.fault() && est.estimate() == Estimate::AB, "{b} at {at}: {est:?}");
        }
    }
}

#[test]
fn a_negative_or_nan_tolerance_never_narrows() {
    let m = Intersection::paper();
    // A driver on band A's lower end (-68.3 mm/s²), inside band B: a negative tolerance
    // rules A out and would narrow to B, the wrong mode.
    let a = m.band(Estimate::A)[0];
    for tolerance in [-1.0, f64::NAN, -f64::MIN_POSITIVE] {
        let mut est = ModeEstimator::<22>::new(tolerance);
        assert!(est.fault());
        let (mut p, mut v) = (-1500.0, 700.0);
        for _ in 0..30 {
            assert_eq!(est.push(&m, p), Estimate::AB, "{tolerance}");
            (p, v) = m.step(p, v, a);
        }
    }
    let mut est = ModeEstimator::<22>::new(0.0);
    assert!(!est.fault());
    let (mut p, mut v) = (-1500.0, 400.0);
    for _ in 0..22 {
        est.push(&m, p);
        (p, v) = m.step(p, v, 300.0);
    }
    assert_eq!(est.estimate(), Estimate::A);
}

#[test]
fn capture_table_refuses_bad_delay_window_and_tolerance() {
    let m = Intersection::paper();
    let ok = CaptureTable::new(m, Timing::Swept, 3, 20, 1e-6).unwrap();
    assert_eq!((ok.model(), ok.timing(), ok.delay(), ok.window(), ok.tolerance()), (&m, Timing::Swept, 3, 20, 1e-6));
    assert_eq!(CaptureTable::from_params(&ok.to_params()), Ok(ok));
    let why = |r: Result<CaptureTable, CaptureTableError>| match r {
        Err(CaptureTableError::Params { why }) => why,
        other => panic!("{other:?}"),
    };
    assert!(why(CaptureTable::new(m, Timing::Swept, MAX_DELAY + 1, 20, 1e-6)).starts_with("delay_steps"));
    assert!(why(CaptureTable::new(m, Timing::Swept, usize::MAX, 20, 1e-6)).starts_with("delay_steps"));
    assert!(why(CaptureTable::new(m, Timing::Swept, 0, 0, 1e-6)).starts_with("window"));
    assert!(why(CaptureTable::new(m, Timing::Swept, 0, MAX_WINDOW + 1, 1e-6)).starts_with("window"));
    for t in [f64::NAN, f64::INFINITY, -1.0, -f64::MIN_POSITIVE] {
        assert!(why(CaptureTable::new(m, Timing::Sampled, 0, 20, t)).starts_with("tolerance"), "{t}");
    }
    assert!(CaptureTable::new(m, Timing::Sampled, MAX_DELAY, MAX_WINDOW, 0.0).is_ok());

    let stored = |i: usize, v: f64| {
        let mut p = ok.to_params();
        p[i] = v;
        CaptureTable::from_params(&p)
    };
    for v in [2.0, 0.5, -1.0, f64::NAN, f64::INFINITY] {
        assert!(why(stored(14, v)).starts_with("timing"), "{v}");
    }
    for v in [9.0, 0.5, -1.0, f64::NAN, f64::INFINITY, 1e300] {
        assert!(why(stored(15, v)).starts_with("delay_steps"), "{v}");
    }
    for v in [0.0, 1.5, -1.0, f64::NAN, f64::INFINITY, 1e6 + 1.0] {
        assert!(why(stored(16, v)).starts_with("window"), "{v}");
    }
    for v in [-1.0, f64::NAN, f64::INFINITY] {
        assert!(why(stored(17, v)).starts_with("tolerance"), "{v}");
    }
    // A wrong number of inputs in flight is inside.
    let x = [-2000.0, 500.0, 600.0, 500.0];
    assert!(!ok.in_capture(x, &[0.0; 3], Estimate::AB));
    for n in [0, 2, 4, 100] {
        assert!(ok.in_capture(x, &vec![0.0; n], Estimate::AB), "{n}");
    }
}

#[test]
fn override_refuses_bad_settings() {
    let m = Intersection::paper();
    assert!(Override::new(m, Timing::Swept, Rule::Exact, MAX_DELAY + 1, 0.0).is_err());
    assert!(Override::new(m, Timing::Swept, Rule::Predict { steps: 0 }, 0, 0.0).is_err());
    assert!(Override::new(m, Timing::Swept, Rule::Predict { steps: MAX_PREDICT + 1 }, 0, 0.0).is_err());
    for initial in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert!(Override::new(m, Timing::Swept, Rule::Exact, 1, initial).is_err());
    }
    let ov = Override::new(m, Timing::Swept, Rule::Exact, 2, 1e308).unwrap();
    assert_eq!(ov.in_flight(), &[m.u_high(), m.u_high()]);
}
