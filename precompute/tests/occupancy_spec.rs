//! Occupancy specs: the reference against its analytic properties, validation errors by key,
//! a solved maneuver read back through the run-time view, Monte-Carlo containment (and its
//! failure on a shrunk occupancy), and the refusal of a set too large to linearize.

use reachtab_precompute::occupancy_spec::{
    self, OccupancyError, OccupancyProblem, Recorded, Reference, monte_carlo, polygon_area,
};
use reachtab_runtime::Table;
use reachtab_runtime::occupancy::{Maneuver, OccupancyTable};

const SPEC: &str = include_str!("../../specs/occupancy/evasive_left_15.toml");

fn short(duration: f64) -> OccupancyProblem {
    let text = SPEC.replace("duration = 4.0", &format!("duration = {duration}"));
    OccupancyProblem::from_str(&text, None).unwrap()
}

#[test]
fn the_evasive_reference_has_its_offset_peak_acceleration_and_consistent_heading() {
    let p = short(4.0);
    let r = p.reference;
    let Reference::Evasive { speed, brake, lateral, offset, return_time } = r else { panic!("evasive") };
    let t1 = r.swerve_time();
    // The swerve's top: y = offset with zero lateral speed, heading 0.
    let top = r.at(t1);
    assert!((top[1] - offset).abs() < 1e-12 && top[2].abs() < 1e-12, "{top:?}");
    assert!((top[4] - (speed - brake * t1)).abs() < 1e-9);
    // Back on the lane after the return, straight.
    let back = r.at(t1 + return_time + 0.1);
    assert!(back[1].abs() < 1e-12 && back[2].abs() < 1e-12 && back[3].abs() < 1e-12);
    // Along the path: (x', y') = v_d (cos ψ_d, sin ψ_d) and ψ'_d = dψ_d/dt (central
    // differences, away from the two switches); the largest |y''| is `lateral`.
    let h = 1e-5;
    let mut peak = 0.0f64;
    for i in 1..3990 {
        let t = i as f64 * 1e-3;
        if (t - t1).abs() < 2e-3 || (t - t1 - return_time).abs() < 2e-3 {
            continue;
        }
        let (a, b, c) = (r.at(t - h), r.at(t), r.at(t + h));
        let (dx, dy) = ((c[0] - a[0]) / (2.0 * h), (c[1] - a[1]) / (2.0 * h));
        assert!((dx - b[4] * b[2].cos()).abs() < 1e-6 && (dy - b[4] * b[2].sin()).abs() < 1e-6, "t {t}");
        let dpsi = (c[2] - a[2]) / (2.0 * h);
        assert!((dpsi - b[3]).abs() < 1e-5, "t {t}: {dpsi} vs {}", b[3]);
        peak = peak.max(((c[1] - 2.0 * b[1] + a[1]) / (h * h)).abs());
    }
    assert!((peak - lateral).abs() < 1e-3 * lateral, "peak lateral acceleration {peak} vs {lateral}");
}

#[test]
fn bad_specs_name_their_key() {
    let cases = [
        ("brake = 1.96133", "brake = 9.0", "occupancy.brake"),
        ("side = \"left\"", "side = \"up\"", "occupancy.side"),
        ("duration = 4.0", "duration = 4.005", "occupancy.duration"),
        ("speed = 15.0", "speed = -1.0", "occupancy.speed"),
        ("noise = [0.088,", "noise = [-0.088,", "occupancy.noise[0]"),
        ("initial_hi = [0.02,", "initial_hi = [-0.03,", "occupancy.initial_hi[0]"),
        ("maneuver = \"evasive\"", "maneuver = \"spin\"", "occupancy.maneuver"),
    ];
    for (from, to, key) in cases {
        assert!(SPEC.contains(from), "{from}");
        let e = OccupancyProblem::from_str(&SPEC.replace(from, to), None).unwrap_err();
        assert_eq!(e.key, key, "{to}: {e}");
        assert!(e.line.is_some(), "{to}: {e}");
    }
    let e = OccupancyProblem::from_str(&format!("{SPEC}\n[solve]\n"), None).unwrap_err();
    assert_eq!(e.key, "solve");
    let e = OccupancyProblem::from_str(&SPEC.replace("offset = 3.5", "offset = 3.5\nwobble = 1"), None).unwrap_err();
    assert!(e.message.contains("wobble"), "{e}");
}

#[test]
fn a_solved_maneuver_reads_back_and_every_sampled_run_stays_inside() {
    let p = short(1.0);
    let s = occupancy_spec::solve(&p, |_| {}).unwrap();
    assert_eq!(s.polygons.len(), 100);
    let bytes = occupancy_spec::table_builder(&p, &s).unwrap().build().unwrap();
    let table = Table::from_bytes(&bytes).unwrap();
    let t = OccupancyTable::new(&table).unwrap();
    assert_eq!(t.intervals(), 100);
    assert_eq!(t.params().initial_hi, p.initial[1]);
    for k in 0..100 {
        assert_eq!(t.polygon(k).unwrap().vertices(), &s.polygons[k][..]);
        let row = t.reference()[k];
        assert_eq!(row[0], k as f64 * p.step);
        assert_eq!(&row[1..], &s.reference[k][..]);
        let (c, g) = t.zonotope(k).unwrap();
        assert_eq!(c.as_slice(), s.zonotopes[k].center().as_slice());
        assert_eq!(g.len(), s.zonotopes[k].generators().ncols().max(1));
        assert!(t.interval(k).is_some());
    }
    // Monte Carlo over the table's own polygons: every corner inside at every substep.
    let polys: Vec<&[[f32; 2]]> = s.polygons.iter().map(|v| &v[..]).collect();
    let rec = Recorded {
        vehicle: p.vehicle,
        r: p.step,
        reference: &s.reference,
        initial: p.initial,
        noise: p.noise,
        polygons: &polys,
    };
    let mc = monte_carlo(&rec, 300, 7, 5);
    assert_eq!(mc.contained, 1.0, "{mc:?}");
    assert_eq!(mc.max_outside_m, 0.0);
    let (t_end, ratio) = mc.area_ratio[0];
    assert!((t_end - 1.0).abs() < 1e-12 && ratio > 1.0 && ratio < 4.0, "{ratio}");
    // The same runs against polygons shrunk by 10 % about their centroids leave them: the
    // check can fail.
    let shrunk: Vec<Vec<[f32; 2]>> = s
        .polygons
        .iter()
        .map(|v| {
            let n = v.len() as f32;
            let (cx, cy) = (v.iter().map(|q| q[0]).sum::<f32>() / n, v.iter().map(|q| q[1]).sum::<f32>() / n);
            v.iter().map(|q| [cx + 0.9 * (q[0] - cx), cy + 0.9 * (q[1] - cy)]).collect()
        })
        .collect();
    let polys: Vec<&[[f32; 2]]> = shrunk.iter().map(|v| &v[..]).collect();
    let mc = monte_carlo(&Recorded { polygons: &polys, ..rec }, 300, 7, 5);
    assert!(mc.contained < 1.0 && mc.max_outside_m > 0.01, "{mc:?}");
    assert!(polygon_area(&shrunk[99]) < polygon_area(&s.polygons[99]));
}

#[test]
fn a_set_too_large_to_linearize_is_refused_with_the_step() {
    let text = SPEC
        .replace("initial_lo = [-0.02, -0.05, -0.3, 14.8,", "initial_lo = [-0.3, -1.0, -2.0, 5.0,")
        .replace("initial_hi = [0.02, 0.05, 0.3, 15.2,", "initial_hi = [0.3, 1.0, 2.0, 25.0,");
    let p = OccupancyProblem::from_str(&text, None).unwrap();
    match occupancy_spec::solve(&p, |_| {}) {
        Err(e @ OccupancyError::Diverged(_)) => {
            let m = e.to_string();
            assert!(m.contains("could not be bounded") && m.contains("step "), "{m}");
        }
        other => panic!("expected a refusal, got {:?}", other.map(|s| s.polygons.len())),
    }
}
