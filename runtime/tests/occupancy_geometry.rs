//! The occupancy check against independent methods: the separating-axis test against a
//! brute-force intersection test and distance, a participant's occupancy against exact
//! integrations of admissible motions, the road and participant checks of `first_conflict`
//! against brute force in the road frame, the pose transform's round trip, invalid inputs of
//! every kind, and zero allocations.

use proptest::prelude::*;
use reachtab_runtime::occupancy::{
    CONTACT_TOLERANCE_M, Cause, ConvexPolygon, MAX_COORD_M, MAX_TIME_S, MAX_VERTICES, Maneuver, OccupancyError,
    Oncoming, PolygonError, Pose, Rect, Road, SliceManeuver, Verdict, first_conflict, first_safe, may_collide,
};
use std::f64::consts::{PI, SQRT_2, TAU};

// The counting allocator and brute-force geometry (`common/mod.rs`).
mod common;
use common::{COUNTED, P, allocations, cross, hull, segment_distance};

// ---------------------------------------------------------------------------------------------
// Tolerances.

/// Brute-force distance (m) beyond which the separating-axis test must answer "separated".
const SEPARATED_M: f64 = 1e-3;

/// The tight form of the same: the test's best axis shows at least `d / √2` of a distance `d`
/// (module documentation), so beyond `√2` times the tolerance, plus this allowance (m) for
/// rounding (the gaps' is below 1e-8 m), it must answer "separated".
const SQRT2_SLACK_M: f64 = 1e-8;

/// Allowed difference (m) between the road check and the brute force's margins: both compute
/// in f64 from the same f32 vertices and differ only in rounding (and sin/cos's last bits).
const ROAD_ROUNDING_M: f64 = 1e-9;

/// How close (m) an occupancy rectangle's ends must be to the extreme motions' extents (the
/// outward rounding is 1e-9 relative to at most a few hundred metres).
const ATTAIN_M: f64 = 1e-6;

/// Relative error allowed in the pose transform's round trip and against the test's own
/// formula (a few ulps of the largest magnitude involved).
const TRANSFORM_REL: f64 = 1e-12;

/// Step (s) of the exact integrations of the participants' motions.
const SIM_STEP_S: f64 = 1e-3;

// ---------------------------------------------------------------------------------------------
// Brute force in f64, independent of the crate.

/// Whether `p` is inside or on the counter-clockwise convex polygon.
fn inside(p: P, poly: &[P]) -> bool {
    (0..poly.len()).all(|i| cross(poly[i], poly[(i + 1) % poly.len()], p) >= 0.0)
}

/// Whether `p`, collinear with `a` and `b`, lies on the segment.
fn on_segment(a: P, b: P, p: P) -> bool {
    p[0] >= a[0].min(b[0]) && p[0] <= a[0].max(b[0]) && p[1] >= a[1].min(b[1]) && p[1] <= a[1].max(b[1])
}

/// Whether segments `ab` and `cd` share a point (crossing, touching or overlapping).
fn segments_meet(a: P, b: P, c: P, d: P) -> bool {
    let (d1, d2, d3, d4) = (cross(c, d, a), cross(c, d, b), cross(a, b, c), cross(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)) {
        return true;
    }
    (d1 == 0.0 && on_segment(c, d, a))
        || (d2 == 0.0 && on_segment(c, d, b))
        || (d3 == 0.0 && on_segment(a, b, c))
        || (d4 == 0.0 && on_segment(a, b, d))
}

/// Two convex polygons intersect iff a vertex of one is in the other or two edges meet.
fn intersect(a: &[P], b: &[P]) -> bool {
    if a.iter().any(|&p| inside(p, b)) || b.iter().any(|&p| inside(p, a)) {
        return true;
    }
    (0..a.len()).any(|i| (0..b.len()).any(|j| segments_meet(a[i], a[(i + 1) % a.len()], b[j], b[(j + 1) % b.len()])))
}

/// The distance between two convex polygons: 0 when they intersect, otherwise the least
/// vertex-to-edge distance either way.
fn distance(a: &[P], b: &[P]) -> f64 {
    if intersect(a, b) {
        return 0.0;
    }
    let one_way = |a: &[P], b: &[P]| {
        a.iter()
            .flat_map(|&p| (0..b.len()).map(move |j| (p, j)))
            .map(|(p, j)| segment_distance(p, b[j], b[(j + 1) % b.len()]))
            .fold(f64::INFINITY, f64::min)
    };
    one_way(a, b).min(one_way(b, a))
}

fn to_f64(v: &[[f32; 2]]) -> Vec<P> {
    v.iter().map(|p| [f64::from(p[0]), f64::from(p[1])]).collect()
}

fn rect_corners(r: &Rect) -> Vec<P> {
    vec![[r.x_lo, r.y_lo], [r.x_hi, r.y_lo], [r.x_hi, r.y_hi], [r.x_lo, r.y_hi]]
}

fn centroid(v: &[P]) -> P {
    let n = v.len() as f64;
    [v.iter().map(|p| p[0]).sum::<f64>() / n, v.iter().map(|p| p[1]).sum::<f64>() / n]
}

/// The polygon placed at `offset` (rounded to f32).
fn shifted(v: &[P], offset: P) -> Vec<[f32; 2]> {
    v.iter().map(|p| [(p[0] + offset[0]) as f32, (p[1] + offset[1]) as f32]).collect()
}

// ---------------------------------------------------------------------------------------------
// Random convex polygons.

/// A convex polygon around the origin: a regular polygon scaled (aspect down to 1:20, so with
/// sharp vertices) and rotated, or the hull of random points in a disc.
fn shape() -> impl Strategy<Value = Vec<[f32; 2]>> {
    let regular = (3usize..=MAX_VERTICES, 0.2f64..5.0, 0.05f64..1.0, 0.0..TAU, 0.0..TAU).prop_map(
        |(n, r, aspect, rot, phase)| {
            let (s, c) = rot.sin_cos();
            (0..n)
                .map(|k| {
                    let a = phase + TAU * k as f64 / n as f64;
                    let (x, y) = (r * a.cos(), r * aspect * a.sin());
                    [(c * x - s * y) as f32, (s * x + c * y) as f32]
                })
                .collect::<Vec<_>>()
        },
    );
    let cloud = (prop::collection::vec((0.0f64..1.0, 0.0..TAU), 6..48), 0.2f64..5.0).prop_map(|(pts, r)| {
        let pts: Vec<[f32; 2]> =
            pts.iter().map(|&(q, a)| [(r * q.sqrt() * a.cos()) as f32, (r * q.sqrt() * a.sin()) as f32]).collect();
        hull(&pts)
    });
    prop_oneof![regular, cloud]
        .prop_filter("a valid polygon", |v| v.len() <= MAX_VERTICES && ConvexPolygon::new(v).is_ok())
}

/// The translation `t` along `dir` at which `b` (moving) stops meeting `a`, by bisection on
/// the brute-force test, from `b` centred on `a`'s centroid (meeting) to far apart.
fn contact(a: &[P], b: &[P], dir: P) -> (P, f64) {
    let base = {
        let (ca, cb) = (centroid(a), centroid(b));
        [ca[0] - cb[0], ca[1] - cb[1]]
    };
    let at = |t: f64| to_f64(&shifted(b, [base[0] + t * dir[0], base[1] + t * dir[1]]));
    let (mut lo, mut hi) = (0.0, 25.0);
    assert!(intersect(a, &at(lo)) && !intersect(a, &at(hi)));
    // 40 halvings of 25 m: 2.3e-11 m.
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if intersect(a, &at(mid)) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (base, lo)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 20_000,
        max_global_rejects: 200_000,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// Where the brute force finds an intersection the test says "may collide"; where it finds
    /// a distance above SEPARATED_M, or above √2 times the tolerance (plus SQRT2_SLACK_M), the
    /// test says "separated". A third of the placements are random, two thirds within 3e-3 m
    /// (or 3e-4 m) of contact along a random direction.
    #[test]
    fn separating_axes_agree_with_brute_force(
        a in shape(),
        b in shape(),
        mode in 0u8..3,
        phi in 0.0..TAU,
        delta in -3e-3f64..3e-3,
        offset in (-12.0f64..12.0, -12.0f64..12.0),
    ) {
        let (af, bf) = (to_f64(&a), to_f64(&b));
        let placed = if mode == 0 {
            shifted(&bf, [offset.0, offset.1])
        } else {
            let dir = [phi.cos(), phi.sin()];
            let (base, t) = contact(&af, &bf, dir);
            let t = t + if mode == 1 { delta } else { 0.1 * delta };
            shifted(&bf, [base[0] + t * dir[0], base[1] + t * dir[1]])
        };
        let pa = ConvexPolygon::new(&a).unwrap();
        let Ok(pb) = ConvexPolygon::new(&placed) else {
            return Err(TestCaseError::reject("f32 rounding of the translation broke convexity"));
        };
        let pf = to_f64(&placed);
        let (meet, d) = (intersect(&af, &pf), distance(&af, &pf));
        let (ab, ba) = (may_collide(&pa, &pb), may_collide(&pb, &pa));
        prop_assert_eq!(ab, ba, "not symmetric");
        if meet {
            prop_assert!(ab, "intersecting polygons reported separated");
        }
        if d > SEPARATED_M || d > SQRT_2 * CONTACT_TOLERANCE_M + SQRT2_SLACK_M {
            prop_assert!(!ab, "polygons {} m apart reported as may collide", d);
        }
    }
}

fn square(x0: f64, y0: f64, side: f64, rot: f64) -> Vec<[f32; 2]> {
    let (s, c) = rot.sin_cos();
    let h = 0.5 * side;
    [[-h, -h], [h, -h], [h, h], [-h, h]]
        .iter()
        .map(|&[x, y]| [(x0 + c * x - s * y) as f32, (y0 + s * x + c * y) as f32])
        .collect()
}

fn collide(a: &[[f32; 2]], b: &[[f32; 2]]) -> bool {
    may_collide(&ConvexPolygon::new(a).unwrap(), &ConvexPolygon::new(b).unwrap())
}

#[test]
fn touching_and_nearly_touching_polygons_may_collide() {
    let a = square(0.0, 0.0, 2.0, 0.0);
    // Side by side: edge to edge with gaps around the tolerance (f32 spacing near 1 is 1.2e-7).
    for (gap, expected) in
        [(-1e-3, true), (0.0, true), (5e-5, true), (9e-5, true), (1.2e-4, false), (2e-4, false), (1e-2, false)]
    {
        let b = square(2.0 + gap, 0.3, 2.0, 0.0);
        assert_eq!(collide(&a, &b), expected, "axis-aligned, gap {gap}");
        let d = distance(&to_f64(&a), &to_f64(&b));
        assert!(gap <= 0.0 || (d - gap).abs() < 1e-6, "brute force distance {d} for gap {gap}");
    }
    // The same, rotated by 30°: the gap now shows on a rotated edge normal only.
    let rot = PI / 6.0;
    let (s, c) = rot.sin_cos();
    let a = square(0.0, 0.0, 2.0, rot);
    for (gap, expected) in [(0.0, true), (5e-5, true), (2e-4, false), (1e-3, false)] {
        let shift = 2.0 + gap;
        let b = square(c * shift - s * 0.4, s * shift + c * 0.4, 2.0, rot);
        assert_eq!(collide(&a, &b), expected, "rotated, gap {gap}");
    }
    // A vertex touching an edge: a triangle's tip at gap from the square's right edge.
    let a = square(0.0, 0.0, 2.0, 0.0);
    for (gap, expected) in [(0.0, true), (5e-5, true), (2e-4, false)] {
        let x = 1.0 + gap;
        let tri = vec![[x as f32, 0.1], [(x + 3.0) as f32, -1.0], [(x + 3.0) as f32, 1.0]];
        assert_eq!(collide(&a, &tri), expected, "vertex to edge, gap {gap}");
    }
    // Containment and identity.
    assert!(collide(&a, &a));
    assert!(collide(&a, &square(0.1, -0.2, 0.5, 0.3)));
    assert!(collide(&square(0.1, -0.2, 0.5, 0.3), &a));
}

#[test]
fn corners_facing_each_other_show_at_least_the_distance_over_sqrt2() {
    // Squares corner to corner along the diagonal, `d` apart: every candidate axis (edge
    // normals and box axes: x and y) shows `d / √2`. Below √2 times the tolerance "may
    // collide", above it "separated".
    for (d, expected) in [(1.3e-4, true), (1.5e-4, false), (1e-3, false)] {
        let s = d / SQRT_2;
        let a = square(-1.0, -1.0, 2.0, 0.0);
        let b = square(1.0 + s, 1.0 + s, 2.0, 0.0);
        let dist = distance(&to_f64(&a), &to_f64(&b));
        assert!((dist - d).abs() < 1e-6, "{dist} vs {d}");
        assert_eq!(collide(&a, &b), expected, "d = {d}");
    }
    // Needles (half-angle 2°) tip to tip, 1e-3 m apart: their edge normals show only
    // 1e-3 sin 2° = 3.5e-5 m, the box's x axis the whole 1e-3 m.
    for rot in [0.0, 0.3, PI / 4.0, 1.0] {
        let h = 2f64.to_radians().tan() * 5.0;
        let (s, c) = f64::sin_cos(rot);
        let r = |v: [f64; 2]| [(c * v[0] - s * v[1]) as f32, (s * v[0] + c * v[1]) as f32];
        let a = vec![r([-5.0, -h]), r([0.0, 0.0]), r([-5.0, h])];
        let b = vec![r([1e-3, 0.0]), r([5.0, -h]), r([5.0, h])];
        let d = distance(&to_f64(&a), &to_f64(&b));
        assert!((d - 1e-3).abs() < 1e-6, "{d}");
        assert!(!collide(&a, &b), "needles at {rot} rad");
    }
}

// ---------------------------------------------------------------------------------------------
// A participant's occupancy against exact integrations of admissible motions.

/// One step of `s'' = a` with the speed clamped to `[0, vmax]`, exact for constant `a`.
fn step(s: f64, v: f64, a: f64, h: f64, vmax: f64) -> (f64, f64) {
    if a > 0.0 && v < vmax {
        let tau = h.min((vmax - v) / a);
        let s = s + v * tau + 0.5 * a * tau * tau;
        if tau < h { (s + vmax * (h - tau), vmax) } else { (s, v + a * h) }
    } else if a < 0.0 && v > 0.0 {
        let tau = h.min(v / -a);
        let s = s + v * tau + 0.5 * a * tau * tau;
        if tau < h { (s, 0.0) } else { (s, v + a * h) }
    } else {
        (s + v * h, v)
    }
}

/// The distance travelled from speed `v0` under the piecewise-constant accelerations
/// `(duration, a)` (the last held on), sampled at every step and at `t0`, `t1`, for times in
/// `[t0, t1]`.
fn simulate(v0: f64, profile: &[(f64, f64)], vmax: f64, t0: f64, t1: f64) -> Vec<(f64, f64)> {
    let mut breaks: Vec<(f64, f64)> = Vec::new(); // (end time, accel)
    let mut t_end = 0.0;
    for &(d, a) in profile {
        t_end += d;
        breaks.push((t_end, a));
    }
    let (mut t, mut s, mut v) = (0.0f64, 0.0f64, v0);
    let mut out = Vec::new();
    if t0 == 0.0 {
        out.push((0.0, 0.0));
    }
    while t < t1 {
        let seg = breaks.iter().find(|&&(e, _)| e > t);
        let a = seg.map_or(breaks.last().unwrap().1, |&(_, a)| a);
        let mut next = (t + SIM_STEP_S).min(t1);
        if let Some(&(e, _)) = seg {
            next = next.min(e);
        }
        if t < t0 && t0 < next {
            next = t0;
        }
        (s, v) = step(s, v, a, next - t, vmax);
        t = next;
        if t >= t0 {
            out.push((t, s));
        }
    }
    out
}

fn oncoming() -> impl Strategy<Value = Oncoming> {
    (
        (-10.0f64..10.0, 0.0f64..5.0, any::<bool>()),
        (-100.0f64..100.0, 0.0f64..20.0),
        (0.0f64..50.0, 0.0f64..1.0, 0.0f64..1.0),
        (-10.0f64..0.0, 0.0f64..6.0, 0.0f64..6.0),
        0u8..32,
    )
        .prop_map(|((ylo, yw, fwd), (plo, pw), (vmax, f1, f2), (amin, amax, length), special)| {
            let mut speed = (vmax * f1.min(f2), vmax * f1.max(f2));
            let mut accel = (amin, amax);
            if special & 1 != 0 {
                accel.0 = 0.0;
            }
            if special & 2 != 0 {
                accel.1 = 0.0;
            }
            if special & 4 != 0 {
                speed.1 = vmax;
            }
            if special & 8 != 0 {
                speed.0 = 0.0;
            }
            if special & 16 != 0 {
                speed.0 = speed.1;
            }
            Oncoming {
                lane_y: (ylo, ylo + yw),
                direction: if fwd { 1.0 } else { -1.0 },
                position: (plo, plo + pw),
                speed,
                accel,
                speed_max: vmax,
                length,
            }
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2_000, failure_persistence: None, ..ProptestConfig::default() })]

    /// Random admissible motions (initial position and speed in their intervals, piecewise
    /// constant accelerations within the bounds, the speed clamped to [0, speed_max]) stay in
    /// the rectangle at every sample of [t0, t1], the whole car (centre ± length/2) included.
    #[test]
    fn occupancy_encloses_sampled_motions(
        o in oncoming(),
        (t0, dt) in (0.0f64..4.0, 0.0f64..2.0),
        (fp, fv) in (0.0f64..1.0, 0.0f64..1.0),
        ends in 0u8..4,
        segments in prop::collection::vec((0.01f64..1.0, 0.0f64..1.0, 0u8..4), 1..8),
    ) {
        let t1 = t0 + dt;
        let r = o.occupancy(t0, t1).unwrap();
        let pick = |lo: f64, hi: f64, f: f64, end: bool| if end { if f < 0.5 { lo } else { hi } } else { lo + f * (hi - lo) };
        let p0 = pick(o.position.0, o.position.1, fp, ends & 1 != 0);
        let v0 = pick(o.speed.0, o.speed.1, fv, ends & 2 != 0);
        let profile: Vec<(f64, f64)> = segments
            .iter()
            .map(|&(d, f, kind)| (d, match kind { 0 => o.accel.0, 1 => o.accel.1, _ => o.accel.0 + f * (o.accel.1 - o.accel.0) }))
            .collect();
        let samples = simulate(v0, &profile, o.speed_max, t0, t1);
        prop_assert!(!samples.is_empty());
        for (t, s) in samples {
            let x = p0 + o.direction * s;
            let half = 0.5 * o.length;
            prop_assert!(x - half >= r.x_lo && x + half <= r.x_hi, "t = {}: car [{}, {}] outside [{}, {}]", t, x - half, x + half, r.x_lo, r.x_hi);
        }
        prop_assert!(r.y_lo <= o.lane_y.0 && r.y_hi >= o.lane_y.1);
    }

    /// The rectangle's ends are the extreme motions' extents: the car starting at the far end
    /// of its interval at its highest speed and accelerating fully, at t1; the one starting
    /// at the near end at its lowest speed and braking fully, at t0. The lateral sides are the
    /// lane's.
    #[test]
    fn occupancy_ends_are_attained_by_the_extreme_motions(
        o in oncoming(),
        (t0, dt) in (0.0f64..4.0, 0.0f64..2.0),
    ) {
        let t1 = t0 + dt;
        let r = o.occupancy(t0, t1).unwrap();
        let last = |v0: f64, a: f64, t: f64| simulate(v0, &[(t + 1.0, a)], o.speed_max, t, t).last().unwrap().1;
        let far = last(o.speed.1, o.accel.1, t1);
        let near = last(o.speed.0, o.accel.0, t0);
        let half = 0.5 * o.length;
        let (x_lo, x_hi) = if o.direction > 0.0 {
            (o.position.0 + near - half, o.position.1 + far + half)
        } else {
            (o.position.0 - far - half, o.position.1 - near + half)
        };
        prop_assert!((r.x_lo - x_lo).abs() <= ATTAIN_M, "x_lo {} vs {}", r.x_lo, x_lo);
        prop_assert!((r.x_hi - x_hi).abs() <= ATTAIN_M, "x_hi {} vs {}", r.x_hi, x_hi);
        prop_assert!((r.y_lo - o.lane_y.0).abs() <= ATTAIN_M && (r.y_hi - o.lane_y.1).abs() <= ATTAIN_M);
    }
}

#[test]
fn occupancy_closed_form_cases() {
    let base = Oncoming {
        lane_y: (1.75, 5.25),
        direction: -1.0,
        position: (100.0, 102.0),
        speed: (10.0, 20.0),
        accel: (-5.0, 2.0),
        speed_max: 25.0,
        length: 4.0,
    };
    let close = |a: f64, b: f64| (a - b).abs() <= ATTAIN_M;
    // t in [1, 4]: braking from 10 at 5 stops at t = 2 after 10 m; accelerating from 20 at 2
    // reaches 25 at t = 2.5 (45 + 6.25 m) then holds: s_max(4) = 56.25 + 37.5 = 93.75.
    let r = base.occupancy(1.0, 4.0).unwrap();
    assert!(close(r.x_lo, 100.0 - 93.75 - 2.0), "{r:?}");
    assert!(close(r.x_hi, 102.0 - 7.5 + 2.0), "{r:?}"); // s_min(1) = 10 - 2.5
    let r = base.occupancy(3.0, 3.0).unwrap();
    assert!(close(r.x_hi, 102.0 - 10.0 + 2.0), "stopped: {r:?}");
    // Constant speed, forwards.
    let steady = Oncoming { direction: 1.0, speed: (15.0, 15.0), accel: (0.0, 0.0), ..base };
    let r = steady.occupancy(0.5, 1.5).unwrap();
    assert!(close(r.x_lo, 100.0 + 7.5 - 2.0) && close(r.x_hi, 102.0 + 22.5 + 2.0), "{r:?}");
    // The rectangle is an outward enclosure: strictly wider than the exact values.
    assert!(r.x_lo < 100.0 + 7.5 - 2.0 && r.x_hi > 102.0 + 22.5 + 2.0);
    assert!(r.y_lo < 1.75 && r.y_hi > 5.25);
}

// ---------------------------------------------------------------------------------------------
// first_conflict against brute force in the road frame.

struct Owned {
    times: Vec<f64>,
    vertices: Vec<[f32; 2]>,
    offsets: Vec<u32>,
}

impl Owned {
    fn new(times: Vec<f64>, polygons: &[Vec<[f32; 2]>]) -> Self {
        let mut offsets = vec![0u32];
        let mut vertices = Vec::new();
        for p in polygons {
            vertices.extend_from_slice(p);
            offsets.push(vertices.len() as u32);
        }
        Self { times, vertices, offsets }
    }
    fn maneuver(&self) -> SliceManeuver<'_> {
        SliceManeuver::new(&self.times, &self.vertices, &self.offsets).unwrap()
    }
}

/// The test's own rigid transform, maneuver frame to road frame.
fn place(v: &[[f32; 2]], pose: &Pose) -> Vec<P> {
    let (s, c) = pose.heading.sin_cos();
    v.iter()
        .map(|p| {
            let (x, y) = (f64::from(p[0]), f64::from(p[1]));
            [pose.x + c * x - s * y, pose.y + s * x + c * y]
        })
        .collect()
}

const WIDE: Road = Road { y_min: -1e4, y_max: 1e4 };

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 5_000,
        max_global_rejects: 100_000,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// The road verdict is the first interval with a vertex whose road-frame y is not inside
    /// [y_min, y_max] by more than the tolerance, computed vertex by vertex.
    #[test]
    fn the_road_check_agrees_with_brute_force(
        polygons in prop::collection::vec((shape(), (-10.0f64..10.0, -3.0f64..3.0)), 1..5),
        pose in (-50.0f64..50.0, -5.0f64..5.0, -PI..PI),
        margins in ((-3e-3f64..3e-3, -3e-3f64..3e-3), 0u8..3, (-2.0f64..2.0, -2.0f64..2.0)),
    ) {
        let pose = Pose { x: pose.0, y: pose.1, heading: pose.2 };
        let polygons: Vec<Vec<[f32; 2]>> =
            polygons.iter().map(|(v, o)| shifted(&to_f64(v), [o.0, o.1])).collect();
        if polygons.iter().any(|p| ConvexPolygon::new(p).is_err()) {
            return Err(TestCaseError::reject("f32 rounding of the translation broke convexity"));
        }
        let extents: Vec<(f64, f64)> = polygons
            .iter()
            .map(|p| place(p, &pose).iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| (lo.min(q[1]), hi.max(q[1]))))
            .collect();
        let lo = extents.iter().map(|e| e.0).fold(f64::INFINITY, f64::min);
        let hi = extents.iter().map(|e| e.1).fold(f64::NEG_INFINITY, f64::max);
        let ((d0, d1), mode, (w0, w1)) = margins;
        let (y_min, y_max) = match mode {
            0 => (lo + d0 - CONTACT_TOLERANCE_M, hi + d1 + CONTACT_TOLERANCE_M),
            1 => (lo + w0, hi + w1),
            _ => (lo + 0.1 * d0 - CONTACT_TOLERANCE_M, hi + 0.1 * d1 + CONTACT_TOLERANCE_M),
        };
        prop_assume!(y_min <= y_max);
        let road = Road { y_min, y_max };
        let mut expected = Verdict::Safe;
        let times: Vec<f64> = (0..=polygons.len()).map(|k| 0.01 * k as f64).collect();
        let margins: Vec<f64> = extents.iter().map(|&(plo, phi)| (plo - y_min).min(y_max - phi)).collect();
        prop_assume!(margins.iter().all(|m| (m - CONTACT_TOLERANCE_M).abs() > ROAD_ROUNDING_M));
        for (k, &margin) in margins.iter().enumerate() {
            if margin <= CONTACT_TOLERANCE_M {
                expected = Verdict::Conflict { interval: k, t0: times[k], t1: times[k + 1], cause: Cause::Road };
                break;
            }
        }
        let owned = Owned::new(times, &polygons);
        prop_assert_eq!(first_conflict(&owned.maneuver(), &pose, &[], &road).unwrap(), expected);
        // Road::may_leave, polygon by polygon.
        let frame = pose.transform().unwrap();
        for (p, &margin) in polygons.iter().zip(&margins) {
            let leaves = margin <= CONTACT_TOLERANCE_M;
            prop_assert_eq!(road.may_leave(&frame, &ConvexPolygon::new(p).unwrap()).unwrap(), leaves);
        }
    }

    /// Against one participant: where the polygon, placed by the test's own transform,
    /// intersects the participant's rectangle (brute force) the verdict is a conflict with
    /// it; where their brute-force distance is above SEPARATED_M it is safe. Placements are
    /// random or within 3e-3 m of contact.
    #[test]
    fn the_participant_check_agrees_with_brute_force(
        a in shape(),
        o in oncoming(),
        (t0, dt) in (0.0f64..4.0, 0.0f64..0.5),
        heading in -PI..PI,
        mode in 0u8..3,
        phi in 0.0..TAU,
        delta in -3e-3f64..3e-3,
        offset in (-30.0f64..30.0, -10.0f64..10.0),
    ) {
        let t1 = t0 + dt;
        let r = o.occupancy(t0, t1).unwrap();
        let rect = rect_corners(&r);
        let centre = [0.5 * (r.x_lo + r.x_hi), 0.5 * (r.y_lo + r.y_hi)];
        let at = |t: f64, dir: P| {
            let pose = Pose { x: 0.0, y: 0.0, heading };
            let c = centroid(&place(&a, &pose));
            Pose { x: centre[0] - c[0] + t * dir[0], y: centre[1] - c[1] + t * dir[1], heading }
        };
        let pose = if mode == 0 {
            at(1.0, [offset.0, offset.1])
        } else {
            let dir = [phi.cos(), phi.sin()];
            let (mut lo, mut hi) = (0.0, 1000.0);
            prop_assert!(intersect(&place(&a, &at(lo, dir)), &rect) && !intersect(&place(&a, &at(hi, dir)), &rect));
            for _ in 0..50 {
                let mid = 0.5 * (lo + hi);
                if intersect(&place(&a, &at(mid, dir)), &rect) { lo = mid } else { hi = mid }
            }
            at(lo + if mode == 1 { delta } else { 0.1 * delta }, dir)
        };
        let placed = place(&a, &pose);
        let (meet, d) = (intersect(&placed, &rect), distance(&placed, &rect));
        let owned = Owned::new(vec![t0, t1], std::slice::from_ref(&a));
        let verdict = first_conflict(&owned.maneuver(), &pose, &[o], &WIDE).unwrap();
        let conflict = Verdict::Conflict { interval: 0, t0, t1, cause: Cause::Other(0) };
        if meet {
            prop_assert_eq!(verdict, conflict, "intersecting, reported safe");
        }
        if d > SEPARATED_M || d > SQRT_2 * CONTACT_TOLERANCE_M + SQRT2_SLACK_M {
            prop_assert_eq!(verdict, Verdict::Safe, "{} m apart, reported a conflict", d);
        }
        // The stored-bounds path answers the same.
        let bounds = [ConvexPolygon::new(&a).unwrap().bounds()];
        let with = owned.maneuver().with_bounds(&bounds).unwrap();
        prop_assert_eq!(first_conflict(&with, &pose, &[o], &WIDE).unwrap(), verdict);
    }

    /// to_maneuver inverts to_road, and to_road is the test's own formula.
    #[test]
    fn the_pose_transform_round_trips(
        pose in (-MAX_COORD_M..MAX_COORD_M, -MAX_COORD_M..MAX_COORD_M, -10.0f64..10.0),
        p in (-2e6f64..2e6, -2e6f64..2e6),
        small in any::<bool>(),
    ) {
        let pose = if small { Pose { x: pose.0 * 1e-5, y: pose.1 * 1e-5, heading: pose.2 } } else { Pose { x: pose.0, y: pose.1, heading: pose.2 } };
        let p = if small { [p.0 * 1e-5, p.1 * 1e-5] } else { [p.0, p.1] };
        let f = pose.transform().unwrap();
        let scale = 1.0 + p[0].abs().max(p[1].abs()) + pose.x.abs().max(pose.y.abs());
        let q = f.to_road(p).unwrap();
        let (s, c) = pose.heading.sin_cos();
        let own = [pose.x + c * p[0] - s * p[1], pose.y + s * p[0] + c * p[1]];
        prop_assert!((q[0] - own[0]).abs() <= TRANSFORM_REL * scale && (q[1] - own[1]).abs() <= TRANSFORM_REL * scale);
        let back = f.to_maneuver(q).unwrap();
        prop_assert!((back[0] - p[0]).abs() <= TRANSFORM_REL * scale && (back[1] - p[1]).abs() <= TRANSFORM_REL * scale, "{:?} -> {:?} -> {:?}", p, q, back);
        // The maneuver's heading is the pose's: a step along the maneuver's x moves along heading.
        let ahead = f.to_road([1.0, 0.0]).unwrap();
        let origin = f.to_road([0.0, 0.0]).unwrap();
        prop_assert!(((ahead[0] - origin[0]) - c).abs() <= TRANSFORM_REL * scale && ((ahead[1] - origin[1]) - s).abs() <= TRANSFORM_REL * scale);
    }
}

// ---------------------------------------------------------------------------------------------
// A 400-interval scenario: the ego drives straight at 20 m/s in its lane for 4 s, its
// occupancy a 32-gon (an ellipse growing with the uncertainty); a participant comes the other
// way in the adjacent lane.

fn ego_polygons(n: usize) -> Vec<Vec<[f32; 2]>> {
    (0..n)
        .map(|k| {
            let t = 0.01 * (k as f64 + 0.5);
            let (rx, ry) = (2.25 + 0.1 + 0.002 * k as f64, 0.9 + 0.0005 * k as f64);
            (0..32)
                .map(|i| {
                    let a = TAU * i as f64 / 32.0;
                    [(20.0 * t + rx * a.cos()) as f32, (ry * a.sin()) as f32]
                })
                .collect()
        })
        .collect()
}

fn scenario() -> (Owned, Oncoming, Road) {
    let polygons = ego_polygons(400);
    let times: Vec<f64> = (0..=400).map(|k| 0.01 * k as f64).collect();
    let other = Oncoming {
        lane_y: (1.75, 5.25),
        direction: -1.0,
        position: (120.0, 125.0),
        speed: (18.0, 22.0),
        accel: (-8.0, 2.0),
        speed_max: 30.0,
        length: 4.5,
    };
    (Owned::new(times, &polygons), other, Road { y_min: -1.75, y_max: 5.25 })
}

#[test]
fn the_scenario_verdicts() {
    let (owned, other, road) = scenario();
    let m = owned.maneuver();
    let pose = Pose { x: 0.0, y: 0.0, heading: 0.0 };
    assert_eq!(first_conflict(&m, &pose, &[other], &road).unwrap(), Verdict::Safe);
    // Drifting left into the other lane: the first conflict is with the participant.
    let left = Pose { heading: 0.03, ..pose };
    let v = first_conflict(&m, &left, &[other], &road).unwrap();
    let Verdict::Conflict { interval, t0, t1, cause } = v else { panic!("{v:?}") };
    assert_eq!(cause, Cause::Other(0));
    assert!(interval > 0 && interval < 400 && t0 == 0.01 * interval as f64 && t1 > t0, "{v:?}");
    // Without the participant, the same drift leaves the road later.
    let v = first_conflict(&m, &Pose { heading: 0.06, ..pose }, &[], &road).unwrap();
    assert!(matches!(v, Verdict::Conflict { cause: Cause::Road, .. }), "{v:?}");
    // Drifting right leaves the road; the road comes before a participant in the same interval.
    let v = first_conflict(&m, &Pose { y: -0.9, ..pose }, &[other], &road).unwrap();
    assert!(matches!(v, Verdict::Conflict { interval: 0, cause: Cause::Road, .. }), "{v:?}");
    // Participants in order: a second one overlapping from the start is reported by index,
    // after an earlier participant whose conflict comes in the same interval.
    let here = Oncoming {
        lane_y: (-1.0, 1.0),
        direction: 1.0,
        position: (0.0, 0.0),
        speed: (0.0, 0.0),
        accel: (0.0, 0.0),
        speed_max: 0.0,
        length: 1.0,
    };
    let v = first_conflict(&m, &pose, &[other, here], &road).unwrap();
    assert!(matches!(v, Verdict::Conflict { interval: 0, cause: Cause::Other(1), .. }), "{v:?}");
    let v = first_conflict(&m, &pose, &[here, here], &road).unwrap();
    assert!(matches!(v, Verdict::Conflict { interval: 0, cause: Cause::Other(0), .. }), "{v:?}");
}

#[test]
fn the_check_counts_near_contact_as_conflict() {
    // A 2 m square ego, and a stationary 0.2 m participant at `gap` from it (its rectangle is
    // widened outward by about 1e-9 m).
    let sq = square(0.0, 0.0, 2.0, 0.0);
    let owned = Owned::new(vec![0.0, 0.1], std::slice::from_ref(&sq));
    let m = owned.maneuver();
    let still = |x: f64, y: f64| Oncoming {
        lane_y: (y, y + 0.2),
        direction: 1.0,
        position: (x + 0.1, x + 0.1),
        speed: (0.0, 0.0),
        accel: (0.0, 0.0),
        speed_max: 0.0,
        length: 0.2,
    };
    let cases = [(0.0, true), (5e-5, true), (9e-5, true), (1.2e-4, false), (2e-4, false)];
    // Aligned: to the right of the square (a box and road-axis gap).
    let pose = Pose { x: 0.0, y: 0.0, heading: 0.0 };
    for (gap, conflict) in cases {
        let v = first_conflict(&m, &pose, &[still(1.0 + gap, -0.1)], &WIDE).unwrap();
        assert_eq!(v != Verdict::Safe, conflict, "aligned, gap {gap}: {v:?}");
    }
    // The square turned by 45°: its upper-right edge (normal (1, 1)/√2, at distance 1 from its
    // centre) faces the participant's lower-left corner, so only that edge normal shows the gap.
    let pose = Pose { x: 0.0, y: 0.0, heading: PI / 4.0 };
    for (gap, conflict) in cases {
        let c = (1.0 + gap) / SQRT_2;
        let v = first_conflict(&m, &pose, &[still(c, c)], &WIDE).unwrap();
        assert_eq!(v != Verdict::Safe, conflict, "diagonal, gap {gap}: {v:?}");
    }
    // The road: a vertex at `gap` inside either edge.
    let pose = Pose { x: 0.0, y: 0.0, heading: 0.0 };
    for (gap, conflict) in cases {
        for road in [Road { y_min: -1.0 - gap, y_max: 10.0 }, Road { y_min: -10.0, y_max: 1.0 + gap }] {
            let v = first_conflict(&m, &pose, &[], &road).unwrap();
            assert_eq!(v != Verdict::Safe, conflict, "road {road:?}: {v:?}");
        }
    }
}

#[test]
fn first_safe_takes_the_first_safe_maneuver_in_order() {
    let (owned, other, road) = scenario();
    let straight = owned.maneuver();
    // A maneuver that starts off the road.
    let off: Vec<Vec<[f32; 2]>> =
        ego_polygons(3).iter().map(|p| p.iter().map(|v| [v[0], v[1] - 1.5]).collect()).collect();
    let off = Owned::new(vec![0.0, 0.01, 0.02, 0.03], &off);
    let off = off.maneuver();
    let pose = Pose { x: 0.0, y: 0.0, heading: 0.0 };
    assert_eq!(first_safe(&[off, straight, straight], &pose, &[other], &road).unwrap(), Some(1));
    assert_eq!(first_safe(&[straight, off], &pose, &[other], &road).unwrap(), Some(0));
    assert_eq!(first_safe(&[off, off], &pose, &[other], &road).unwrap(), None);
    assert_eq!(first_safe::<SliceManeuver<'_>>(&[], &pose, &[other], &road).unwrap(), None);
    // Invalid shared inputs are an error even with an empty library.
    let nan = Pose { x: f64::NAN, ..pose };
    assert_eq!(first_safe::<SliceManeuver<'_>>(&[], &nan, &[other], &road), Err(OccupancyError::Pose));
    assert_eq!(
        first_safe(&[off, straight], &pose, &[other], &Road { y_min: 1.0, y_max: 0.0 }),
        Err(OccupancyError::Road)
    );
}

#[test]
fn first_conflict_allocates_nothing() {
    let (owned, other, road) = scenario();
    let bounds: Vec<Rect> = (0..400).map(|k| owned.maneuver().interval(k).unwrap().2.bounds()).collect();
    let plain = owned.maneuver();
    let with = owned.maneuver().with_bounds(&bounds).unwrap();
    let others = [other, Oncoming { lane_y: (-1.75, 1.75), direction: 1.0, position: (60.0, 62.0), ..other }];
    COUNTED.with(|c| c.set(true));
    let before = allocations();
    let (mut safe, mut conflicts) = (0usize, 0usize);
    for i in 0..300 {
        let pose = Pose { x: 0.0, y: 0.0, heading: 0.02 * ((i % 7) as f64 - 3.0) };
        for m in [&plain, &with] {
            match first_conflict(m, &pose, &others[..i % 3], &road).unwrap() {
                Verdict::Safe => safe += 1,
                Verdict::Conflict { .. } => conflicts += 1,
            }
        }
        let lib = [plain, with];
        conflicts += first_safe(&lib, &pose, &others[..1], &road).unwrap().unwrap_or(0);
        if first_conflict(&plain, &Pose { heading: f64::NAN, ..pose }, &others, &road).is_ok() {
            safe += 1000;
        }
    }
    let after = allocations();
    assert_eq!(after, before, "the occupancy check allocated {} times", after - before);
    assert!(safe > 0 && conflicts > 0, "both verdicts exercised: {safe} {conflicts}");
    // The counter does see allocations.
    let probe = std::hint::black_box(vec![1u8; 16]);
    assert!(allocations() > after);
    drop(probe);
}

// ---------------------------------------------------------------------------------------------
// Invalid inputs: errors, never a verdict.

#[test]
fn invalid_polygons_are_refused() {
    let sq: Vec<[f32; 2]> = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    assert!(ConvexPolygon::new(&sq).is_ok());
    let with = |i: usize, c: usize, v: f32| {
        let mut p = sq.clone();
        p[i][c] = v;
        ConvexPolygon::new(&p).map(|_| ())
    };
    for i in 0..4 {
        for c in 0..2 {
            assert_eq!(with(i, c, f32::NAN), Err(PolygonError::NonFinite));
            assert_eq!(with(i, c, f32::INFINITY), Err(PolygonError::NonFinite));
            assert_eq!(with(i, c, f32::NEG_INFINITY), Err(PolygonError::NonFinite));
            assert_eq!(with(i, c, 2e6), Err(PolygonError::OutOfRange));
        }
    }
    let err = |p: &[[f32; 2]]| ConvexPolygon::new(p).map(|_| ()).unwrap_err();
    assert_eq!(err(&sq[..2]), PolygonError::TooFewVertices(2));
    assert_eq!(err(&[]), PolygonError::TooFewVertices(0));
    let many: Vec<[f32; 2]> = (0..MAX_VERTICES + 1)
        .map(|k| {
            let a = TAU * k as f64 / (MAX_VERTICES + 1) as f64;
            [a.cos() as f32, a.sin() as f32]
        })
        .collect();
    assert_eq!(err(&many), PolygonError::TooManyVertices(MAX_VERTICES + 1));
    let max: Vec<[f32; 2]> = (0..MAX_VERTICES)
        .map(|k| {
            let a = TAU * k as f64 / MAX_VERTICES as f64;
            [(10.0 * a.cos()) as f32, (10.0 * a.sin()) as f32]
        })
        .collect();
    assert!(ConvexPolygon::new(&max).is_ok(), "a regular 64-gon is accepted");
    let cw: Vec<[f32; 2]> = sq.iter().rev().copied().collect();
    assert_eq!(err(&cw), PolygonError::Clockwise);
    // A dart (reflex vertex), a repeated vertex, a straight angle, a pentagram, a line.
    assert_eq!(err(&[[0.0, 0.0], [2.0, 1.0], [0.0, 2.0], [0.5, 1.0]]), PolygonError::NotConvex);
    assert_eq!(err(&[[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), PolygonError::NotConvex);
    assert_eq!(err(&[[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), PolygonError::NotConvex);
    let star: Vec<[f32; 2]> = (0..5)
        .map(|k| {
            let a = TAU * (2 * k) as f64 / 5.0;
            [a.cos() as f32, a.sin() as f32]
        })
        .collect();
    assert_eq!(err(&star), PolygonError::NotConvex);
    assert_eq!(err(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), PolygonError::Degenerate);
}

#[test]
fn invalid_maneuver_layouts_are_refused() {
    let sq: Vec<[f32; 2]> = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let v: Vec<[f32; 2]> = sq.iter().chain(sq.iter()).copied().collect();
    assert!(SliceManeuver::new(&[0.0, 0.1, 0.2], &v, &[0, 4, 8]).is_ok());
    assert_eq!(SliceManeuver::new(&[0.0, 0.2, 0.1], &v, &[0, 4, 8]).err(), Some(OccupancyError::Time { interval: 1 }));
    assert_eq!(
        SliceManeuver::new(&[0.0, f64::NAN, 0.2], &v, &[0, 4, 8]).err(),
        Some(OccupancyError::Time { interval: 0 })
    );
    assert_eq!(SliceManeuver::new(&[-0.1, 0.1, 0.2], &v, &[0, 4, 8]).err(), Some(OccupancyError::Time { interval: 0 }));
    assert_eq!(
        SliceManeuver::new(&[0.0, 0.1, MAX_TIME_S * 2.0], &v, &[0, 4, 8]).err(),
        Some(OccupancyError::Time { interval: 1 })
    );
    assert_eq!(SliceManeuver::new(&[0.0], &v, &[0]).err(), Some(OccupancyError::Empty));
    assert!(matches!(SliceManeuver::new(&[0.0, 0.1, 0.2], &v, &[0, 4]), Err(OccupancyError::Layout(_))));
    assert!(matches!(SliceManeuver::new(&[0.0, 0.1, 0.2], &v, &[0, 4, 7]), Err(OccupancyError::Layout(_))));
    assert!(matches!(SliceManeuver::new(&[0.0, 0.1, 0.2], &v, &[1, 4, 8]), Err(OccupancyError::Layout(_))));
    assert!(matches!(SliceManeuver::new(&[0.0, 0.1, 0.2], &v, &[0, 9, 8]), Err(OccupancyError::Layout(_))));
    let mut bad = v.clone();
    bad[6][0] = f32::NAN;
    assert_eq!(
        SliceManeuver::new(&[0.0, 0.1, 0.2], &bad, &[0, 4, 8]).err(),
        Some(OccupancyError::Polygon { interval: 1, error: PolygonError::NonFinite })
    );
    let m = SliceManeuver::new(&[0.0, 0.1, 0.2], &v, &[0, 4, 8]).unwrap();
    let b = ConvexPolygon::new(&sq).unwrap().bounds();
    assert!(m.with_bounds(&[b, b]).is_ok());
    assert!(matches!(m.with_bounds(&[b]), Err(OccupancyError::Layout(_))));
    assert!(matches!(m.with_bounds(&[b, Rect { x_hi: 2.0, ..b }]), Err(OccupancyError::Layout(_))));
}

/// One interval of a [`Raw`] maneuver: times, vertices and an optional stored box.
type RawInterval = (f64, f64, Vec<[f32; 2]>, Option<Rect>);

/// A maneuver that hands out whatever it holds, bypassing validation.
struct Raw {
    intervals: Vec<RawInterval>,
    count: usize,
}

impl Maneuver for Raw {
    fn intervals(&self) -> usize {
        self.count
    }
    fn interval(&self, k: usize) -> Option<(f64, f64, ConvexPolygon<'_>)> {
        let (t0, t1, v, b) = self.intervals.get(k)?;
        let p = match b {
            Some(b) => ConvexPolygon::from_validated(v, *b),
            None => ConvexPolygon::from_validated_vertices(v),
        };
        Some((*t0, *t1, p))
    }
}

#[test]
fn invalid_intervals_are_errors() {
    let sq: Vec<[f32; 2]> = vec![[0.0, -0.5], [1.0, -0.5], [1.0, 0.5], [0.0, 0.5]];
    let pose = Pose { x: 0.0, y: 0.0, heading: 0.0 };
    let near = Oncoming {
        lane_y: (-0.5, 0.5),
        direction: 1.0,
        position: (3.0, 3.0),
        speed: (0.0, 0.0),
        accel: (0.0, 0.0),
        speed_max: 0.0,
        length: 1.0,
    };
    let run = |intervals: Vec<RawInterval>| {
        let count = intervals.len();
        first_conflict(&Raw { intervals, count }, &pose, &[near], &WIDE)
    };
    assert_eq!(run(vec![(0.0, 0.1, sq.clone(), None)]), Ok(Verdict::Safe));
    assert_eq!(run(vec![]), Err(OccupancyError::Empty));
    assert_eq!(
        run(vec![(0.0, 0.1, sq.clone(), None), (0.2, 0.1, sq.clone(), None)]),
        Err(OccupancyError::Time { interval: 1 })
    );
    for t in [f64::NAN, f64::INFINITY, -1.0, MAX_TIME_S + 1.0] {
        assert!(matches!(run(vec![(0.0, t, sq.clone(), None)]), Err(OccupancyError::Time { interval: 0 })), "t1 = {t}");
        assert!(run(vec![(t, 0.1, sq.clone(), None)]).is_err(), "t0 = {t}");
    }
    // A NaN or infinite vertex, through the computed box.
    for v in [f32::NAN, f32::INFINITY] {
        let mut p = sq.clone();
        p[2][1] = v;
        assert!(matches!(run(vec![(0.0, 0.1, p, None)]), Err(OccupancyError::Polygon { interval: 0, .. })), "{v}");
    }
    // A stored box that is NaN, reversed or beyond range.
    let b = ConvexPolygon::new(&sq).unwrap().bounds();
    for bad in [Rect { x_lo: f64::NAN, ..b }, Rect { y_hi: -1.0, ..b }, Rect { x_hi: 2.0 * MAX_COORD_M, ..b }] {
        assert!(matches!(
            run(vec![(0.0, 0.1, sq.clone(), Some(bad))]),
            Err(OccupancyError::Polygon { interval: 0, .. })
        ));
    }
    // A NaN vertex behind a finite stored box, read by the exact pass near the participant.
    let mut p = sq.clone();
    p[1][0] = f32::NAN;
    let close = Oncoming { position: (1.2, 1.2), ..near };
    let raw = Raw { intervals: vec![(0.0, 0.1, p, Some(b))], count: 1 };
    assert!(matches!(first_conflict(&raw, &pose, &[close], &WIDE), Err(OccupancyError::Polygon { interval: 0, .. })));
    // Too few or too many vertices.
    assert!(run(vec![(0.0, 0.1, sq[..2].to_vec(), None)]).is_err());
    let many: Vec<[f32; 2]> = (0..65).map(|k| [(k as f32 * 0.1).cos(), (k as f32 * 0.1).sin()]).collect();
    assert!(run(vec![(0.0, 0.1, many, None)]).is_err());
    // An interval the maneuver does not have.
    let raw = Raw { intervals: vec![(0.0, 0.1, sq.clone(), None)], count: 2 };
    assert_eq!(first_conflict(&raw, &pose, &[near], &WIDE), Err(OccupancyError::MissingInterval(1)));
    // Oncoming::occupancy refuses bad times.
    for (t0, t1) in [(0.2, 0.1), (f64::NAN, 0.1), (0.0, f64::INFINITY), (-0.1, 0.0), (0.0, MAX_TIME_S * 2.0)] {
        assert!(near.occupancy(t0, t1).is_err(), "{t0} {t1}");
    }
}

/// The scalar inputs of a check: pose (3), road (2), one participant (11).
fn with_scalar(pose: &mut Pose, road: &mut Road, o: &mut Oncoming, slot: usize, v: f64) {
    let target = match slot {
        0 => &mut pose.x,
        1 => &mut pose.y,
        2 => &mut pose.heading,
        3 => &mut road.y_min,
        4 => &mut road.y_max,
        5 => &mut o.lane_y.0,
        6 => &mut o.lane_y.1,
        7 => &mut o.direction,
        8 => &mut o.position.0,
        9 => &mut o.position.1,
        10 => &mut o.speed.0,
        11 => &mut o.speed.1,
        12 => &mut o.accel.0,
        13 => &mut o.accel.1,
        14 => &mut o.speed_max,
        _ => &mut o.length,
    };
    *target = v;
}

#[test]
fn non_finite_and_out_of_range_inputs_are_errors() {
    let (owned, other, road) = scenario();
    let m = owned.maneuver();
    let pose = Pose { x: 0.0, y: 0.0, heading: 0.0 };
    assert_eq!(first_conflict(&m, &pose, &[other], &road), Ok(Verdict::Safe));
    for slot in 0..16 {
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (mut p, mut r, mut o) = (pose, road, other);
            with_scalar(&mut p, &mut r, &mut o, slot, v);
            let got = first_conflict(&m, &p, &[other, o], &r);
            assert!(got.is_err(), "slot {slot} = {v}: {got:?}");
            assert!(first_safe(&[m], &p, &[o], &r).is_err(), "slot {slot} = {v}");
        }
    }
    let check = |o: Oncoming| first_conflict(&m, &pose, &[other, o], &road);
    let refused = |o: Oncoming| matches!(check(o), Err(OccupancyError::Participant { index: 1, .. }));
    assert!(refused(Oncoming { direction: 0.5, ..other }));
    assert!(refused(Oncoming { direction: 0.0, ..other }));
    assert!(refused(Oncoming { speed: (20.0, 18.0), ..other }));
    assert!(refused(Oncoming { speed: (-1.0, 18.0), ..other }));
    assert!(refused(Oncoming { speed: (18.0, 31.0), ..other }));
    assert!(refused(Oncoming { accel: (0.5, 2.0), ..other }));
    assert!(refused(Oncoming { accel: (-8.0, -0.5), ..other }));
    assert!(refused(Oncoming { accel: (-2e3, 2.0), ..other }));
    assert!(refused(Oncoming { length: -1.0, ..other }));
    assert!(refused(Oncoming { lane_y: (5.0, 1.0), ..other }));
    assert!(refused(Oncoming { position: (5.0, 1.0), ..other }));
    assert!(refused(Oncoming { position: (0.0, 2.0 * MAX_COORD_M), ..other }));
    assert!(refused(Oncoming { speed_max: 2e3, speed: (0.0, 2e3), ..other }));
    assert_eq!(first_conflict(&m, &Pose { x: 2.0 * MAX_COORD_M, ..pose }, &[other], &road), Err(OccupancyError::Pose));
    assert_eq!(first_conflict(&m, &pose, &[other], &Road { y_min: 1.0, y_max: -1.0 }), Err(OccupancyError::Road));
    let f = pose.transform().unwrap();
    assert_eq!(f.to_road([f64::NAN, 0.0]), Err(OccupancyError::Point));
    assert_eq!(f.to_maneuver([0.0, f64::INFINITY]), Err(OccupancyError::Point));
    let diagonal = Pose { heading: PI / 4.0, ..pose }.transform().unwrap();
    assert_eq!(diagonal.to_road([f64::MAX, f64::MAX]), Err(OccupancyError::Point), "an image that overflows");
}

/// The scenario, built once for the property below.
static SCENARIO: std::sync::OnceLock<(Owned, Oncoming, Road)> = std::sync::OnceLock::new();

/// An [`Owned`] maneuver's slices handed out without validation.
struct Unvalidated<'a>(&'a Owned);

impl Maneuver for Unvalidated<'_> {
    fn intervals(&self) -> usize {
        self.0.times.len() - 1
    }
    fn interval(&self, k: usize) -> Option<(f64, f64, ConvexPolygon<'_>)> {
        let o = &self.0;
        let v = &o.vertices[o.offsets[k] as usize..o.offsets[k + 1] as usize];
        Some((o.times[k], o.times[k + 1], ConvexPolygon::from_validated_vertices(v)))
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, failure_persistence: None, ..ProptestConfig::default() })]

    /// A NaN or infinity in any scalar input of a safe check, or in any vertex coordinate or
    /// time of its maneuver, gives an error (never a verdict).
    #[test]
    fn a_non_finite_number_anywhere_is_an_error(
        slot in 0usize..16,
        vertex in (0usize..400 * 32, 0usize..2),
        time in 0usize..401,
        which in 0u8..3,
        kind in 0u8..3,
    ) {
        let v = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][kind as usize];
        let (base, other, road) = SCENARIO.get_or_init(scenario);
        let (mut other, mut road) = (*other, *road);
        let mut owned = Owned { times: base.times.clone(), vertices: base.vertices.clone(), offsets: base.offsets.clone() };
        let mut pose = Pose { x: 0.0, y: 0.0, heading: 0.0 };
        match which {
            0 => with_scalar(&mut pose, &mut road, &mut other, slot, v),
            1 => owned.vertices[vertex.0][vertex.1] = v as f32,
            _ => owned.times[time] = v,
        }
        match SliceManeuver::new(&owned.times, &owned.vertices, &owned.offsets) {
            Err(_) => prop_assert!(which != 0),
            Ok(m) => {
                prop_assert_eq!(which, 0);
                prop_assert!(first_conflict(&m, &pose, &[other], &road).is_err());
            }
        }
        // Through an unvalidated maneuver the check itself refuses it.
        let raw = Unvalidated(&owned);
        prop_assert!(first_conflict(&raw, &pose, &[other], &road).is_err());
    }
}
