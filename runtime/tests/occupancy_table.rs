//! Occupancy tables (kind 5) through `OccupancyTable`: a synthetic table built with
//! `TableBuilder` reads back every number it was built from; `first_conflict` over the table
//! answers what it answers over a `SliceManeuver` of the same data; `interval_at` against the
//! test's own node formula; one refused table per validation rule, each with its variant; zero
//! allocations; and `ConvexPolygon::signed_distance` against a brute force.

use proptest::prelude::*;
use reachtab_runtime::occupancy::{
    Cause, ConvexPolygon, MAX_TIME_S, MAX_VERTICES, Maneuver, OCCUPANCY_PARAMS, OccupancyTable, OccupancyTableError,
    Oncoming, PolygonError, Pose, Rect, Road, SliceManeuver, TableParams, Verdict, first_conflict, first_safe,
};
use reachtab_tables::{AlignedBytes, Axis, SectionKind, Table, TableBuilder, TableKind};
use std::f64::consts::{PI, TAU};

// The counting allocator and brute-force geometry (`common/mod.rs`).
mod common;
use common::{COUNTED, P, allocations, hull, segment_distance};

// ---------------------------------------------------------------------------------------------
// A small deterministic generator (SplitMix64), so that the comparisons can count what they saw.

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `[lo, hi)`.
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

// ---------------------------------------------------------------------------------------------
// The synthetic table, its data held by the test.

#[derive(Clone, Debug)]
struct Spec {
    kind: TableKind,
    axes: Vec<Axis>,
    model_id: u32,
    params: Vec<f64>,
    reference: Vec<[f64; 6]>,
    vertices: Vec<[f32; 2]>,
    offsets: Vec<u32>,
    bounds: Vec<[f32; 4]>,
    centers: Vec<[f64; 6]>,
    generators: Vec<[f64; 6]>,
    zonotope_offsets: Vec<u32>,
}

/// The extremes of the vertices, `[x_lo, x_hi, y_lo, y_hi]`.
fn box_of(v: &[[f32; 2]]) -> [f32; 4] {
    let mut b = [f32::INFINITY, f32::NEG_INFINITY, f32::INFINITY, f32::NEG_INFINITY];
    for p in v {
        b = [b[0].min(p[0]), b[1].max(p[0]), b[2].min(p[1]), b[3].max(p[1])];
    }
    b
}

/// Interval `k`'s polygon: a rotated rectangle (even `k`) or a regular polygon of 3 to 64
/// vertices (odd `k`: 3 for `k = 1`, 64 for `k = 3`), around the ego's position `(20 t, 0.1
/// sin t)` at the interval's middle (`t` capped at 5 s, so that the vertices stay where `f32`
/// resolves a 64-gon's angles).
fn polygon(k: usize, t_mid: f64) -> Vec<[f32; 2]> {
    let t = t_mid.min(5.0);
    let (cx, cy) = (20.0 * t, 0.1 * t.sin());
    if k.is_multiple_of(2) {
        let j = (k % 50) as f64;
        let (hx, hy, rot) = (2.3 + 0.01 * j, 0.9 + 0.005 * j, 0.01 * j);
        let (s, c) = rot.sin_cos();
        [[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]
            .iter()
            .map(|&[x, y]| [(cx + c * x - s * y) as f32, (cy + s * x + c * y) as f32])
            .collect()
    } else {
        let n = match k {
            1 => 3,
            3 => MAX_VERTICES,
            _ => 3 + (7 * k) % (MAX_VERTICES - 2),
        };
        let r = 2.4 + 0.01 * (k % 50) as f64;
        (0..n)
            .map(|i| {
                let a = 0.3 * k as f64 + TAU * i as f64 / n as f64;
                [(cx + r * a.cos()) as f32, (cy + r * a.sin()) as f32]
            })
            .collect()
    }
}

/// The parameters of the valid table: a gain and a noise of 0 and one initial interval of
/// zero width, all allowed.
fn params() -> Vec<f64> {
    let mut p = vec![1500.0, 2500.0, 8.0e4, 9.0e4, 1.2, 1.5];
    p.extend([1.0, 2.0, 0.0, 0.5, 3.0]);
    p.extend([4.5, 1.8]);
    p.extend([-0.01, -0.02, -0.03, 19.5, -0.1, 0.0]);
    p.extend([0.01, 0.02, 0.03, 20.5, 0.1, 0.0]);
    p.extend([0.1, 0.1, 0.01, 0.01, 0.0]);
    p.push(0.1);
    assert_eq!(p.len(), OCCUPANCY_PARAMS);
    p
}

impl Spec {
    /// A valid table of `k` intervals over `[0, horizon]`.
    fn valid(k: usize, horizon: f64) -> Self {
        let dt = horizon / k as f64;
        let (mut vertices, mut offsets, mut bounds) = (Vec::new(), vec![0u32], Vec::new());
        for i in 0..k {
            let p = polygon(i, (i as f64 + 0.5) * dt);
            bounds.push(box_of(&p));
            vertices.extend_from_slice(&p);
            offsets.push(vertices.len() as u32);
        }
        let (mut centers, mut generators, mut zonotope_offsets) = (Vec::new(), Vec::new(), vec![0u32]);
        for i in 0..k {
            let x = i as f64;
            centers.push([0.001 * x, 0.002 * x, -0.003 * x, 20.0 + 0.01 * x, 20.0 * x * dt, 0.5 - 0.01 * x]);
            for g in 0..i % 4 {
                let y = (g + 1) as f64;
                generators.push([1e-3 * y, -2e-3 * y, 0.0, 0.1 * y + x, 1e-2 * x, -y]);
            }
            zonotope_offsets.push(generators.len() as u32);
        }
        if generators.is_empty() {
            // A section needs a row, and the last offset must reach every row: with a single
            // interval, that interval gets one generator.
            generators.push([0.0; 6]);
            *zonotope_offsets.last_mut().unwrap() = 1;
        }
        // Repeated times are allowed in the reference.
        let reference: Vec<[f64; 6]> = (0..12)
            .map(|i| {
                let t = horizon * (i / 2 * 2) as f64 / 11.0;
                [t, 20.0 * t, 0.1 * t.sin(), 0.01 * t, 0.01, 20.0]
            })
            .collect();
        Self {
            kind: TableKind::Occupancy,
            axes: vec![Axis::bounded(0.0, horizon, k as u64 + 1)],
            model_id: 0,
            params: params(),
            reference,
            vertices,
            offsets,
            bounds,
            centers,
            generators,
            zonotope_offsets,
        }
    }

    /// Replaces interval `k`'s polygon (its vertices, the offsets after it and its box; an
    /// empty polygon keeps the old box, which the reader needs finite).
    fn set_polygon(&mut self, k: usize, v: &[[f32; 2]]) {
        let (o0, o1) = (self.offsets[k] as usize, self.offsets[k + 1] as usize);
        self.vertices.splice(o0..o1, v.iter().copied());
        let delta = v.len() as i64 - (o1 - o0) as i64;
        for o in &mut self.offsets[k + 1..] {
            *o = (*o as i64 + delta) as u32;
        }
        if !v.is_empty() {
            self.bounds[k] = box_of(v);
        }
    }

    fn polygon(&self, k: usize) -> &[[f32; 2]] {
        &self.vertices[self.offsets[k] as usize..self.offsets[k + 1] as usize]
    }

    fn build(&self) -> AlignedBytes {
        let rows = |n: usize| n as u64;
        let k = self.bounds.len() as u64;
        TableBuilder::new(self.kind, &self.axes)
            .model(self.model_id, &self.params)
            .section_f64(SectionKind::Reference, &[rows(self.reference.len()), 6], self.reference.as_flattened())
            .section_f32(SectionKind::PolygonVertices, &[rows(self.vertices.len()), 2], self.vertices.as_flattened())
            .section_u32(SectionKind::PolygonOffsets, &[rows(self.offsets.len())], &self.offsets)
            .section_f32(SectionKind::PolygonBounds, &[k, 4], self.bounds.as_flattened())
            .section_f64(SectionKind::ZonotopeCenters, &[rows(self.centers.len()), 6], self.centers.as_flattened())
            .section_f64(
                SectionKind::ZonotopeGenerators,
                &[rows(self.generators.len()), 6],
                self.generators.as_flattened(),
            )
            .section_u32(SectionKind::ZonotopeOffsets, &[rows(self.zonotope_offsets.len())], &self.zonotope_offsets)
            .build()
            .expect("the reader accepts the table")
    }

    /// The test's own node formula: `k (T / K)`, the last node `T`.
    fn times(&self) -> Vec<f64> {
        let (t, k) = (self.axes[0].hi, self.bounds.len());
        (0..=k).map(|i| if i == k { t } else { i as f64 * (t / k as f64) }).collect()
    }
}

/// What `OccupancyTable::new` says of the table of `spec`.
fn verdict(spec: &Spec) -> Result<(), OccupancyTableError> {
    let bytes = spec.build();
    let table = Table::from_bytes(&bytes).unwrap();
    OccupancyTable::new(&table).map(|_| ())
}

const K: usize = 50;
const T: f64 = 5.0;

// ---------------------------------------------------------------------------------------------
// Round trip.

#[test]
fn a_valid_table_reads_back_every_number() {
    let spec = Spec::valid(K, T);
    let bytes = spec.build();
    let table = Table::from_bytes(&bytes).unwrap();
    let occ = OccupancyTable::new(&table).unwrap();
    let times = spec.times();
    assert_eq!(occ.intervals(), K);
    assert_eq!(Maneuver::intervals(&occ), K);
    assert_eq!(occ.horizon(), T);
    let counts: Vec<usize> = (0..K).map(|k| spec.polygon(k).len()).collect();
    assert!(counts.contains(&4) && counts.contains(&3) && counts.contains(&MAX_VERTICES), "{counts:?}");
    for k in 0..K {
        let want = spec.polygon(k);
        let p = occ.polygon(k).unwrap();
        assert_eq!(p.vertices(), want, "interval {k}");
        let b = spec.bounds[k].map(f64::from);
        assert_eq!(p.bounds(), Rect { x_lo: b[0], x_hi: b[1], y_lo: b[2], y_hi: b[3] }, "interval {k}");
        assert_eq!(p.bounds(), ConvexPolygon::new(want).unwrap().bounds(), "interval {k}");
        assert_eq!(occ.times(k), Some((times[k], times[k + 1])), "interval {k}");
        let (t0, t1, q) = occ.interval(k).unwrap();
        assert_eq!(((t0, t1), q), ((times[k], times[k + 1]), p), "interval {k}");
        let (c, g) = occ.zonotope(k).unwrap();
        let (z0, z1) = (spec.zonotope_offsets[k] as usize, spec.zonotope_offsets[k + 1] as usize);
        assert_eq!((c, g), (&spec.centers[k], &spec.generators[z0..z1]), "interval {k}");
    }
    assert_eq!(occ.zonotope(1).unwrap().1.len(), 1);
    assert!(occ.zonotope(0).unwrap().1.is_empty(), "an interval without generators");
    assert_eq!(occ.times(K - 1).unwrap().1, T);
    for k in [K, K + 1, usize::MAX] {
        assert_eq!(occ.polygon(k), None);
        assert_eq!(occ.times(k), None);
        assert_eq!(occ.zonotope(k), None);
        assert!(occ.interval(k).is_none());
    }
    assert_eq!(occ.reference(), &spec.reference[..]);
    let p = occ.params();
    assert_eq!(p.to_array().to_vec(), spec.params);
    let want = TableParams {
        m: 1500.0,
        iz: 2500.0,
        cf: 8.0e4,
        cr: 9.0e4,
        lf: 1.2,
        lr: 1.5,
        k: [1.0, 2.0, 0.0, 0.5, 3.0],
        length: 4.5,
        width: 1.8,
        initial_lo: [-0.01, -0.02, -0.03, 19.5, -0.1, 0.0],
        initial_hi: [0.01, 0.02, 0.03, 20.5, 0.1, 0.0],
        noise: [0.1, 0.1, 0.01, 0.01, 0.0],
        r: 0.1,
    };
    assert_eq!(p, want);
    assert_eq!(TableParams::from_array(&want.to_array()), Ok(want));
}

#[test]
fn the_horizon_may_be_max_time_and_a_single_interval() {
    for (k, t) in [(1, 0.5), (3, MAX_TIME_S), (7, 1.0 / 3.0), (97, MAX_TIME_S), (7, 999.9)] {
        let spec = Spec::valid(k, t);
        let bytes = spec.build();
        let table = Table::from_bytes(&bytes).unwrap();
        let occ = OccupancyTable::new(&table).unwrap();
        assert_eq!((occ.intervals(), occ.horizon()), (k, t));
        assert_eq!(occ.times(k - 1).unwrap().1, t, "the last interval ends at T");
        assert_eq!(occ.times(0).unwrap().0, 0.0);
        // Every interval passes first_conflict's time check, MAX_TIME_S included.
        let wide = Road { y_min: -100.0, y_max: 100.0 };
        assert_eq!(first_conflict(&occ, &Pose { x: 0.0, y: 0.0, heading: 0.0 }, &[], &wide), Ok(Verdict::Safe));
    }
    // The product K (T / K) rounds past T (97, 1000 s) or below it (7, 999.9 s): the last node
    // is T itself, not the product.
    let product = |k: usize, t: f64| k as f64 * (t / k as f64);
    assert!(product(97, MAX_TIME_S) > MAX_TIME_S && product(7, 999.9) < 999.9);
}

// ---------------------------------------------------------------------------------------------
// first_conflict over the table and over a SliceManeuver of the same data.

fn random_oncoming(rng: &mut Rng) -> Oncoming {
    let y = rng.uniform(-6.0, 4.0);
    let p = rng.uniform(-20.0, 140.0);
    let speed_max = rng.uniform(0.0, 40.0);
    let v0 = rng.uniform(0.0, speed_max);
    Oncoming {
        lane_y: (y, y + rng.uniform(0.5, 3.5)),
        direction: if rng.next().is_multiple_of(2) { 1.0 } else { -1.0 },
        position: (p, p + rng.uniform(0.0, 5.0)),
        speed: (v0, rng.uniform(v0, speed_max)),
        accel: (rng.uniform(-8.0, 0.0), rng.uniform(0.0, 3.0)),
        speed_max,
        length: rng.uniform(0.0, 6.0),
    }
}

#[test]
fn first_conflict_over_the_table_is_that_over_the_slices() {
    let spec = Spec::valid(K, T);
    let bytes = spec.build();
    let table = Table::from_bytes(&bytes).unwrap();
    let occ = OccupancyTable::new(&table).unwrap();
    let times = spec.times();
    let slices = SliceManeuver::new(&times, &spec.vertices, &spec.offsets).unwrap();
    let rects: Vec<Rect> = spec
        .bounds
        .iter()
        .map(|b| Rect { x_lo: b[0].into(), x_hi: b[1].into(), y_lo: b[2].into(), y_hi: b[3].into() })
        .collect();
    let with_bounds = slices.with_bounds(&rects).unwrap();
    let mut rng = Rng(7);
    let (mut safe, mut road, mut other, mut later) = (0, 0, 0, 0);
    for _ in 0..20_000 {
        let pose = Pose { x: rng.uniform(-5.0, 5.0), y: rng.uniform(-2.0, 2.0), heading: rng.uniform(-0.15, 0.15) };
        let road_band = Road { y_min: rng.uniform(-6.0, -1.5), y_max: rng.uniform(1.5, 8.0) };
        let n = (rng.next() % 3) as usize;
        let others: Vec<Oncoming> = (0..n).map(|_| random_oncoming(&mut rng)).collect();
        let want = first_conflict(&slices, &pose, &others, &road_band).unwrap();
        assert_eq!(
            first_conflict(&occ, &pose, &others, &road_band).unwrap(),
            want,
            "{pose:?} {road_band:?} {others:?}"
        );
        assert_eq!(first_conflict(&with_bounds, &pose, &others, &road_band).unwrap(), want);
        match want {
            Verdict::Safe => safe += 1,
            Verdict::Conflict { interval, cause, .. } => {
                if interval > 0 {
                    later += 1;
                }
                match cause {
                    Cause::Road => road += 1,
                    Cause::Other(_) => other += 1,
                }
            }
        }
    }
    assert!(safe > 100 && road > 100 && other > 100 && later > 100, "{safe} {road} {other} {later}");
    // first_safe over a library of tables.
    let pose = Pose { x: 0.0, y: 0.0, heading: 0.0 };
    let wide = Road { y_min: -100.0, y_max: 100.0 };
    assert_eq!(first_safe(&[occ, occ], &pose, &[], &wide).unwrap(), Some(0));
    let narrow = Road { y_min: -0.1, y_max: 0.1 };
    assert_eq!(first_safe(&[occ, occ], &pose, &[], &narrow).unwrap(), None);
}

// ---------------------------------------------------------------------------------------------
// interval_at.

#[test]
fn interval_at_nodes_inside_at_the_end_and_beyond() {
    let spec = Spec::valid(K, T);
    let bytes = spec.build();
    let table = Table::from_bytes(&bytes).unwrap();
    let occ = OccupancyTable::new(&table).unwrap();
    let times = spec.times();
    for k in 0..K {
        assert_eq!(occ.interval_at(times[k]), Some(k), "node {k}");
        assert_eq!(occ.interval_at(0.5 * (times[k] + times[k + 1])), Some(k), "inside {k}");
        assert_eq!(occ.interval_at(times[k + 1].next_down()), Some(k), "just before node {}", k + 1);
        if k > 0 {
            assert_eq!(occ.interval_at(times[k].next_down()), Some(k - 1), "just before node {k}");
        }
    }
    assert_eq!(occ.interval_at(T), Some(K - 1), "T belongs to the last interval");
    assert_eq!(occ.interval_at(0.0), Some(0));
    assert_eq!(occ.interval_at(-0.0), Some(0));
    for t in [T.next_up(), T + 1.0, -f64::MIN_POSITIVE, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, MAX_TIME_S] {
        assert_eq!(occ.interval_at(t), None, "{t}");
    }
}

#[test]
fn interval_at_agrees_with_a_search_of_the_nodes() {
    let mut rng = Rng(11);
    for (k, t) in [(1, 0.5), (3, 0.3), (7, 1.0 / 3.0), (50, 5.0), (97, MAX_TIME_S), (1000, 0.1), (4096, MAX_TIME_S)] {
        let spec = Spec::valid(k, t);
        let bytes = spec.build();
        let table = Table::from_bytes(&bytes).unwrap();
        let occ = OccupancyTable::new(&table).unwrap();
        let times = spec.times();
        assert!(times.windows(2).all(|w| w[0] < w[1]), "nodes increase");
        let search = |x: f64| -> Option<usize> {
            if !(0.0..=t).contains(&x) {
                return None;
            }
            Some((0..k).find(|&i| times[i] <= x && x < times[i + 1]).unwrap_or(k - 1))
        };
        let mut probes: Vec<f64> = times.iter().flat_map(|&n| [n.next_down(), n, n.next_up()]).collect();
        probes.extend((0..2000).map(|_| rng.uniform(-0.01 * t, 1.01 * t)));
        for x in probes {
            assert_eq!(occ.interval_at(x), search(x), "K = {k}, T = {t}, t = {x}");
            if let Some(i) = occ.interval_at(x) {
                let (t0, t1) = occ.times(i).unwrap();
                assert!(t0 <= x && (x < t1 || (i == k - 1 && x == t1)));
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Refused tables, one per rule.

fn refused(spec: &Spec) -> OccupancyTableError {
    verdict(spec).expect_err("the table is refused")
}

#[test]
fn other_table_kinds_are_refused() {
    let value = TableBuilder::new(TableKind::ValueFunction, &[Axis::bounded(0.0, T, 3)])
        .section_f32(SectionKind::Value, &[3], &[0.0; 3])
        .build()
        .unwrap();
    let t = Table::from_bytes(&value).unwrap();
    assert_eq!(OccupancyTable::new(&t).unwrap_err(), OccupancyTableError::WrongKind { found: "value_function" });
    let acc = TableBuilder::new(TableKind::SafeDistance, &[Axis::bounded(0.0, 30.0, 4), Axis::bounded(0.0, 30.0, 4)])
        .model(0, &[0.0, -8.0, -6.0, 2.0, 0.5, 1.0, 0.0])
        .section_f32(SectionKind::Value, &[4, 4], &[1.0; 16])
        .build()
        .unwrap();
    let t = Table::from_bytes(&acc).unwrap();
    assert_eq!(OccupancyTable::new(&t).unwrap_err(), OccupancyTableError::WrongKind { found: "safe_distance" });
}

#[test]
fn the_time_axis_must_run_from_zero_to_at_most_max_time() {
    use OccupancyTableError::TimeAxis;
    let mut spec = Spec::valid(K, T);
    spec.axes = vec![Axis::bounded(0.1, T, K as u64 + 1)];
    assert_eq!(refused(&spec), TimeAxis { why: "must start at 0" });
    spec.axes = vec![Axis::bounded(-0.1, T, K as u64 + 1)];
    assert_eq!(refused(&spec), TimeAxis { why: "must start at 0" });
    spec.axes = vec![Axis::bounded(0.0, MAX_TIME_S.next_up(), K as u64 + 1)];
    assert_eq!(refused(&spec), TimeAxis { why: "must end in (0, MAX_TIME_S]" });
    spec.axes = vec![Axis::bounded(0.0, 2.0 * MAX_TIME_S, K as u64 + 1)];
    assert_eq!(refused(&spec), TimeAxis { why: "must end in (0, MAX_TIME_S]" });
}

#[test]
fn polygon_offsets_must_run_from_zero_up_to_the_vertex_count() {
    use OccupancyTableError::PolygonOffsets;
    let valid = Spec::valid(K, T);
    let mut spec = valid.clone();
    spec.offsets[0] = 1;
    assert_eq!(refused(&spec), PolygonOffsets { offset: 0, why: "must be 0" });
    let mut spec = valid.clone();
    spec.offsets.swap(7, 8);
    assert_eq!(refused(&spec), PolygonOffsets { offset: 8, why: "must not be below the previous entry" });
    let mut spec = valid.clone();
    *spec.offsets.last_mut().unwrap() -= 1;
    assert_eq!(refused(&spec), PolygonOffsets { offset: K, why: "must equal the number of rows it indexes" });
    let mut spec = valid.clone();
    *spec.offsets.last_mut().unwrap() += 1;
    assert_eq!(refused(&spec), PolygonOffsets { offset: K, why: "must equal the number of rows it indexes" });
    let mut spec = valid.clone();
    spec.vertices.push([0.0, 0.0]);
    assert_eq!(refused(&spec), PolygonOffsets { offset: K, why: "must equal the number of rows it indexes" });
}

#[test]
fn each_polygon_must_be_a_counter_clockwise_convex_polygon() {
    use OccupancyTableError::Polygon;
    let valid = Spec::valid(K, T);
    let mut spec = valid.clone();
    let two = spec.polygon(5)[..2].to_vec();
    spec.set_polygon(5, &two);
    assert_eq!(refused(&spec), Polygon { interval: 5, error: PolygonError::TooFewVertices(2) });
    let mut spec = valid.clone();
    spec.set_polygon(4, &[]);
    assert_eq!(refused(&spec), Polygon { interval: 4, error: PolygonError::TooFewVertices(0) });
    let mut spec = valid.clone();
    let many: Vec<[f32; 2]> =
        (0..=MAX_VERTICES).map(|i| (TAU * i as f64 / 65.0).sin_cos()).map(|(s, c)| [c as f32, s as f32]).collect();
    spec.set_polygon(9, &many);
    assert_eq!(refused(&spec), Polygon { interval: 9, error: PolygonError::TooManyVertices(MAX_VERTICES + 1) });
    let mut spec = valid.clone();
    let mut cw = spec.polygon(7).to_vec();
    cw.reverse();
    spec.set_polygon(7, &cw);
    assert_eq!(refused(&spec), Polygon { interval: 7, error: PolygonError::Clockwise });
    let mut spec = valid.clone();
    spec.set_polygon(12, &[[0.0, 0.0], [2.0, 0.0], [1.0, 0.2], [2.0, 2.0], [0.0, 2.0]]);
    assert_eq!(refused(&spec), Polygon { interval: 12, error: PolygonError::NotConvex });
    let mut spec = valid.clone();
    spec.set_polygon(K - 1, &[[0.0, 0.0], [2e6, 0.0], [0.0, 1.0]]);
    assert_eq!(refused(&spec), Polygon { interval: K - 1, error: PolygonError::OutOfRange });
    let mut spec = valid.clone();
    spec.set_polygon(3, &[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]);
    assert_eq!(refused(&spec), Polygon { interval: 3, error: PolygonError::Degenerate });
}

#[test]
fn each_box_must_be_its_polygons_to_the_last_bit() {
    let valid = Spec::valid(K, T);
    for k in [0, 1, 26, K - 1] {
        for side in 0..4 {
            for step in [f32::next_up, f32::next_down] {
                let mut spec = valid.clone();
                spec.bounds[k][side] = step(spec.bounds[k][side]);
                assert_eq!(refused(&spec), OccupancyTableError::PolygonBounds { interval: k }, "{k} {side}");
            }
        }
    }
    // Another polygon's box.
    let mut spec = valid.clone();
    spec.bounds.swap(2, 3);
    assert_eq!(refused(&spec), OccupancyTableError::PolygonBounds { interval: 2 });
}

#[test]
fn zonotope_offsets_must_run_from_zero_up_to_the_generator_count() {
    use OccupancyTableError::ZonotopeOffsets;
    let valid = Spec::valid(K, T);
    let g = valid.generators.len() as u32;
    let mut spec = valid.clone();
    spec.zonotope_offsets[0] = 1;
    assert_eq!(refused(&spec), ZonotopeOffsets { offset: 0, why: "must be 0" });
    let mut spec = valid.clone();
    assert!(spec.zonotope_offsets[10] < spec.zonotope_offsets[11]);
    spec.zonotope_offsets.swap(10, 11);
    assert_eq!(refused(&spec), ZonotopeOffsets { offset: 11, why: "must not be below the previous entry" });
    let mut spec = valid.clone();
    spec.zonotope_offsets[K] = g - 1;
    assert_eq!(refused(&spec), ZonotopeOffsets { offset: K, why: "must equal the number of rows it indexes" });
    let mut spec = valid.clone();
    spec.zonotope_offsets[K] = g + 1;
    assert_eq!(refused(&spec), ZonotopeOffsets { offset: K, why: "must equal the number of rows it indexes" });
    // Every interval without generators but the last, which takes them all: allowed.
    let mut spec = valid.clone();
    spec.zonotope_offsets = vec![0; K];
    spec.zonotope_offsets.push(g);
    assert_eq!(verdict(&spec), Ok(()));
}

#[test]
fn reference_times_must_not_decrease() {
    let mut spec = Spec::valid(K, T);
    spec.reference[5][0] = spec.reference[4][0].next_down();
    assert_eq!(
        refused(&spec),
        OccupancyTableError::Reference { row: 5, why: "its time must not be below the previous row's" }
    );
    // Only the time column is ordered.
    let mut spec = Spec::valid(K, T);
    spec.reference[5][1] = -1e6;
    assert_eq!(verdict(&spec), Ok(()));
}

#[test]
fn the_model_id_and_the_parameter_count_are_checked() {
    let mut spec = Spec::valid(K, T);
    spec.model_id = 1;
    assert_eq!(refused(&spec), OccupancyTableError::ModelId { found: 1 });
    for n in [0, 30, 32] {
        let mut spec = Spec::valid(K, T);
        spec.params.resize(n, 1.0);
        assert_eq!(refused(&spec), OccupancyTableError::ParamCount { found: n }, "{n} parameters");
    }
}

#[test]
fn each_parameter_is_checked_against_its_rule() {
    let positive = [(0, "m"), (1, "iz"), (2, "cf"), (3, "cr"), (4, "lf"), (5, "lr"), (11, "length"), (12, "width")];
    let non_negative = [(6, "k1"), (7, "k2"), (8, "k3"), (9, "k4"), (10, "k5"), (25, "u_x"), (26, "u_y")];
    let non_negative = non_negative.iter().chain(&[(27, "u_psi"), (28, "u_dpsi"), (29, "u_v")]);
    let mut cases: Vec<(usize, &str, f64, &str)> = Vec::new();
    for &(i, name) in positive.iter().chain(&[(30, "r")]) {
        cases.push((i, name, 0.0, "must be positive"));
        cases.push((i, name, -1.0, "must be positive"));
    }
    for &(i, name) in non_negative {
        cases.push((i, name, -f64::MIN_POSITIVE, "must not be negative"));
    }
    let states = ["beta", "psi", "dpsi", "v", "s_x", "s_y"];
    let names: Vec<String> = states.iter().map(|s| format!("initial_lo.{s}")).collect();
    for (s, name) in names.iter().enumerate() {
        let hi = params()[19 + s];
        cases.push((13 + s, name, hi.next_up(), "must not exceed the upper corner's"));
    }
    for (index, name, value, why) in cases {
        let mut spec = Spec::valid(K, T);
        spec.params[index] = value;
        match refused(&spec) {
            OccupancyTableError::Param { index: i, name: n, why: w } => {
                assert_eq!((i, n, w), (index, name, why), "parameter {index} = {value}")
            }
            e => panic!("parameter {index} = {value}: {e:?}"),
        }
    }
    // A negative mass in particular (the upper corner lowered under the lower one is named by
    // the lower corner's entry, too).
    let mut spec = Spec::valid(K, T);
    spec.params[0] = -1500.0;
    assert_eq!(refused(&spec), OccupancyTableError::Param { index: 0, name: "m", why: "must be positive" });
    let mut spec = Spec::valid(K, T);
    spec.params[22] = 19.0;
    assert_eq!(
        refused(&spec),
        OccupancyTableError::Param { index: 16, name: "initial_lo.v", why: "must not exceed the upper corner's" }
    );
    // The reader refuses non-finite parameters; from_array checks them too.
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for index in [0, 6, 13, 19, 25, 30] {
            let mut p: [f64; OCCUPANCY_PARAMS] = params().try_into().unwrap();
            p[index] = bad;
            let e = TableParams::from_array(&p).unwrap_err();
            assert!(
                matches!(e, OccupancyTableError::Param { index: i, why: "must be finite", .. } if i == index),
                "{e:?}"
            );
        }
    }
}

#[test]
fn every_error_has_a_message() {
    use OccupancyTableError::*;
    let all = [
        WrongKind { found: "value_function" },
        TimeAxis { why: "w1" },
        Section { kind: "reference", why: "w2" },
        PolygonOffsets { offset: 101, why: "w3" },
        Polygon { interval: 102, error: PolygonError::Clockwise },
        PolygonBounds { interval: 103 },
        ZonotopeOffsets { offset: 104, why: "w4" },
        Zonotope { interval: 105 },
        Reference { row: 106, why: "w5" },
        ModelId { found: 107 },
        ParamCount { found: 108 },
        Param { index: 109, name: "m", why: "w6" },
    ];
    let texts: Vec<String> = all.iter().map(|e| e.to_string()).collect();
    for (e, text) in all.iter().zip(&texts) {
        let numbers = format!("{e:?}")
            .split(|c: char| !c.is_ascii_digit())
            .filter(|s| s.len() == 3)
            .map(String::from)
            .collect::<Vec<_>>();
        for n in numbers {
            assert!(text.contains(&n), "{text} lacks {n}");
        }
        assert!(texts.iter().filter(|t| *t == text).count() == 1, "{text} twice");
    }
    let _: &dyn std::error::Error = &all[0];
}

// ---------------------------------------------------------------------------------------------
// Zero allocations.

#[test]
fn reading_and_checking_the_table_allocates_nothing() {
    let spec = Spec::valid(K, T);
    let bytes = spec.build();
    let mut rng = Rng(3);
    let cases: Vec<(Pose, Vec<Oncoming>)> = (0..300)
        .map(|i| {
            let pose = Pose { x: 0.0, y: rng.uniform(-1.0, 1.0), heading: rng.uniform(-0.1, 0.1) };
            (pose, (0..i % 3).map(|_| random_oncoming(&mut rng)).collect())
        })
        .collect();
    let road = Road { y_min: -3.0, y_max: 5.0 };
    COUNTED.with(|c| c.set(true));
    let before = allocations();
    let table = Table::from_bytes(&bytes).unwrap();
    let occ = OccupancyTable::new(&table).unwrap();
    let (mut safe, mut conflicts, mut sum) = (0usize, 0usize, 0.0f64);
    for (pose, others) in &cases {
        match first_conflict(&occ, pose, others, &road).unwrap() {
            Verdict::Safe => safe += 1,
            Verdict::Conflict { .. } => conflicts += 1,
        }
        if first_safe(&[occ, occ], pose, others, &road).unwrap().is_some() {
            safe += 1;
        }
        let k = occ.interval_at(pose.y.abs() * T).unwrap_or(0);
        let p = occ.polygon(k).unwrap();
        sum += p.signed_distance([pose.x, pose.y]) + occ.zonotope(k).unwrap().0[3] + occ.reference()[0][1];
    }
    let after = allocations();
    assert_eq!(after, before, "reading and checking allocated {} times", after - before);
    assert!(safe > 0 && conflicts > 0 && sum.is_finite(), "both verdicts exercised: {safe} {conflicts}");
    // The counter does see allocations.
    let probe = std::hint::black_box(vec![1u8; 16]);
    assert!(allocations() > after);
    drop(probe);
}

// ---------------------------------------------------------------------------------------------
// signed_distance against a brute force.

/// Inside by the crossing number of a ray towards `+x` (any simple polygon).
fn crossing_inside(p: P, v: &[P]) -> bool {
    let mut inside = false;
    for i in 0..v.len() {
        let (a, b) = (v[i], v[(i + 1) % v.len()]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// Minus the distance to the boundary inside, the distance outside.
fn brute_signed_distance(p: P, v: &[P]) -> f64 {
    let d = (0..v.len()).map(|i| segment_distance(p, v[i], v[(i + 1) % v.len()])).fold(f64::INFINITY, f64::min);
    if crossing_inside(p, v) { -d } else { d }
}

/// A convex polygon: a regular polygon scaled (aspect down to 1:20) and rotated, or the hull of
/// random points in a disc; placed at an offset up to 1e3 m.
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
    (prop_oneof![regular, cloud], (-1e3f64..1e3, -1e3f64..1e3), any::<bool>())
        .prop_map(|(v, o, far)| {
            let o = if far { o } else { (0.0, 0.0) };
            v.iter().map(|p| [(f64::from(p[0]) + o.0) as f32, (f64::from(p[1]) + o.1) as f32]).collect::<Vec<_>>()
        })
        .prop_filter("a valid polygon", |v| v.len() <= MAX_VERTICES && ConvexPolygon::new(v).is_ok())
}

/// Relative tolerance of `signed_distance` against the brute force: relative to the larger of
/// the distance and the polygon's extent.
const DISTANCE_REL: f64 = 1e-9;

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 20_000,
        max_global_rejects: 200_000,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// Random points: anywhere in a box three times the polygon's, inside (a convex
    /// combination of vertices), or near the boundary (an edge point moved by up to 1e-3 m).
    #[test]
    fn signed_distance_agrees_with_brute_force(
        v in shape(),
        mode in 0u8..3,
        (u, w) in (0.0f64..1.0, 0.0f64..1.0),
        (edge, along, off) in (0usize..MAX_VERTICES, 0.0f64..1.0, -1e-3f64..1e-3),
        weights in prop::collection::vec(0.01f64..1.0, MAX_VERTICES),
    ) {
        let polygon = ConvexPolygon::new(&v).unwrap();
        let f: Vec<P> = v.iter().map(|p| [f64::from(p[0]), f64::from(p[1])]).collect();
        let b = polygon.bounds();
        let extent = (b.x_hi - b.x_lo).max(b.y_hi - b.y_lo);
        let p = match mode {
            0 => [b.x_lo - extent + 3.0 * extent * u, b.y_lo - extent + 3.0 * extent * w],
            1 => {
                let total: f64 = weights[..f.len()].iter().sum();
                let mut q = [0.0, 0.0];
                for (x, wt) in f.iter().zip(&weights) {
                    q = [q[0] + x[0] * wt / total, q[1] + x[1] * wt / total];
                }
                q
            }
            _ => {
                let i = edge % f.len();
                let (a, c) = (f[i], f[(i + 1) % f.len()]);
                let (dx, dy) = (c[0] - a[0], c[1] - a[1]);
                let len = dx.hypot(dy);
                [a[0] + along * dx + off * dy / len, a[1] + along * dy - off * dx / len]
            }
        };
        let want = brute_signed_distance(p, &f);
        let got = polygon.signed_distance(p);
        let tol = DISTANCE_REL * want.abs().max(extent);
        prop_assert!((got - want).abs() <= tol, "{:?}: {} vs brute force {}", p, got, want);
        if mode == 1 {
            prop_assert!(got <= tol, "a convex combination of the vertices is inside: {}", got);
        }
    }
}

#[test]
fn signed_distance_of_a_square() {
    let sq = [[-1.0f32, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
    let p = ConvexPolygon::new(&sq).unwrap();
    for (q, d) in [
        ([0.0, 0.0], -1.0),
        ([0.5, 0.25], -0.5),
        ([-0.9, 0.0], -0.1),
        ([1.0, 0.0], 0.0),
        ([1.0, 1.0], 0.0),
        ([3.0, 0.0], 2.0),
        ([0.0, -4.0], 3.0),
        ([2.0, 2.0], 2f64.sqrt()),
        ([-4.0, 5.0], 5.0),
    ] {
        assert!((p.signed_distance(q) - d).abs() <= 1e-15, "{q:?}: {} vs {d}", p.signed_distance(q));
    }
    for q in [[f64::NAN, 0.0], [0.0, f64::INFINITY], [f64::NEG_INFINITY, f64::NAN]] {
        assert!(p.signed_distance(q).is_nan(), "{q:?}");
    }
    // Rotated: a triangle's distances do not depend on the frame.
    let (s, c) = (PI / 7.0).sin_cos();
    let tri: Vec<[f32; 2]> = [[0.0f64, 0.0], [3.0, 0.0], [0.0, 4.0]]
        .iter()
        .map(|&[x, y]| [(c * x - s * y) as f32, (s * x + c * y) as f32])
        .collect();
    let t = ConvexPolygon::new(&tri).unwrap();
    let f: Vec<P> = tri.iter().map(|p| [f64::from(p[0]), f64::from(p[1])]).collect();
    for q in [[0.5, 0.5], [10.0, -3.0], [-1.0, -1.0], [1.0, 1.0]] {
        assert!((t.signed_distance(q) - brute_signed_distance(q, &f)).abs() <= 1e-12, "{q:?}");
    }
}
