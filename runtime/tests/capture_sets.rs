//! The exact sample-time capture sets of Verma & Del Vecchio against independent checks:
//! nesting across mode estimates, a witness strategy for every state called outside, a
//! witness vehicle-2 sequence against every sampled vehicle-1 sequence for a state called
//! inside, hand cases, and bad parameters.

use reachtab_runtime::capture::{
    Estimate, Intersection, IntersectionParams, Mode, ModeEstimator, Override, Rule, Timing,
};

/// Marsaglia's xorshift64* (Vigna 2016): fixed streams, so every run checks the same states.
struct Rng(u64);

impl Rng {
    /// Stream `stream` of test `seed`; the state is never zero.
    fn for_stream(seed: u64, stream: u64) -> Self {
        Self((seed << 32 | stream).wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    fn next_f64(&mut self) -> f64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

fn random_state(rng: &mut Rng, m: &Intersection) -> [f64; 4] {
    let p = |r: &mut Rng| -2000.0 + 2600.0 * r.next_f64();
    let v = |r: &mut Rng| m.vmin() + (m.vmax() - m.vmin()) * r.next_f64();
    [p(rng), v(rng), p(rng), v(rng)]
}

#[test]
fn narrower_estimates_give_nested_capture_sets() {
    let m = Intersection::paper();
    let mut rng = Rng::for_stream(6, 0);
    let (mut inside_ab, mut inside_a, mut inside_b) = (0, 0, 0);
    for _ in 0..200_000 {
        let x = random_state(&mut rng, &m);
        let ab = m.in_capture(x, Estimate::AB);
        let a = m.in_capture(x, Estimate::A);
        let b = m.in_capture(x, Estimate::B);
        assert!(!a || ab, "C(A) not inside C(AB) at {x:?}");
        assert!(!b || ab, "C(B) not inside C(AB) at {x:?}");
        for u in [m.u_low(), m.u_high()] {
            assert!(!m.in_pre(x, u, Estimate::A) || m.in_pre(x, u, Estimate::AB), "Pre_u(A) at {x:?}");
        }
        inside_ab += usize::from(ab);
        inside_a += usize::from(a);
        inside_b += usize::from(b);
    }
    // Knowing the mode shrinks the set by a wide margin (not a vacuous nesting).
    assert!(
        inside_ab > 5_000 && inside_a < inside_ab * 9 / 10 && inside_b < inside_ab * 9 / 10,
        "{inside_ab} {inside_a} {inside_b}"
    );
}

/// Simulates both vehicles for `steps` samples; whether they are ever in the bad set at the
/// same sample.
fn meets(m: &Intersection, x: [f64; 4], u: &dyn Fn(usize) -> f64, a2: &dyn Fn(usize) -> f64, steps: usize) -> bool {
    let (mut p1, mut v1, mut p2, mut v2) = (x[0], x[1], x[2], x[3]);
    for k in 0..=steps {
        if m.is_bad(p1, p2) {
            return true;
        }
        (p1, v1) = m.step(p1, v1, u(k));
        (p2, v2) = m.step(p2, v2, a2(k));
    }
    false
}

const STEPS: usize = 120; // 12 s: from p >= -2000 mm at >= 350 mm/s both are past 500 mm by then.

#[test]
fn outside_the_capture_set_a_constant_input_avoids_every_sampled_driver() {
    let m = Intersection::paper();
    let mut rng = Rng::for_stream(6, 1);
    let mut checked = 0;
    for _ in 0..3000 {
        let x = random_state(&mut rng, &m);
        for e in Estimate::ALL {
            if m.in_capture(x, e) {
                continue;
            }
            let u = if !m.in_pre(x, m.u_low(), e) { m.u_low() } else { m.u_high() };
            let [lo, hi] = m.band(e);
            // Drivers: both band edges held, switching between them at random times, and
            // uniform draws every sample.
            for trial in 0..40 {
                let seq: Vec<f64> = match trial {
                    0 => vec![lo; STEPS + 1],
                    1 => vec![hi; STEPS + 1],
                    t if t < 20 => {
                        let mut s = Vec::new();
                        let mut edge = rng.next_f64() < 0.5;
                        for _ in 0..=STEPS {
                            if rng.next_f64() < 0.15 {
                                edge = !edge;
                            }
                            s.push(if edge { hi } else { lo });
                        }
                        s
                    }
                    _ => (0..=STEPS).map(|_| lo + (hi - lo) * rng.next_f64()).collect(),
                };
                assert!(
                    !meets(&m, x, &|_| u, &|k| seq[k], STEPS),
                    "{x:?} outside C({e:?}), u = {u}, caught by {seq:?}"
                );
            }
            checked += 1;
        }
    }
    assert!(checked > 3000, "{checked}");
}

#[test]
fn inside_the_capture_set_every_sampled_input_sequence_is_caught() {
    let m = Intersection::paper();
    let mut rng = Rng::for_stream(6, 2);
    let mut checked = 0;
    while checked < 1500 {
        let x = random_state(&mut rng, &m);
        let e = Estimate::ALL[checked % 3];
        if !m.in_capture(x, e) {
            continue;
        }
        let [lo, hi] = m.band(e);
        for trial in 0..30 {
            // Vehicle 1: constant, bang-bang with random switches, or uniform per sample.
            let c = m.u_low() + (m.u_high() - m.u_low()) * rng.next_f64();
            let seq: Vec<f64> = (0..=STEPS)
                .map(|_| match trial % 3 {
                    0 => c,
                    1 if rng.next_f64() < 0.5 => m.u_low(),
                    1 => m.u_high(),
                    _ => m.u_low() + (m.u_high() - m.u_low()) * rng.next_f64(),
                })
                .collect();
            // Vehicle 1's samples in its bad interval, then a witness for vehicle 2: a constant
            // acceleration in the band that puts it in its bad interval at one of them, found by
            // bisection (positions k steps on grow with the acceleration) and checked by
            // simulation.
            let (mut p1, mut v1) = (x[0], x[1]);
            let mut found = false;
            for k in 0..=STEPS {
                if m.bad()[0][0] <= p1 && p1 <= m.bad()[0][1] {
                    let at = |a: f64| {
                        let (mut p, mut v) = (x[2], x[3]);
                        for _ in 0..k {
                            (p, v) = m.step(p, v, a);
                        }
                        p
                    };
                    let target = 0.5 * (m.bad()[1][0] + m.bad()[1][1]);
                    let (mut a0, mut a1) = (lo, hi);
                    for _ in 0..60 {
                        let mid = 0.5 * (a0 + a1);
                        if at(mid) < target { a0 = mid } else { a1 = mid }
                    }
                    let a = 0.5 * (a0 + a1);
                    if meets(&m, x, &|j| seq[j], &|_| a, k) {
                        found = true;
                        break;
                    }
                }
                (p1, v1) = m.step(p1, v1, seq[k]);
            }
            assert!(found, "{x:?} inside C({e:?}) but no constant driver in [{lo}, {hi}] catches {seq:?}");
        }
        checked += 1;
    }
}

#[test]
fn hand_cases() {
    let m = Intersection::paper();
    // Both 250 mm before the area at 500 mm/s: whatever vehicle 1 does, a driver of either
    // mode can meet it.
    for e in Estimate::ALL {
        assert!(m.in_capture([-250.0, 500.0, -250.0, 500.0], e), "{e:?}");
    }
    // Vehicle 1 or vehicle 2 already through the area: never.
    assert!(!m.in_capture([501.0, 500.0, 0.0, 500.0], Estimate::AB));
    assert!(!m.in_capture([0.0, 500.0, 501.0, 500.0], Estimate::AB));
    // In the bad set now: inside (k = 0).
    assert!(m.in_capture([100.0, 800.0, 100.0, 800.0], Estimate::A));
    // Far from the area: vehicle 1 can always let vehicle 2 pass (or pass first).
    assert!(!m.in_capture([-2000.0, 500.0, -100.0, 1000.0], Estimate::AB));
    // Vehicle 1 at full speed 100 mm before the area, vehicle 2 400 mm before it at 700 mm/s:
    // at full speed vehicle 1 is in the area at samples 1-5 (at 450 mm at 0.5 s, through at
    // 0.6 s). A braking driver (a2 <= 37.1) is still at -46 mm at 0.5 s, so holding uH gets
    // through; an accelerating one (a2 <= 769.3) is at +27 mm at 0.5 s: caught either way.
    let x = [-100.0, 1100.0, -400.0, 700.0];
    assert!(m.in_capture(x, Estimate::A) && !m.in_capture(x, Estimate::B), "{x:?}");
    // Unknown coordinates are answered inside.
    assert!(m.in_capture([f64::NAN, 500.0, 0.0, 500.0], Estimate::B));
}

#[test]
fn bad_parameters_and_names_are_refused() {
    let ok = Intersection::paper();
    assert_eq!(Intersection::new(ok.params()), Ok(ok));
    assert_eq!(ok.band(Estimate::A), [350.5 - 3.0 * 139.6, 350.5 + 3.0 * 139.6]);
    assert_eq!(ok.band(Estimate::AB), [-282.7 - 3.0 * 106.6, 350.5 + 3.0 * 139.6]);
    let p = ok.params();
    let e = Intersection::new(IntersectionParams { u_low: 400.0, ..p }).unwrap_err().to_string();
    assert!(e.contains("u_low"), "{e}");
    let e = Intersection::new(IntersectionParams { vmin: 1100.0, ..p }).unwrap_err().to_string();
    assert!(e.contains("vmin"), "{e}");
    let e = Intersection::new(IntersectionParams { dt: 0.0, ..p }).unwrap_err().to_string();
    assert!(e.contains("dt"), "{e}");
    let e = Intersection::new(IntersectionParams { d_bar: f64::NAN, ..p }).unwrap_err().to_string();
    assert!(e.contains("finite"), "{e}");
    assert_eq!(Estimate::from_name("ab"), Some(Estimate::AB));
    assert_eq!(Estimate::from_name("C"), None);
}

#[test]
fn the_estimator_never_rules_out_the_true_mode_and_narrows_when_it_can() {
    let m = Intersection::paper();
    let mut rng = Rng::for_stream(6, 3);
    let (mut narrowed, mut trials) = (0, 0);
    for trial in 0..1000 {
        let (mode, wrong) = if trial % 2 == 0 { (Estimate::A, Estimate::B) } else { (Estimate::B, Estimate::A) };
        let [lo, hi] = m.band(mode);
        let c = lo + (hi - lo) * rng.next_f64();
        let mut edge = rng.next_f64() < 0.5;
        let (mut p, mut v) = (-1500.0, m.vmin() + (m.vmax() - m.vmin()) * rng.next_f64());
        let mut est = ModeEstimator::<22>::new(1e-6);
        for _ in 0..60 {
            let e = est.push(&m, p);
            assert!(
                e != wrong && !est.fault(),
                "trial {trial}: a {mode:?} driver was estimated {e:?} (fault {})",
                est.fault()
            );
            // Drivers: on the band's edges (held or switching), constant inside, or uniform.
            let a = match trial % 8 {
                0 | 1 => lo,
                2 | 3 => hi,
                4 | 5 => {
                    if rng.next_f64() < 0.2 {
                        edge = !edge;
                    }
                    if edge { hi } else { lo }
                }
                6 => c,
                _ => lo + (hi - lo) * rng.next_f64(),
            };
            (p, v) = m.step(p, v, a);
        }
        narrowed += usize::from(est.estimate() == mode);
        trials += 1;
    }
    // Drivers whose mean sits in the bands' overlap [-68.3, 37.1] (and saturated ones) stay
    // {A, B}; most are identified.
    assert!(narrowed > trials / 2, "{narrowed} of {trials} identified");
}

#[test]
fn the_estimator_keeps_band_edges_and_flags_impossible_drivers() {
    let m = Intersection::paper();
    // Three accelerations (5 positions), short enough that no speed saturates: the measured
    // mean is exactly the driver's up to rounding.
    let run = |a: f64, tol: f64| {
        let mut est = ModeEstimator::<5>::new(tol);
        let (mut p, mut v) = (-800.0, 400.0);
        for _ in 0..5 {
            est.push(&m, p);
            (p, v) = m.step(p, v, a);
        }
        (est.estimate(), est.fault(), est.mean_accel(&m).unwrap())
    };
    // A's upper edge: A (B's band ends at 37.1), not a fault, with the rounding tolerance.
    let (e, fault, beta) = run(350.5 + 3.0 * 139.6, 1e-9);
    assert_eq!((e, fault), (Estimate::A, false), "mean {beta}");
    assert!((beta - 769.3).abs() < 1e-9, "{beta}");
    // B's lower edge.
    assert_eq!(run(-282.7 - 3.0 * 106.6, 1e-9).0, Estimate::B);
    // In both bands: undecided, and rightly so.
    assert_eq!(run(0.0, 1e-9).0, Estimate::AB);
    // Faster than either mode allows: flagged, estimate kept at {A, B}.
    let (e, fault, _) = run(1500.0, 1e-9);
    assert_eq!((e, fault), (Estimate::AB, true));
    // A narrowed estimate contradicted later (an accelerating driver who then brakes hard):
    // a fault, and the estimate falls back to {A, B} for good.
    let mut est = ModeEstimator::<5>::new(1e-9);
    let (mut p, mut v) = (-800.0, 400.0);
    for k in 0..12 {
        let a = if k < 5 { 500.0 } else { -600.0 };
        let e = est.push(&m, p);
        if k == 4 {
            assert_eq!(e, Estimate::A);
        }
        (p, v) = m.step(p, v, a);
    }
    assert_eq!((est.estimate(), est.fault()), (Estimate::AB, true));
    // Positions far from the area (a wild measurement) and speeds <= 0 are answered inside,
    // promptly: never optimistic, never a long loop.
    for x in [[-1e18, 500.0, -1e18, 500.0], [-1e9, 350.0, -1e9, 350.0], [510.0, -200.0, 250.0, 600.0]] {
        for e in Estimate::ALL {
            assert!(m.in_capture(x, e), "{x:?}");
            for t in [Timing::Sampled, Timing::Swept] {
                assert!(m.in_pre_after(x, &[], m.u_low(), e, t) && m.in_pre_after(x, &[], m.u_high(), e, t), "{x:?}");
            }
        }
    }
    // Within reach (MAX_STEPS samples) a far state is still answered exactly: outside.
    assert!(!m.in_capture([-100_000.0, 500.0, -250.0, 500.0], Estimate::AB));
    // Before the window is full there is no estimate.
    let mut est = ModeEstimator::<22>::new(0.0);
    for k in 0..21 {
        assert_eq!(est.push(&m, f64::from(k) * 50.0), Estimate::AB);
        assert!(est.mean_accel(&m).is_none());
    }
}

/// Both vehicles moved for `steps` samples (vehicle 1 on `u`, vehicle 2 on `a2`); whether
/// they are ever in their bad intervals at the same instant, each moving at its step's speed
/// within the step.
fn overlaps(m: &Intersection, x: [f64; 4], u: &dyn Fn(usize) -> f64, a2: &dyn Fn(usize) -> f64, steps: usize) -> bool {
    let (mut p1, mut v1, mut p2, mut v2) = (x[0], x[1], x[2], x[3]);
    let times = |p: f64, v: f64, b: [f64; 2]| (((b[0] - p) / v).max(0.0), ((b[1] - p) / v).min(m.dt()));
    for k in 0..=steps {
        let (a0, a1) = times(p1, v1, m.bad()[0]);
        let (b0, b1) = times(p2, v2, m.bad()[1]);
        if a0 <= a1 && b0 <= b1 && a0.max(b0) <= a1.min(b1) {
            return true;
        }
        (p1, v1) = m.step(p1, v1, u(k));
        (p2, v2) = m.step(p2, v2, a2(k));
    }
    false
}

#[test]
fn outside_a_swept_set_with_inputs_in_flight_no_driver_overlaps_in_continuous_time() {
    let m = Intersection::paper();
    let mut rng = Rng::for_stream(6, 5);
    let mut checked = 0;
    let mut sampled_only = 0;
    for _ in 0..3000 {
        let x = random_state(&mut rng, &m);
        let delay = (rng.next_f64() * 4.0) as usize;
        let flight: Vec<f64> = (0..delay).map(|_| m.u_low() + (m.u_high() - m.u_low()) * rng.next_f64()).collect();
        let e = Estimate::ALL[checked % 3];
        let free = [m.u_low(), m.u_high()].into_iter().find(|&u| !m.in_pre_after(x, &flight, u, e, Timing::Swept));
        let Some(u) = free else { continue };
        // Swept contains sampled: outside swept means outside sampled.
        assert!(!m.in_pre_after(x, &flight, u, e, Timing::Sampled), "{x:?}");
        let input = |k: usize| flight.get(k).copied().unwrap_or(u);
        let [lo, hi] = m.band(e);
        for trial in 0..30 {
            let seq: Vec<f64> = match trial {
                0 => vec![lo; STEPS + 1],
                1 => vec![hi; STEPS + 1],
                t if t < 16 => {
                    let mut edge = rng.next_f64() < 0.5;
                    (0..=STEPS)
                        .map(|_| {
                            if rng.next_f64() < 0.15 {
                                edge = !edge;
                            }
                            if edge { hi } else { lo }
                        })
                        .collect()
                }
                _ => (0..=STEPS).map(|_| lo + (hi - lo) * rng.next_f64()).collect(),
            };
            assert!(
                !overlaps(&m, x, &input, &|k| seq[k], STEPS),
                "{x:?} with {flight:?} then {u} outside swept Pre({e:?}) yet overlaps against {seq:?}"
            );
        }
        checked += 1;
        // And the sampled set misses overlaps: count states outside it that a driver holding
        // a band edge catches between samples.
        for u in [m.u_low(), m.u_high()] {
            if !m.in_pre_after(x, &flight, u, e, Timing::Sampled) && m.in_pre_after(x, &flight, u, e, Timing::Swept) {
                let input = |k: usize| flight.get(k).copied().unwrap_or(u);
                if overlaps(&m, x, &input, &|_| lo, STEPS) || overlaps(&m, x, &input, &|_| hi, STEPS) {
                    sampled_only += 1;
                }
            }
        }
    }
    assert!(checked > 1500, "{checked}");
    assert!(sampled_only > 10, "the sampled sets' gap was never seen: {sampled_only}");
}

#[test]
fn one_step_on_the_remaining_sequence_stays_outside() {
    // The invariance the override relies on: outside Pre for (in flight, then hold u), after
    // one step with any vehicle-2 acceleration in the band the state is outside Pre for the
    // rest of that sequence; and a narrower estimate's set is inside the wider one's.
    let m = Intersection::paper();
    let mut rng = Rng::for_stream(6, 6);
    let mut checked = 0;
    for i in 0..20_000 {
        let x = random_state(&mut rng, &m);
        let delay = i % 4;
        let flight: Vec<f64> = (0..delay).map(|_| m.u_low() + (m.u_high() - m.u_low()) * rng.next_f64()).collect();
        for timing in [Timing::Sampled, Timing::Swept] {
            for u in [m.u_low(), m.u_high()] {
                if m.in_pre_after(x, &flight, u, Estimate::AB, timing) {
                    continue;
                }
                for e in [Estimate::A, Estimate::B] {
                    assert!(!m.in_pre_after(x, &flight, u, e, timing), "nesting at {x:?}");
                }
                let [lo, hi] = m.band(Estimate::AB);
                let a2 = lo + (hi - lo) * rng.next_f64();
                let applied = flight.first().copied().unwrap_or(u);
                let (p1, v1) = m.step(x[0], x[1], applied);
                let (p2, v2) = m.step(x[2], x[3], a2);
                let rest = flight.get(1..).unwrap_or(&[]);
                assert!(
                    !m.in_pre_after([p1, v1, p2, v2], rest, u, Estimate::AB, timing),
                    "{x:?} {flight:?} {u} {timing:?}: one step with a2 = {a2} entered"
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 10_000, "{checked}");
}

#[test]
fn the_override_applies_each_command_delay_samples_later() {
    let m = Intersection::paper();
    // With vehicle 2 through the area every nominal input passes: the applied inputs are the initial one
    // for `delay` samples, then the commands in order.
    for delay in 0..=3 {
        let mut ov = Override::new(m, Timing::Swept, Rule::Exact, delay, 7.0).unwrap();
        let x = [-3000.0, 500.0, 600.0, 500.0]; // vehicle 2 already through
        let mut applied = Vec::new();
        for k in 0..8 {
            let d = ov.decide(x, Estimate::AB, 10.0 * k as f64);
            assert!(!d.overridden && d.commanded == 10.0 * k as f64, "{d:?}");
            applied.push(d.applied);
        }
        let want: Vec<f64> = (0..8).map(|k| if k < delay { 7.0 } else { 10.0 * (k - delay) as f64 }).collect();
        assert_eq!(applied, want, "delay {delay}");
        assert_eq!(ov.in_flight().len(), delay);
    }
    // Bad settings are refused.
    assert!(Override::new(m, Timing::Swept, Rule::Exact, 9, 0.0).is_err());
    assert!(Override::new(m, Timing::Swept, Rule::Predict { steps: 0 }, 0, 0.0).is_err());
    assert!(Override::new(m, Timing::Swept, Rule::Exact, 0, f64::NAN).is_err());
}

#[test]
fn names_are_the_specs_and_the_command_lines() {
    for (e, name) in [(Estimate::AB, "AB"), (Estimate::A, "A"), (Estimate::B, "B")] {
        assert_eq!(e.name(), name);
        assert_eq!(Estimate::from_name(&name.to_lowercase()), Some(e));
    }
    for (t, name) in [(Timing::Sampled, "sampled"), (Timing::Swept, "swept")] {
        assert_eq!(t.name(), name);
        assert_eq!(Timing::from_name(&name.to_uppercase()), Some(t));
    }
    assert_eq!(Timing::from_name("continuous"), None);
}

#[test]
fn the_overflow_limits_sit_where_the_docs_put_them() {
    let p = Intersection::paper().params();
    // (MAX_STEPS + 2) dt vmax: finite at 0.9 f64::MAX, refused, naming vmax, at 1.1 f64::MAX.
    let steps = (reachtab_runtime::capture::MAX_STEPS + 2) as f64;
    let vmax = |share: f64| share * f64::MAX / (steps * p.dt);
    assert!(Intersection::new(IntersectionParams { vmax: vmax(0.9), ..p }).is_ok());
    let e = Intersection::new(IntersectionParams { vmax: vmax(1.1), ..p }).unwrap_err().to_string();
    assert!(e.starts_with("vmax: "), "{e}");
    // Band ends beta ± gamma d_bar up to f64::MAX / 2 in magnitude, on either side.
    let band = |beta: f64, gamma: f64| IntersectionParams { mode_a: Mode { beta, gamma }, d_bar: 2.0, ..p };
    assert!(Intersection::new(band(0.2 * f64::MAX, 0.1 * f64::MAX)).is_ok());
    for (beta, gamma) in [(0.4 * f64::MAX, 0.1 * f64::MAX), (-0.4 * f64::MAX, 0.1 * f64::MAX), (0.0, 0.3 * f64::MAX)] {
        let e = Intersection::new(band(beta, gamma)).unwrap_err().to_string();
        assert!(e.starts_with("mode_a: "), "beta {beta:e}, gamma {gamma:e}: {e}");
    }
}

#[test]
fn a_fast_state_is_answered_exactly_while_its_sums_stay_finite() {
    // A bad interval far out (0.25 to 0.3 of f64::MAX): vehicle 1 past it at 1.5 vmax is
    // outside; the displacement sums are finite, so the answer is computed, not assumed.
    let p = Intersection::paper().params();
    let far =
        Intersection::new(IntersectionParams { bad: [[0.25 * f64::MAX, 0.3 * f64::MAX], [0.0, 500.0]], ..p }).unwrap();
    let x = [0.31 * f64::MAX, 1.5 * far.vmax(), 0.0, 500.0];
    for t in [Timing::Sampled, Timing::Swept] {
        assert!(!far.in_pre_after(x, &[], far.u_low(), Estimate::AB, t), "{t:?}");
    }
    // Before it, the same speed is inside.
    let before = [0.25 * f64::MAX, 1.5 * far.vmax(), 100.0, 500.0];
    assert!(far.in_capture(before, Estimate::AB));
}

/// The override's decision as its documentation states it: for `Rule::Exact`, the nominal
/// input (clamped) passes when after the inputs in flight and it, holding uL or uH is certain
/// to avoid the bad set; otherwise the certain escape nearer the nominal input (uL on a tie),
/// or uL, captured, when there is none. For `Rule::Predict`, the paper's rule: a threat when
/// a prediction `steps` samples ahead (vehicle 1 at the nominal input, vehicle 2 at either end
/// or the middle of the band) enters the capture set; then uH where braking is caught, uL
/// where accelerating is, the nearer one when both are free.
fn documented_decision(
    m: &Intersection,
    rule: Rule,
    timing: Timing,
    flight: &[f64],
    x: [f64; 4],
    e: Estimate,
    nominal: f64,
) -> (f64, bool, bool) {
    let (lo, hi) = (m.u_low(), m.u_high());
    let u_nom = if nominal.is_finite() { nominal.clamp(lo, hi) } else { lo };
    let nearer = |a: bool, b: bool| match (a, b) {
        (true, true) => (if (lo - u_nom).abs() <= (hi - u_nom).abs() { lo } else { hi }, true, false),
        (true, false) => (lo, true, false),
        (false, true) => (hi, true, false),
        (false, false) => (lo, true, true),
    };
    match rule {
        Rule::Exact => {
            let certain = |next: f64, hold: f64| {
                let mut seq = flight.to_vec();
                seq.push(next);
                !m.in_pre_after(x, &seq, hold, e, timing)
            };
            if nominal.is_finite() && (certain(u_nom, lo) || certain(u_nom, hi)) {
                return (u_nom, false, false);
            }
            nearer(certain(lo, lo), certain(hi, hi))
        }
        Rule::Predict { steps } => {
            let [amin, amax] = m.band(e);
            let threat = [amin, (amin + amax) / 2.0, amax].into_iter().any(|a2| {
                let mut s = x;
                (0..=steps).any(|_| {
                    let hit = m.in_capture_after(s, &[], e, timing);
                    let (p1, v1) = m.step(s[0], s[1], u_nom);
                    let (p2, v2) = m.step(s[2], s[3], a2);
                    s = [p1, v1, p2, v2];
                    hit
                })
            });
            if nominal.is_finite() && !threat {
                return (u_nom, false, false);
            }
            nearer(!m.in_pre_after(x, &[], lo, e, timing), !m.in_pre_after(x, &[], hi, e, timing))
        }
    }
}

#[test]
fn the_override_decides_as_documented_and_the_exact_rule_never_lets_the_pair_meet() {
    let m = Intersection::paper();
    let mut rng = Rng::for_stream(6, 7);
    let (mut runs, mut passed, mut overridden, mut nearer_of_two) = (0, 0, 0, 0);
    for trial in 0..800 {
        let timing = if trial % 2 == 0 { Timing::Sampled } else { Timing::Swept };
        let rule = if trial % 4 < 2 { Rule::Exact } else { Rule::Predict { steps: 1 + trial % 5 } };
        let delay = if rule == Rule::Exact { trial / 4 % 4 } else { 0 };
        let e = Estimate::ALL[trial % 3];
        let x0 = random_state(&mut rng, &m);
        let mut ov = Override::new(m, timing, rule, delay, 0.0).unwrap();
        // The exact rule's guarantee holds from outside the capture set of its delay.
        let guaranteed = rule == Rule::Exact && !ov.in_capture(x0, e);
        let [lo, hi] = m.band(e);
        let mut edge = rng.next_f64() < 0.5;
        let mut x = x0;
        for _ in 0..STEPS {
            let nominal = match (rng.next_f64() * 20.0) as u32 {
                0 => f64::NAN,
                1 => 1e6,
                _ => -600.0 + 1200.0 * rng.next_f64(),
            };
            let flight = ov.in_flight().to_vec();
            let want = documented_decision(&m, rule, timing, &flight, x, e, nominal);
            let d = ov.decide(x, e, nominal);
            assert_eq!((d.commanded, d.overridden, d.captured), want, "{rule:?} {timing:?} {flight:?} at {x:?}");
            assert_eq!(d.applied, flight.first().copied().unwrap_or(d.commanded));
            passed += usize::from(!d.overridden);
            overridden += usize::from(d.overridden && !d.captured);
            let both_free = |s: &[f64]| {
                [m.u_low(), m.u_high()].iter().all(|&u| {
                    let mut q = s.to_vec();
                    q.push(u);
                    !m.in_pre_after(x, &q, u, e, timing)
                })
            };
            nearer_of_two += usize::from(d.overridden && rule == Rule::Exact && both_free(&flight));
            if guaranteed {
                assert!(!d.captured, "{timing:?} delay {delay}: captured at {x:?}, started at {x0:?}");
            }
            if rng.next_f64() < 0.15 {
                edge = !edge;
            }
            let a2 = if rng.next_f64() < 0.5 {
                lo + (hi - lo) * rng.next_f64()
            } else if edge {
                hi
            } else {
                lo
            };
            if guaranteed {
                let met = match timing {
                    Timing::Sampled => m.is_bad(x[0], x[2]),
                    Timing::Swept => overlaps(&m, x, &|_| d.applied, &|_| a2, 0),
                };
                assert!(!met, "{timing:?} delay {delay}: met at {x:?}, started at {x0:?}");
            }
            let (p1, v1) = m.step(x[0], x[1], d.applied);
            let (p2, v2) = m.step(x[2], x[3], a2);
            x = [p1, v1, p2, v2];
        }
        runs += usize::from(guaranteed);
    }
    // Not vacuous: many guaranteed runs, nominal inputs passed and replaced, and overrides
    // that had two certain escapes to choose from.
    assert!(
        runs > 150 && passed > 10_000 && overridden > 1000 && nearer_of_two > 50,
        "{runs} {passed} {overridden} {nearer_of_two}"
    );
}

#[test]
fn a_capture_table_gives_back_its_parameters() {
    use reachtab_runtime::capture::CaptureTable;
    for (timing, code) in [(Timing::Sampled, 0.0), (Timing::Swept, 1.0)] {
        for (delay, window) in [(0, 1), (3, 20), (8, 1000)] {
            let c = CaptureTable::new(Intersection::paper(), timing, delay, window, 0.5).unwrap();
            let p = c.to_params();
            assert_eq!(p[14..], [code, delay as f64, window as f64, 0.5]);
            let back = CaptureTable::from_params(&p).unwrap();
            assert_eq!((back.timing(), back.delay(), back.window()), (timing, delay, window));
            assert_eq!((back.tolerance(), back.model().params()), (0.5, Intersection::paper().params()));
        }
    }
}

#[test]
fn an_override_with_two_certain_escapes_takes_the_one_nearer_the_nominal_input() {
    // Where the nominal input must give way and both uL and uH are certain escapes (Exact),
    // or both are free of Pre (the paper's rule), a nominal input above the middle of
    // [uL, uH] gets uH and one below it gets uL.
    // Half-second samples: one step of the nominal input weighs more than at 0.1 s, so such
    // states are common enough to find.
    let m = Intersection::new(IntersectionParams { dt: 0.5, ..Intersection::paper().params() }).unwrap();
    let mut rng = Rng::for_stream(6, 8);
    let mut seen = [[0usize; 3]; 2];
    for i in 0..200_000 {
        let (p1, p2) = (-5000.0 + 5000.0 * rng.next_f64(), -5000.0 + 5000.0 * rng.next_f64());
        let v = |r: &mut Rng| m.vmin() + (m.vmax() - m.vmin()) * r.next_f64();
        let x = [p1, v(&mut rng), p2, v(&mut rng)];
        let e = Estimate::ALL[i % 3];
        let timing = if i % 2 == 0 { Timing::Sampled } else { Timing::Swept };
        let rule = if i % 4 < 2 { Rule::Exact } else { Rule::Predict { steps: 1 + i % 5 } };
        // Every eighth nominal input exactly in the middle, where the tie goes to uL.
        let mid = 0.5 * (m.u_low() + m.u_high());
        let nominal = if i % 8 == 7 || (rule == Rule::Exact && i % 2 == 1) {
            mid
        } else {
            m.u_low() + (m.u_high() - m.u_low()) * rng.next_f64()
        };
        let free = |u: f64| !m.in_pre_after(x, &[u], u, e, timing);
        if !(free(m.u_low()) && free(m.u_high())) {
            continue;
        }
        let d = Override::new(m, timing, rule, 0, 0.0).unwrap().decide(x, e, nominal);
        if !d.overridden {
            continue;
        }
        let want = if nominal > mid { m.u_high() } else { m.u_low() };
        assert_eq!(d.commanded, want, "{rule:?} {timing:?} at {x:?}, nominal {nominal}");
        let side = if nominal == mid { 2 } else { usize::from(nominal > mid) };
        seen[usize::from(rule == Rule::Exact)][side] += 1;
    }
    assert!(seen.iter().flatten().all(|&n| n > 5), "{seen:?}");
}

#[test]
fn the_checks_draw_their_lines_at_the_documented_values() {
    let p = Intersection::paper().params();
    // vmin = 0 fails the first speed rule, by its own message.
    let e = Intersection::new(IntersectionParams { vmin: 0.0, ..p }).unwrap_err().to_string();
    assert!(e.starts_with("vmin: need 0 < vmin < vmax"), "{e}");
    // gamma = 0 (a mode with no deviation) and d_bar = 0 are allowed.
    assert!(Intersection::new(IntersectionParams { mode_a: Mode { beta: 350.5, gamma: 0.0 }, ..p }).is_ok());
    assert!(Intersection::new(IntersectionParams { d_bar: 0.0, ..p }).is_ok());
    let e = Intersection::new(IntersectionParams { mode_b: Mode { beta: 0.0, gamma: -1e-300 }, ..p }).unwrap_err();
    assert!(e.to_string().starts_with("mode_b.gamma: "), "{e}");
}

#[test]
fn a_first_speed_whose_sums_could_overflow_is_answered_inside() {
    // dT v = 0.1 f64::MAX (v = f64::MAX, finite) plus the farthest reach of the membership
    // test (about 0.95 f64::MAX, from a far-out bad set, or from a huge vmax) overflows:
    // inside, though vehicle 2 is already through the area (the exact answer, were the sums
    // finite, is outside).
    let p = Intersection::paper().params();
    let steps = (reachtab_runtime::capture::MAX_STEPS + 2) as f64;
    let far_area = IntersectionParams { bad: [[0.9 * f64::MAX, 0.95 * f64::MAX], [0.0, 500.0]], ..p };
    let far_reach = IntersectionParams { vmax: 0.95 * f64::MAX / (steps * p.dt), ..p };
    for q in [far_area, far_reach] {
        let m = Intersection::new(q).unwrap();
        let fast = f64::MAX;
        let x = [0.0, fast, 600.0, 500.0];
        for t in [Timing::Sampled, Timing::Swept] {
            assert!(m.in_pre_after(x, &[], m.u_low(), Estimate::AB, t), "{q:?} {t:?}");
        }
        // At vmax the sums are finite and the answer exact: vehicle 2 is through, outside.
        assert!(!m.in_capture([0.0, m.vmax(), 600.0, 500.0], Estimate::AB), "{q:?}");
    }
}
