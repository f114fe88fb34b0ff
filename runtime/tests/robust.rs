//! No input reads as "safe" by accident: thousands of mutated tables (bit flips, header fields
//! set to extremes, sections moved, values set to NaN, inf and 1e38) go through
//! `Table::from_bytes` and every runtime entry point with arbitrary states (NaN, inf, 1e38
//! among them). Invariants: nothing panics; every `Ok` answer is finite; a value read inside
//! the grid lies between the smallest and largest stored value (multilinear interpolation is a
//! convex combination of its corners); outside the grid the policy decides (`Reject`: an
//! error, `Conservative`: the conservative value, `in_domain: false`).

use proptest::prelude::*;
use proptest::test_runner::TestRunner;
use reachtab_runtime::models::{InputVec, ModelId};
use reachtab_runtime::supervisor::Air3dSupervisor;
use reachtab_runtime::tracker::{DynamicCarTracker, Tracker};
use reachtab_runtime::*;
use reachtab_tables::{AlignedBytes, OFF_CHECKSUM, TableBuilder, checksum};
use std::sync::LazyLock;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Relative slack on the convex-hull check: a few roundings of f32 lerps.
const HULL_TOL: f32 = 1e-5;

/// One base table of each kind and dimension that ships: value functions on 1 to 6 axes (the
/// 2- to 6-axis ones with a model), tracking-error bounds on 2, 3, 4 and 5 axes, and
/// safe-distance tables of both profiles.
struct Base {
    bytes: AlignedBytes,
}

fn value_table(kind: TableKind, model: Option<ModelId>, axes: &[Axis], control: Role, scalars: &[(&str, f64)]) -> Base {
    let shape: Vec<u64> = axes.iter().map(|a| a.n).collect();
    let total: u64 = shape.iter().product();
    // A smooth function with a zero level inside the grid: distance-like from the centre.
    let values: Vec<f32> = (0..total)
        .map(|flat| {
            let mut rest = flat;
            let mut r2 = 0.0f64;
            for a in axes.iter().rev() {
                let i = rest % a.n;
                rest /= a.n;
                let x = a.node(i);
                let c = 0.5 * (a.lo + a.hi);
                let h = 0.5 * (a.hi - a.lo);
                r2 += ((x - c) / h).powi(2);
            }
            (r2.sqrt() - 0.5) as f32
        })
        .collect();
    let mut b = TableBuilder::new(kind, axes).section_f32(SectionKind::Value, &shape, &values);
    if let Some(m) = model {
        let params = vec![1.0; m.param_names().len()];
        b = b.model(m as u32, &params).roles(control, Role::Minimize);
    }
    for (name, v) in scalars {
        b = b.scalar(name, *v);
    }
    Base { bytes: b.build().expect("base table builds") }
}

/// A safe-distance table as `solve` writes one: d_safe rounded up at 7 x 6 nodes.
fn safe_distance_table(profile: acc::Profile) -> Base {
    let p = acc::SafeDistanceParams {
        lead_min_accel: -10.0,
        host_min_accel: -9.0,
        host_max_accel: 1.0,
        reaction_time: 0.2,
        margin: 0.5,
        profile,
    };
    let sd = acc::SafeDistance::new(p).expect("valid parameters");
    let axes = [Axis::bounded(0.0, 60.0, 7), Axis::bounded(0.0, 60.0, 6)];
    let values: Vec<f32> =
        (0..42).map(|k| acc::f32_up(sd.d_safe(axes[0].node(k / 6), axes[1].node(k % 6)).expect("in range"))).collect();
    let b = TableBuilder::new(TableKind::SafeDistance, &axes)
        .model(0, &acc::SafeDistanceTable::to_params(&p))
        .section_f32(SectionKind::Value, &[7, 6], &values);
    Base { bytes: b.build().expect("base table builds") }
}

/// Every safe-distance entry point on a table the reader accepted: the corner reading within
/// the stored values, the closed form and the switch's check finite whenever `Ok`.
fn query_safe_distance(t: &Table, x: &[f32; 6]) -> Result<(), TestCaseError> {
    use acc::switch::{Observation, StepLimits, check_step, check_step_paper};
    let Ok(sd) = acc::SafeDistanceTable::from_table(t) else { return Ok(()) };
    let h = hull(t);
    let (vh, vl) = (f64::from(x[0]), f64::from(x[1]));
    if let Ok(v) = sd.upper(vh, vl) {
        check_value(v, h)?;
        ANSWERED.fetch_add(1, Ordering::Relaxed);
    }
    if let Ok(w) = sd.model().worst(vh, vl) {
        prop_assert!(w.d_safe.is_finite() && w.time.is_finite(), "{w:?}");
    }
    let obs = Observation { gap: f64::from(x[2]), v_host: vh, a_host: f64::from(x[3]), v_lead: vl };
    let lim = StepLimits { a_min: -10.0, a_max: 10.0, dt: 0.1 };
    for c in [check_step(&sd, &obs, f64::from(x[4]), &lim), check_step_paper(&sd, &obs, f64::from(x[4]), &lim)]
        .into_iter()
        .flatten()
    {
        let f = [c.min_gap, c.end_gap, c.end_d_safe, c.end_v_host, c.end_a_host];
        prop_assert!(f.iter().all(|v| v.is_finite()), "{c:?}");
    }
    Ok(())
}

static BASES: LazyLock<Vec<Base>> = LazyLock::new(|| {
    let b = |lo: f64, hi: f64, n: u64| Axis::bounded(lo, hi, n);
    let p = |n: u64| Axis::periodic(-std::f64::consts::PI, std::f64::consts::PI, n);
    let vf = TableKind::ValueFunction;
    let teb = TableKind::TrackingErrorBound;
    let track = [("teb", 0.3), ("value_at_origin", 0.6)];
    vec![
        value_table(vf, None, &[b(-1.0, 1.0, 9)], Role::Absent, &[]),
        value_table(vf, Some(ModelId::DoubleIntegrator), &[b(-1.0, 1.0, 6), b(-2.0, 2.0, 5)], Role::Maximize, &[]),
        value_table(vf, Some(ModelId::Air3d), &[b(-1.0, 1.0, 6), b(-1.0, 1.0, 5), p(8)], Role::Maximize, &[]),
        value_table(vf, Some(ModelId::PlanarPointMass), &[b(-1.0, 1.0, 3); 4], Role::Minimize, &[]),
        value_table(
            vf,
            Some(ModelId::DynamicCarRelative),
            &[b(-1.0, 1.0, 3), b(-1.0, 1.0, 3), p(4), b(0.0, 2.0, 3), b(-1.0, 1.0, 3)],
            Role::Minimize,
            &[],
        ),
        value_table(vf, Some(ModelId::SpatialPointMass), &[b(-1.0, 1.0, 2); 6], Role::Maximize, &[]),
        value_table(teb, Some(ModelId::QuadrotorVertical), &[b(-1.0, 1.0, 7), b(-1.0, 1.0, 6)], Role::Minimize, &track),
        value_table(teb, Some(ModelId::DubinsCar), &[b(-1.0, 1.0, 5), b(-1.0, 1.0, 5), p(6)], Role::Minimize, &track),
        value_table(teb, Some(ModelId::QuadrotorLateral), &[b(-1.0, 1.0, 3); 4], Role::Minimize, &track),
        value_table(
            teb,
            Some(ModelId::DynamicCarRelative),
            &[b(-1.0, 1.0, 3), b(-1.0, 1.0, 3), p(4), b(0.0, 2.0, 3), b(-1.0, 1.0, 3)],
            Role::Minimize,
            &track,
        ),
        safe_distance_table(acc::Profile::Mixed { base: 3.0 }),
        safe_distance_table(acc::Profile::Full),
    ]
});

/// f64 values a header field may be set to.
const F64_SPECIAL: [f64; 14] = [
    0.0,
    -0.0,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e300,
    -1e300,
    1e39,
    1e-46,
    f64::MAX,
    f32::MAX as f64,
    f64::MIN_POSITIVE,
    1e-300,
    3.0,
];
/// f32 values a table value may be set to.
const F32_SPECIAL: [f32; 9] =
    [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e38, -1e38, f32::MAX, -f32::MAX, 1e-45, 0.0];
/// u64 values a count, offset or length may be set to.
const U64_SPECIAL: [u64; 8] = [0, 1, 2, 63, 64, 4096, u32::MAX as u64, u64::MAX];

#[derive(Clone, Debug)]
enum Mutation {
    /// Flip one bit anywhere.
    BitFlip { at: usize, bit: u8 },
    /// Flip one bit of the stored values (a table that stays valid, with other numbers).
    ValueBitFlip { at: usize, bit: u8 },
    /// An f64 field of the header: axis bounds (128..384), parameters (384..640), scalar
    /// values (640 + 32 k + 24); `used` picks among the slots the table uses.
    HeaderF64 { slot: usize, value: usize, used: bool },
    /// A u32 field of the preamble (28..64: kind, ndims, counts, model, roles, order) or of an
    /// axis record (the periodic flag).
    HeaderU32 { field: usize, value: usize },
    /// A section record's offset, length or shape entry, or an axis's node count.
    HeaderU64 { field: usize, value: usize },
    /// One stored value.
    Value { at: usize, value: usize },
    /// A run of stored values alternating between `big` and `-big`: cells whose corners
    /// differ by more than `f32::MAX`, where a careless lerp overflows.
    Alternate { at: usize, len: usize, big: f32 },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        1 => (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Mutation::BitFlip { at, bit }),
        3 => (any::<usize>(), 0u8..32).prop_map(|(at, bit)| Mutation::ValueBitFlip { at, bit }),
        3 => (any::<usize>(), 0..F64_SPECIAL.len(), prop::bool::weighted(0.8))
            .prop_map(|(slot, value, used)| Mutation::HeaderF64 { slot, value, used }),
        1 => (any::<usize>(), 0..U64_SPECIAL.len()).prop_map(|(field, value)| Mutation::HeaderU32 { field, value }),
        1 => (any::<usize>(), 0..U64_SPECIAL.len()).prop_map(|(field, value)| Mutation::HeaderU64 { field, value }),
        3 => (any::<usize>(), 0..F32_SPECIAL.len()).prop_map(|(at, value)| Mutation::Value { at, value }),
        1 => (any::<usize>(), 1usize..100, prop::sample::select(vec![f32::MAX, 3e38, 1e38, 1.0]))
            .prop_map(|(at, len, big)| Mutation::Alternate { at, len, big }),
    ]
}

fn apply(b: &mut [u8], m: &Mutation) {
    let put = |b: &mut [u8], off: usize, bytes: &[u8]| b[off..off + bytes.len()].copy_from_slice(bytes);
    match *m {
        Mutation::BitFlip { at, bit } => {
            let i = at % b.len();
            b[i] ^= 1 << bit;
        }
        Mutation::ValueBitFlip { at, bit } => {
            let n = (b.len() - 4096) / 4;
            let i = 4096 + 4 * (at % n) + usize::from(bit / 8);
            b[i] ^= 1 << (bit % 8);
        }
        Mutation::HeaderF64 { slot, value, used } => {
            // Axis bounds (lo, hi), params, scalar values: all 8 / 32 / 32 slots, or the used.
            let count = |off: usize, max: usize| {
                if used { (u32::from_le_bytes(b[off..off + 4].try_into().unwrap()) as usize).min(max) } else { max }
            };
            let (ndims, nparams, nscalars) = (count(32, 8), count(40, 32), count(44, 32));
            let offsets: Vec<usize> = (0..ndims)
                .flat_map(|a| [128 + 32 * a, 136 + 32 * a])
                .chain((0..nparams).map(|k| 384 + 8 * k))
                .chain((0..nscalars).map(|k| 640 + 32 * k + 24))
                .collect();
            if offsets.is_empty() {
                return;
            }
            put(b, offsets[slot % offsets.len()], &F64_SPECIAL[value].to_le_bytes());
        }
        Mutation::HeaderU32 { field, value } => {
            let offsets: Vec<usize> = (28..64).step_by(4).chain((0..8).map(|a| 128 + 32 * a + 24)).collect();
            put(b, offsets[field % offsets.len()], &(U64_SPECIAL[value] as u32).to_le_bytes());
        }
        Mutation::HeaderU64 { field, value } => {
            // Section records: offset (+8), length (+16), shape entries (+32..+104); axis n.
            let offsets: Vec<usize> = (0..4)
                .flat_map(|s| {
                    let r = 1664 + 104 * s;
                    [r + 8, r + 16, r + 32, r + 40, r + 48]
                })
                .chain((0..8).map(|a| 128 + 32 * a + 16))
                .collect();
            put(b, offsets[field % offsets.len()], &U64_SPECIAL[value].to_le_bytes());
        }
        Mutation::Value { at, value } => {
            // Values start right after the header in every base table.
            let n = (b.len() - 4096) / 4;
            put(b, 4096 + 4 * (at % n), &F32_SPECIAL[value].to_le_bytes());
        }
        Mutation::Alternate { at, len, big } => {
            let n = (b.len() - 4096) / 4;
            for k in 0..len.min(n) {
                let i = (at % n + k) % n;
                let v = if k % 2 == 0 { big } else { -big };
                put(b, 4096 + 4 * i, &v.to_le_bytes());
            }
        }
    }
}

/// States: special values, and ordinary ones around and beyond the grid ([-1, 1] mostly).
fn coordinate() -> impl Strategy<Value = f32> {
    prop_oneof![
        3 => -1.3f32..1.3,
        1 => prop::sample::select(vec![
            f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e38, -1e38, f32::MAX, -f32::MAX,
            1e-45, -1e-45, 0.0, -0.0, 1.0, -1.0, 3.5e37, -4.1e37, 6.283_185_5, 1e7,
        ]),
    ]
}

/// Smallest and largest stored value (the hull every in-grid value lies in).
fn hull(t: &Table) -> (f32, f32) {
    let v = t.section(SectionKind::Value).and_then(|s| s.as_f32()).unwrap_or(&[]);
    v.iter().fold((f32::MAX, -f32::MAX), |(lo, hi), x| (lo.min(*x), hi.max(*x)))
}

fn check_value(v: f32, hull: (f32, f32)) -> Result<(), TestCaseError> {
    ANSWERED.fetch_add(1, Ordering::Relaxed);
    prop_assert!(v.is_finite(), "Ok value {}", v);
    let slack = HULL_TOL * hull.0.abs().max(hull.1.abs()).max(1.0);
    prop_assert!(v >= hull.0 - slack && v <= hull.1 + slack, "value {} outside the stored hull {:?}", v, hull);
    Ok(())
}

fn check_input(u: &InputVec) -> Result<(), TestCaseError> {
    ANSWERED.fetch_add(1, Ordering::Relaxed);
    prop_assert!(u.as_slice().iter().all(|c| c.is_finite()), "Ok input {:?}", u);
    Ok(())
}

/// Every entry point of a `D`-axis view at one state, under both policies.
fn query_all<const D: usize>(t: &Table, x: &[f32; D]) -> Result<(), TestCaseError> {
    let Ok(view) = ValueTable::<D>::new(t) else { return Ok(()) };
    let h = hull(t);
    prop_assert!(view.boundary_min().is_finite());
    for policy in [DomainPolicy::Reject, DomainPolicy::Conservative] {
        let v = view.with_policy(policy);
        let conservative = v.conservative_value();
        prop_assert!(conservative.is_finite());
        match v.value_and_gradient(x) {
            Ok(s) => {
                prop_assert!(s.gradient.iter().all(|g| g.is_finite()), "Ok gradient {:?}", s.gradient);
                if s.in_domain {
                    check_value(s.value, h)?;
                } else {
                    prop_assert_eq!(policy, DomainPolicy::Conservative, "out of domain under Reject");
                    prop_assert_eq!(s.value, conservative);
                }
                prop_assert_eq!(v.value(x), Ok(s.value), "value and value_and_gradient agree");
                prop_assert_eq!(v.is_inside(x), Ok(s.inside()));
                if let Ok(u) = v.optimal_control_for(x, &s.gradient) {
                    check_input(&u)?;
                }
                if let Ok(d) = v.optimal_disturbance_for(x, &s.gradient) {
                    check_input(&d)?;
                }
            }
            Err(e) => {
                // The value alone may be finite where the slope overflows.
                if e != (QueryError::NonFiniteAnswer { what: "gradient" }) {
                    prop_assert!(v.value(x).is_err(), "value_and_gradient says {:?}, value answers", e);
                }
                let non_finite = x.iter().any(|c| !c.is_finite());
                if non_finite {
                    prop_assert!(matches!(e, QueryError::NonFiniteState { .. }), "{:?} for {:?}", e, x);
                }
            }
        }
        if let Ok(u) = v.optimal_control(x) {
            check_input(&u)?;
        }
        if let Ok(d) = v.optimal_disturbance(x) {
            check_input(&d)?;
        }
        if let Ok(g) = v.gradient(x) {
            prop_assert!(g.iter().all(|g| g.is_finite()));
        }
        if let Some(m) = v.model() {
            let p = [x[0]; D];
            if let Ok(hv) = m.hamiltonian(x, &p, Role::Maximize, Role::Minimize) {
                prop_assert!(hv.is_finite());
            }
            let (u, d) = ([x[D - 1]; 5], [0.0f32; 5]);
            let mut f = [0.0f32; D];
            let (nu, nd) = (m.id().control_dim(), m.id().disturbance_dim());
            if m.dynamics(x, &u[..nu], &d[..nd], &mut f).is_ok() {
                prop_assert!(f.iter().all(|c| c.is_finite()), "Ok dynamics {:?}", f);
            }
        }
    }
    // Trackers on tracking tables, at arbitrary levels and bands.
    if let Ok(tr) = Tracker::<D>::new(t) {
        let perf = InputVec::from_slice(&x[..1]).unwrap_or(InputVec::new(&[0.0]));
        for tr in [Ok(tr), tr.with_level(x[0]), tr.with_band(x[D - 1].abs())].into_iter().flatten() {
            if let Ok(s) = tr.control(x) {
                check_value(s.value, h)?;
                check_input(&s.control)?;
            }
            if let Ok(s) = tr.blend(x, &perf) {
                check_value(s.value, h)?;
                check_input(&s.control)?;
                prop_assert!((0.0..=1.0).contains(&s.weight));
            }
            let _ = tr.is_inside(x);
        }
    }
    Ok(())
}

fn query_kinds(t: &Table, x: &[f32; 6]) -> Result<(), TestCaseError> {
    match t.axes().len() {
        1 => query_all::<1>(t, &[x[0]])?,
        2 => {
            query_all::<2>(t, &[x[0], x[1]])?;
            query_safe_distance(t, x)?;
        }
        3 => {
            let s = [x[0], x[1], x[2]];
            query_all::<3>(t, &s)?;
            for sup in
                [Air3dSupervisor::new(t, 0.05, 0.2), Air3dSupervisor::single_threshold(t, 0.1)].into_iter().flatten()
            {
                for mut sup in [sup, sup.with_lookahead(x[3].abs())] {
                    if let Ok(d) = sup.filter(&s, x[4]) {
                        prop_assert!(d.value.is_finite() && d.control.is_finite(), "{:?}", d);
                    }
                    if let Ok(v) = sup.update(&s) {
                        prop_assert!(v.value.is_finite() && v.evasive.is_none_or(f32::is_finite), "{:?}", v);
                    }
                }
            }
        }
        4 => query_all::<4>(t, &[x[0], x[1], x[2], x[3]])?,
        5 => {
            let s = [x[0], x[1], x[2], x[3], x[4]];
            query_all::<5>(t, &s)?;
            if let Some(car) = Tracker::<5>::new(t).ok().and_then(|tr| DynamicCarTracker::new(tr).ok())
                && let Ok(step) = car.control(&s, &[x[5], x[0], x[1]])
            {
                prop_assert!(step.value.is_finite());
                check_input(&step.control)?;
            }
        }
        6 => query_all::<6>(t, x)?,
        _ => {}
    }
    Ok(())
}

/// Mutated tables the reader accepted, and queries of them answered `Ok`: the property is only
/// as strong as what gets through to the entry points.
static ACCEPTED: AtomicUsize = AtomicUsize::new(0);
static ANSWERED: AtomicUsize = AtomicUsize::new(0);

#[test]
fn mutated_tables_never_answer_a_non_finite_or_impossible_number() {
    let cases = 50_000;
    let config = ProptestConfig { cases, failure_persistence: None, ..ProptestConfig::default() };
    let strategy = (
        0..BASES.len(),
        prop::collection::vec(mutation(), 1..4),
        prop::bool::weighted(0.85),
        prop::collection::vec(prop::array::uniform6(coordinate()), 4),
    );
    let result = TestRunner::new(config).run(&strategy, |(base, mutations, reseal, states)| {
        let mut bytes = BASES[base].bytes.clone();
        for m in &mutations {
            apply(&mut bytes, m);
        }
        if reseal {
            let c = checksum(&bytes);
            bytes[OFF_CHECKSUM..OFF_CHECKSUM + 4].copy_from_slice(&c.to_le_bytes());
        }
        for verify_checksum in [true, false] {
            let Ok(t) = Table::from_bytes_with(&bytes, ReadOptions { verify_checksum }) else { continue };
            ACCEPTED.fetch_add(1, Ordering::Relaxed);
            // What the reader let through keeps the format's promises.
            for s in [SectionKind::Value, SectionKind::ValueSlices, SectionKind::WindowStart] {
                if let Some(v) = t.section(s).and_then(|s| s.as_f32()) {
                    prop_assert!(v.iter().all(|x| x.is_finite()), "{:?} holds a non-finite value", s);
                }
            }
            let numbers = t.params().iter().chain(t.scalars().iter().map(|s| &s.value));
            prop_assert!(numbers.into_iter().all(|p| (*p as f32).is_finite()));
            for a in t.axes() {
                prop_assert!(a.check_f32().is_ok(), "{:?}", a);
            }
            for x in &states {
                query_kinds(&t, x)?;
            }
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    // Two reads per case (with and without the checksum); most mutations keep the table valid
    // (values, parameters, bounds) and must reach the queries.
    let (accepted, answered) = (ACCEPTED.load(Ordering::Relaxed), ANSWERED.load(Ordering::Relaxed));
    println!("{accepted} of {} reads accepted, {answered} queries answered Ok", 2 * cases);
    assert!(accepted >= cases as usize / 2, "only {accepted} mutated tables reached the entry points");
    assert!(answered >= 10 * cases as usize, "only {answered} queries were answered");
}

#[test]
fn the_unmutated_bases_answer_inside_their_grids() {
    // The property above is only as good as what reaches the entry points: every base table
    // must be accepted and answer at its centre.
    for (i, b) in BASES.iter().enumerate() {
        let t = Table::from_bytes(&b.bytes).unwrap_or_else(|e| panic!("base {i}: {e}"));
        let centre = [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0];
        let ok = match t.axes().len() {
            1 => ValueTable::<1>::new(&t).unwrap().value(&[0.0]).is_ok(),
            2 if t.kind() == TableKind::SafeDistance => {
                acc::SafeDistanceTable::from_table(&t).unwrap().upper(30.0, 20.0).is_ok()
            }
            2 => ValueTable::<2>::new(&t).unwrap().optimal_control(&[0.0, 0.0]).is_ok(),
            3 => ValueTable::<3>::new(&t).unwrap().optimal_control(&[0.0, 0.0, 0.0]).is_ok(),
            4 => ValueTable::<4>::new(&t).unwrap().optimal_control(&[0.0; 4]).is_ok(),
            5 => ValueTable::<5>::new(&t).unwrap().optimal_control(&[0.0, 0.0, 0.0, 1.0, 0.0]).is_ok(),
            6 => ValueTable::<6>::new(&t).unwrap().optimal_control(&[0.0; 6]).is_ok(),
            n => panic!("{n} axes"),
        };
        assert!(ok, "base {i} does not answer at {centre:?}");
    }
    let air3d = Table::from_bytes(&BASES[2].bytes).unwrap();
    assert!(Air3dSupervisor::new(&air3d, 0.05, 0.2).is_ok(), "the supervisor builds on the air3D base");
    for i in [6, 7, 8, 9] {
        let t = Table::from_bytes(&BASES[i].bytes).unwrap();
        let built = match t.axes().len() {
            2 => Tracker::<2>::new(&t).is_ok(),
            3 => Tracker::<3>::new(&t).is_ok(),
            4 => Tracker::<4>::new(&t).is_ok(),
            _ => Tracker::<5>::new(&t).is_ok(),
        };
        assert!(built, "a tracker builds on base {i}");
    }
}
