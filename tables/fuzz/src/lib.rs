//! The checks the fuzz targets run. [`check_input`] takes raw fuzz bytes: a table, optionally
//! followed by probe bytes past the table's declared length (states, gradients, thresholds).
//! [`check_table`] runs every accessor and every runtime entry point that the table's kind and
//! dimension admit, at fixed states (centre, nodes of the extreme values, corners, just outside,
//! NaN and infinities) and at states taken from the probe bytes, and asserts the runtime's
//! contract (`runtime/src/lib.rs`, `runtime/tests/robust.rs`):
//!
//! - the reader keeps the format's promises (finite values, axes and numbers that fit `f32`),
//!   and the two checksum settings agree;
//! - every `Ok` answer is finite; a control or disturbance lies in the model's box;
//! - a value read inside the grid lies between the smallest and largest stored value;
//! - outside the grid `Reject` answers `OutOfDomain`, `Conservative` answers
//!   `conservative_value()` with `in_domain: false`; a non-finite state is an error;
//! - trackers, the supervisor and the capture sets keep their documented rules (levels, bands,
//!   hysteresis, never-optimistic membership, overrides inside the input box).
//!
//! A broken promise is a panic, which libFuzzer records as a crash.

use reachtab_runtime::capture::{CaptureTable, Estimate, MAX_DELAY, ModeEstimator, Timing};
use reachtab_runtime::models::{ControlAffine, InputVec, MAX_INPUTS, Model, ModelError};
use reachtab_runtime::supervisor::{Air3dSupervisor, Mode, SupervisorError};
use reachtab_runtime::tracker::{DynamicCarTracker, QuadrotorTracker, Tracker, TrackerError};
use reachtab_runtime::{DomainPolicy, QueryError, ValueTable, ViewError};
use reachtab_tables::{
    AlignedBytes, Axis, Dtype, FormatError, HEADER_LEN, MAX_AXIS_NODES, Metadata, OFF_CHECKSUM, ReadOptions, Role,
    SectionKind, Table, TableKind, checksum,
};

/// Offset of the declared file length in the header (`docs/FORMAT.md`, preamble).
const OFF_FILE_LEN: usize = 16;

/// Values that break careless arithmetic.
const SPECIAL: [f32; 12] = [
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    1e38,
    -1e38,
    f32::MAX,
    -f32::MAX,
    1e-45,
    -0.0,
    3.5e37,
    6.283_185_5,
    1e7,
];

/// Numbers the probe falls back to when the input carries no probe bytes.
const FALLBACK: [f32; 8] = [0.3, -0.7, 0.05, 0.2, 1.5, -0.25, 0.08, 0.6];

/// Relative slack of the convex-hull check: a few roundings of `f32` lerps.
const HULL_TOL: f32 = 1e-5;

/// Numbers from the probe bytes: `f32` (states, gradients, levels) and `f64` (capture states).
#[derive(Clone, Debug, Default)]
pub struct Probe {
    /// Every 4 bytes as an `f32`.
    pub floats: Vec<f32>,
    /// Every 8 bytes as an `f64`.
    pub doubles: Vec<f64>,
}

impl Probe {
    /// At most 256 probe bytes are read (64 `f32`s, 32 `f64`s).
    pub fn from_bytes(bytes: &[u8]) -> Self {
        let bytes = &bytes[..bytes.len().min(256)];
        let floats = bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        let doubles = bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect();
        Self { floats, doubles }
    }

    /// From numbers directly (the structured target).
    pub fn from_floats(floats: Vec<f32>) -> Self {
        let doubles = floats.iter().map(|f| f64::from(*f)).collect();
        Self { floats, doubles }
    }

    /// The `i`-th number, cycling; a fixed one when there are none.
    pub fn f(&self, i: usize) -> f32 {
        if self.floats.is_empty() { FALLBACK[i % FALLBACK.len()] } else { self.floats[i % self.floats.len()] }
    }

    /// The `i`-th `f64`, cycling, or `None` when there are none.
    fn d(&self, i: usize) -> Option<f64> {
        (!self.doubles.is_empty()).then(|| self.doubles[i % self.doubles.len()])
    }
}

/// Splits raw fuzz bytes into the table (up to its declared length, when that is shorter than
/// the input and at least a header) and the probe bytes after it.
pub fn split(data: &[u8]) -> (&[u8], &[u8]) {
    let declared = data
        .get(OFF_FILE_LEN..OFF_FILE_LEN + 8)
        .map(|b| u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]));
    match declared {
        Some(n) if n >= HEADER_LEN as u64 && n < data.len() as u64 => data.split_at(n as usize),
        _ => (data, &[]),
    }
}

/// The raw-bytes target: both checksum settings, their agreement, then [`check_table`] on what
/// the reader accepts.
pub fn check_input(data: &[u8]) {
    let (table, rest) = split(data);
    let probe = Probe::from_bytes(rest);
    if !rest.is_empty() {
        // Bytes past the declared length: refused whatever the checksum setting.
        let all = AlignedBytes::copy_from(data);
        for verify_checksum in [true, false] {
            let r = Table::from_bytes_with(&all, ReadOptions { verify_checksum });
            assert!(r.is_err(), "a buffer longer than its declared length was accepted");
        }
    }
    let bytes = AlignedBytes::copy_from(table);
    let strict = Table::from_bytes_with(&bytes, ReadOptions { verify_checksum: true });
    let lax = Table::from_bytes_with(&bytes, ReadOptions { verify_checksum: false });
    let stored = bytes.get(OFF_CHECKSUM..OFF_CHECKSUM + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
    let crc_ok = bytes.len() >= HEADER_LEN && stored == Some(checksum(&bytes));
    for e in [strict.as_ref().err(), lax.as_ref().err()].into_iter().flatten() {
        let _ = e.to_string();
    }
    match (&strict, &lax) {
        (Ok(s), Ok(l)) => {
            assert!(
                crc_ok && s.checksum_ok() && l.checksum_ok(),
                "accepted with the checksum checked, but it does not match"
            );
            assert_eq!(s.header(), l.header(), "the two checksum settings decode different headers");
        }
        (Ok(_), Err(e)) => panic!("accepted with the checksum checked, refused without: {e:?}"),
        (Err(e), Ok(l)) => {
            assert!(!crc_ok && !l.checksum_ok(), "refused with the checksum checked ({e:?}) though it matches");
            assert!(matches!(e, FormatError::ChecksumMismatch { .. }), "only the checksum may differ, got {e:?}");
        }
        (Err(_), Err(_)) => {}
    }
    if let Ok(t) = lax {
        check_reader(&t, &bytes);
        check_table(&t, &probe);
    }
}

/// What the reader promises about a table it accepted.
fn check_reader(t: &Table<'_>, bytes: &AlignedBytes) {
    assert_eq!(t.header().file_len(), bytes.len() as u64);
    assert_eq!(t.version().0, 1);
    let rebuilt = Table::from_validated(bytes, *t.header()).expect("from_validated on the same bytes");
    assert_eq!(rebuilt.header(), t.header());
    assert!(Table::from_validated(&bytes[..bytes.len() - 1], *t.header()).is_none());
    // The same bytes one byte off an 8-byte boundary: refused as misaligned, nothing else.
    let mut shifted = AlignedBytes::zeroed(bytes.len() + 8);
    shifted.as_mut_slice()[1..=bytes.len()].copy_from_slice(bytes);
    let e = Table::from_bytes_with(&shifted[1..=bytes.len()], ReadOptions { verify_checksum: false });
    assert!(matches!(e, Err(FormatError::BufferMisaligned { misalignment: 1 })), "{e:?}");
}

/// Every accessor, the format's promises, the metadata decoder, and the runtime entry points
/// for the table's kind and dimension.
pub fn check_table(t: &Table<'_>, probe: &Probe) {
    check_format(t);
    if let Some(m) = t.metadata_bytes() {
        check_metadata(m);
    }
    let kind = t.kind();
    let value_kind = matches!(kind, TableKind::ValueFunction | TableKind::TrackingErrorBound);
    let d = t.axes().len();
    // A view of another dimension is refused.
    let other = if d == 1 { ValueTable::<2>::new(t).map(|_| ()) } else { ValueTable::<1>::new(t).map(|_| ()) };
    match other {
        Err(ViewError::Dimension { table, .. }) if value_kind => assert_eq!(table, d),
        Err(ViewError::WrongKind { .. }) if !value_kind => {}
        r => panic!("a {d}-axis {} table viewed with another dimension: {r:?}", kind.name()),
    }
    match d {
        1 => {
            check_view::<1>(t, probe);
        }
        2 => {
            check_view::<2>(t, probe);
        }
        3 => {
            if let Some((view, states)) = check_view::<3>(t, probe) {
                check_supervisor(t, &view, &states, probe);
            }
        }
        4 => {
            check_view::<4>(t, probe);
        }
        5 => {
            if let Some((view, states)) = check_view::<5>(t, probe) {
                check_car(t, &view, &states, probe);
            }
        }
        6 => {
            check_view::<6>(t, probe);
        }
        7 => {
            check_view::<7>(t, probe);
        }
        8 => {
            check_view::<8>(t, probe);
        }
        n => panic!("the reader accepted {n} axes"),
    }
    check_capture(t, probe);
}

fn fits_f32(v: f64) -> bool {
    v.is_finite() && v.abs() <= f64::from(f32::MAX)
}

fn check_format(t: &Table<'_>) {
    let mut nodes = 1u64;
    for a in t.axes() {
        assert!(a.lo.is_finite() && a.hi.is_finite() && a.lo < a.hi, "{a:?}");
        assert!((2..=MAX_AXIS_NODES).contains(&a.n), "{a:?}");
        assert!(a.check_f32().is_ok(), "{a:?}");
        nodes = nodes.checked_mul(a.n).expect("node count overflows");
    }
    assert_eq!(t.nodes(), nodes);
    assert!(t.params().iter().all(|p| fits_f32(*p)), "{:?}", t.params());
    for (i, s) in t.scalars().iter().enumerate() {
        assert!(fits_f32(s.value), "scalar {} = {}", s.name(), s.value);
        let name = s.name();
        assert!(!name.is_empty() && name.len() <= 24 && name.as_bytes()[0].is_ascii_lowercase(), "{name:?}");
        assert!(t.scalars()[..i].iter().all(|o| o.name() != name), "duplicate scalar {name}");
        assert_eq!(t.scalar(name), Some(s.value));
    }
    let len = t.bytes().len() as u64;
    let mut end = HEADER_LEN as u64;
    for info in t.sections() {
        let s = t.section(info.kind).expect("a listed section reads");
        assert_eq!(s.bytes.len() as u64, info.length);
        assert!(info.offset.is_multiple_of(64) && info.offset >= end && info.offset + info.length <= len);
        end = info.offset + info.length;
        assert_eq!(info.elements() * info.dtype.size(), info.length);
        assert_eq!(info.shape().iter().product::<u64>(), info.elements());
        let strict = matches!(
            info.kind,
            SectionKind::Value | SectionKind::Times | SectionKind::ValueSlices | SectionKind::WindowStart
        );
        let ok = |x: f64| if strict { x.is_finite() } else { !x.is_nan() && x != f64::NEG_INFINITY };
        match info.dtype {
            Dtype::F32 => {
                let v = s.as_f32().expect("f32 section casts");
                assert!(s.as_f64().is_none() && s.as_u32().is_none());
                if info.kind != SectionKind::Metadata {
                    assert!(v.iter().all(|x| ok(f64::from(*x))), "{:?} holds a forbidden number", info.kind);
                }
            }
            Dtype::F64 => {
                let v = s.as_f64().expect("f64 section casts");
                if info.kind != SectionKind::Metadata {
                    assert!(v.iter().all(|x| ok(*x)), "{:?} holds a forbidden number", info.kind);
                }
            }
            Dtype::U32 => assert!(s.as_u32().is_some()),
            Dtype::U8 => assert!(s.as_f32().is_none()),
        }
    }
    assert_eq!(end, len, "the sections do not tile the file");
    if matches!(t.kind(), TableKind::ValueFunction | TableKind::TrackingErrorBound) {
        let v = t.section(SectionKind::Value).expect("a value table has a value section");
        let shape: Vec<u64> = t.axes().iter().map(|a| a.n).collect();
        assert_eq!(v.info.shape(), &shape[..]);
    }
}

fn check_metadata(m: &[u8]) {
    match Metadata::decode(m) {
        Ok(meta) => {
            // Encoding is canonical: what decodes re-encodes to bytes that decode the same.
            let once = meta.encode().expect("decoded metadata encodes");
            let again = Metadata::decode(&once).expect("re-encoded metadata decodes");
            assert_eq!(again.encode().expect("encodes"), once);
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
}

/// Smallest and largest stored value.
#[derive(Clone, Copy, Debug)]
struct Hull {
    lo: f32,
    hi: f32,
}

impl Hull {
    fn of(v: &[f32]) -> Self {
        Self::with_nodes(v).0
    }
    /// The hull and where its ends are stored.
    fn with_nodes(v: &[f32]) -> (Self, [usize; 2]) {
        let (mut lo, mut hi, mut at) = (f32::MAX, -f32::MAX, [0usize; 2]);
        for (i, &x) in v.iter().enumerate() {
            if x < lo {
                (lo, at[0]) = (x, i);
            }
            if x > hi {
                (hi, at[1]) = (x, i);
            }
        }
        // A table of one value only: both ends there.
        (Self { lo: lo.min(hi), hi: hi.max(lo) }, at)
    }
    fn holds(&self, v: f32) -> bool {
        let slack = HULL_TOL * self.lo.abs().max(self.hi.abs()).max(1.0);
        v.is_finite() && v >= self.lo - slack && v <= self.hi + slack
    }
    /// Whether no lerp of two stored values can overflow.
    fn small(&self) -> bool {
        self.lo >= -1e38 && self.hi <= 1e38
    }
}

/// A model's input boxes.
#[derive(Clone, Copy, Debug)]
struct InputBox {
    lo: [f32; MAX_INPUTS],
    hi: [f32; MAX_INPUTS],
    len: usize,
}

impl InputBox {
    fn new<const M: usize>(lo: &[f32; M], hi: &[f32; M]) -> Self {
        let mut b = Self { lo: [0.0; MAX_INPUTS], hi: [0.0; MAX_INPUTS], len: M };
        b.lo[..M].copy_from_slice(lo);
        b.hi[..M].copy_from_slice(hi);
        for (l, h) in b.lo[..M].iter().zip(&b.hi[..M]) {
            assert!(l.is_finite() && h.is_finite() && l <= h, "a model's box is [{l}, {h}]");
        }
        b
    }
    fn holds(&self, u: &[f32], slack: f32) -> bool {
        u.len() == self.len
            && u.iter().zip(&self.lo).zip(&self.hi).all(|((v, l), h)| {
                let s = slack * l.abs().max(h.abs()).max(1.0);
                v.is_finite() && *v >= l - s && *v <= h + s
            })
    }
    fn mid(&self) -> InputVec {
        let m: Vec<f32> = self.lo[..self.len].iter().zip(&self.hi).map(|(l, h)| l / 2.0 + h / 2.0).collect();
        InputVec::from_slice(&m).expect("at most MAX_INPUTS")
    }
    fn check(&self, u: &InputVec, what: &str) {
        assert!(self.holds(u.as_slice(), 0.0), "{what} {:?} outside the box {self:?}", u.as_slice());
    }
}

fn boxes_of<S, const N: usize, const M: usize, const K: usize>(s: &S) -> (InputBox, InputBox)
where
    S: ControlAffine<f32, N, M, K>,
{
    let (c, d) = (s.control_bounds(), s.disturbance_bounds());
    (InputBox::new(&c.lo, &c.hi), InputBox::new(&d.lo, &d.hi))
}

/// The control and disturbance boxes of a model.
fn boxes(m: &Model) -> (InputBox, InputBox) {
    match m {
        Model::DoubleIntegrator(s) => boxes_of(s),
        Model::Air3d(s) => boxes_of(s),
        Model::PlanarPointMass(s) => boxes_of(s),
        Model::SpatialPointMass(s) => boxes_of(s),
        Model::DubinsCar(s) => boxes_of(s),
        Model::TrackingIntegrator(s) => boxes_of(s),
        Model::PlanarTrackingIntegrator(s) => boxes_of(s),
        Model::QuadrotorLateral(s) => boxes_of(s),
        Model::QuadrotorVertical(s) => boxes_of(s),
        Model::DynamicCarRelative(s) => boxes_of(s),
    }
}

/// What the checks of one view share.
struct Ctx<'a, const D: usize> {
    axes: &'a [Axis],
    hull: Hull,
    boxes: Option<(InputBox, InputBox)>,
}

impl<const D: usize> Ctx<'_, D> {
    /// The first non-periodic axis whose `f32` bounds do not hold `x` (finite).
    fn first_out(&self, x: &[f32; D]) -> Option<usize> {
        self.axes.iter().zip(x).position(|(a, &c)| !(a.periodic || (c >= a.lo as f32 && c <= a.hi as f32)))
    }
    fn in_domain(&self, x: &[f32; D]) -> bool {
        x.iter().all(|c| c.is_finite()) && self.first_out(x).is_none()
    }
}

/// The states every view is asked at.
fn states<const D: usize>(axes: &[Axis], extremes: [usize; 2], probe: &Probe) -> Vec<[f32; D]> {
    let lo: [f64; D] = core::array::from_fn(|k| axes[k].lo);
    let hi: [f64; D] = core::array::from_fn(|k| axes[k].hi);
    let dx: [f64; D] = core::array::from_fn(|k| axes[k].spacing());
    let mid: [f32; D] = core::array::from_fn(|k| (lo[k] / 2.0 + hi[k] / 2.0) as f32);
    let with = |k: usize, v: f32| {
        let mut x = mid;
        x[k] = v;
        x
    };
    let mut out = vec![mid, lo.map(|v| v as f32), hi.map(|v| v as f32)];
    if D <= 3 {
        for c in 1..(1usize << D) - 1 {
            out.push(core::array::from_fn(|k| if c >> k & 1 == 1 { hi[k] as f32 } else { lo[k] as f32 }));
        }
    }
    // Just outside, each axis in turn: half a cell and one ulp beyond either bound.
    for i in 0..D.max(4) {
        let k = i % D;
        let (l, h) = (lo[k] as f32, hi[k] as f32);
        let v = match i % 4 {
            0 => (lo[k] - dx[k] / 2.0) as f32,
            1 => (hi[k] + dx[k] / 2.0) as f32,
            2 => l.next_down(),
            _ => h.next_up(),
        };
        out.push(with(k, v));
    }
    out.push(with(D - 1, f32::NAN));
    for i in 0..3 {
        out.push(with(i % D, SPECIAL[(1 + i + probe.floats.len()) % SPECIAL.len()]));
    }
    out.push([f32::NAN; D]);
    // NaN on the last axis with the first beyond the grid: the NaN is named.
    let mut x = with(D - 1, f32::NAN);
    x[0] = (hi[0] + 10.0 * dx[0]) as f32;
    out.push(x);
    // The nodes of the extreme values, and the cells above them, where lerps of large values
    // of opposite signs meet.
    let node = |flat: usize, half: f64| -> [f32; D] {
        let mut rest = flat;
        let mut x = [0.0f32; D];
        for k in (0..D).rev() {
            let n = axes[k].n as usize;
            x[k] = (lo[k] + ((rest % n) as f64 + half) * dx[k]) as f32;
            rest /= n;
        }
        x
    };
    for flat in extremes {
        out.push(node(flat, 0.0));
        out.push(node(flat, 0.5));
    }
    // From the probe: raw states, fractions of the grid, and one axis at a time.
    let nf = probe.floats.len();
    for i in 0..(nf / D).min(4) {
        out.push(core::array::from_fn(|k| probe.floats[i * D + k]));
    }
    for i in 0..(nf / D).clamp(2, 4) {
        out.push(core::array::from_fn(|k| {
            let f = f64::from(probe.f(i * D + k));
            (lo[k] + f * (hi[k] - lo[k])) as f32
        }));
    }
    for i in 0..nf.min(4) {
        out.push(with(i % D, probe.f(i)));
    }
    out
}

/// Builds the view (checking why one is refused), then checks every entry point at every
/// state under both policies. Returns the view and the states for the dimension's extras.
fn check_view<'a, const D: usize>(t: &Table<'a>, probe: &Probe) -> Option<(ValueTable<'a, D>, Vec<[f32; D]>)> {
    let view = match ValueTable::<D>::new(t) {
        Ok(v) => v,
        Err(e) => {
            let _ = e.to_string();
            match e {
                ViewError::WrongKind { .. } => {
                    assert!(!matches!(t.kind(), TableKind::ValueFunction | TableKind::TrackingErrorBound));
                }
                ViewError::ValueDtype => {
                    assert_ne!(t.section(SectionKind::Value).map(|s| s.info.dtype), Some(Dtype::F32));
                }
                ViewError::Model(_) | ViewError::ModelDimension { .. } => assert_ne!(t.model_id(), 0),
                other => panic!("a table the reader accepted is refused as a view: {other:?}"),
            }
            check_tracker_refused::<D>(t);
            return None;
        }
    };
    assert!(matches!(t.kind(), TableKind::ValueFunction | TableKind::TrackingErrorBound));
    let values = t.section(SectionKind::Value).and_then(|s| s.as_f32()).expect("a view reads f32 values");
    let axes = t.axes();
    let (hull, extremes) = Hull::with_nodes(values);
    assert_eq!(view.policy(), DomainPolicy::Reject);
    assert_eq!(view.roles(), (t.control_role(), t.disturbance_role()));
    assert_eq!(view.model().is_some(), t.model_id() != 0);
    let expected = if t.control_role() == Role::Minimize { f32::MAX } else { -f32::MAX };
    assert_eq!(view.conservative_value(), expected);
    // A scan of the whole table: on large tables only when the input carries a probe, so
    // that the many mutations of a large seed's values stay fast.
    if values.len() <= 8192 || !probe.floats.is_empty() {
        let bmin = view.boundary_min();
        if axes.iter().all(|a| a.periodic) {
            assert_eq!(bmin, f32::MAX);
        } else {
            assert!(bmin.is_finite() && bmin >= hull.lo && bmin <= hull.hi, "boundary_min {bmin} outside {hull:?}");
        }
    }
    let ctx = Ctx::<D> { axes, hull, boxes: view.model().map(boxes) };
    let states = states::<D>(axes, extremes, probe);
    for (i, x) in states.iter().enumerate() {
        let p: [f32; D] = core::array::from_fn(|k| probe.f(i + k));
        for policy in [DomainPolicy::Reject, DomainPolicy::Conservative] {
            check_query(&view.with_policy(policy), x, &p, &ctx);
        }
        if let Some(m) = view.model() {
            check_model(m, x, &p, &ctx, t);
        }
    }
    check_trackers(t, &view, &states, probe, &ctx);
    Some((view, states))
}

fn check_query<const D: usize>(v: &ValueTable<'_, D>, x: &[f32; D], p: &[f32; D], ctx: &Ctx<'_, D>) {
    let policy = v.policy();
    let vg = v.value_and_gradient(x);
    let val = v.value(x);
    let ctl = v.optimal_control(x);
    let dist = v.optimal_disturbance(x);
    assert_eq!(v.gradient(x), vg.map(|s| s.gradient), "gradient and value_and_gradient at {x:?}");
    assert_eq!(v.is_inside(x), val.map(|v| v <= 0.0), "is_inside and value at {x:?}");
    if let Some(axis) = x.iter().position(|c| !c.is_finite()) {
        let e = Err(QueryError::NonFiniteState { axis });
        assert_eq!(vg.map(|_| ()), e, "value_and_gradient at {x:?}");
        assert_eq!(val.map(|_| ()), e, "value at {x:?}");
        assert_eq!(ctl.map(|_| ()), e, "optimal_control at {x:?}");
        assert_eq!(dist.map(|_| ()), e, "optimal_disturbance at {x:?}");
        assert!(v.optimal_control_for(x, &[0.5; D]).is_err() && v.optimal_disturbance_for(x, &[0.5; D]).is_err());
        return;
    }
    let out = ctx.first_out(x);
    match (out, policy) {
        (Some(axis), DomainPolicy::Reject) => {
            let e = Err(QueryError::OutOfDomain { axis });
            assert_eq!(vg.map(|_| ()), e, "value_and_gradient at {x:?}");
            assert_eq!(val.map(|_| ()), e, "value at {x:?}");
            assert_eq!(ctl.map(|_| ()), e, "optimal_control at {x:?}");
            assert_eq!(dist.map(|_| ()), e, "optimal_disturbance at {x:?}");
        }
        (Some(_), DomainPolicy::Conservative) => {
            assert_eq!(val, Ok(v.conservative_value()), "value outside the grid at {x:?}");
            match vg {
                Ok(s) => assert!(!s.in_domain && s.value == v.conservative_value(), "{s:?} at {x:?}"),
                Err(e) => assert_eq!(e, QueryError::NonFiniteAnswer { what: "gradient" }, "at {x:?}"),
            }
        }
        (None, _) => {
            match vg {
                Ok(s) => {
                    assert!(s.in_domain, "in_domain false at {x:?}");
                    assert!(ctx.hull.holds(s.value), "value {} outside the stored {:?} at {x:?}", s.value, ctx.hull);
                    assert_eq!(val, Ok(s.value), "value and value_and_gradient at {x:?}");
                }
                Err(QueryError::NonFiniteAnswer { what: "gradient" }) => {}
                Err(e) => {
                    assert_eq!(e, QueryError::NonFiniteAnswer { what: "value" }, "at {x:?}");
                    assert!(val.is_err(), "value_and_gradient says {e:?}, value answers {val:?}");
                }
            }
            match val {
                Ok(y) => assert!(ctx.hull.holds(y), "value {y} outside the stored {:?} at {x:?}", ctx.hull),
                Err(e) => {
                    assert_eq!(e, QueryError::NonFiniteAnswer { what: "value" }, "at {x:?}");
                    assert!(!ctx.hull.small(), "no value at {x:?} inside a grid of values {:?}", ctx.hull);
                }
            }
        }
    }
    if let Ok(s) = vg {
        assert!(s.gradient.iter().all(|g| g.is_finite()), "gradient {:?} at {x:?}", s.gradient);
        assert_eq!(s.inside(), s.value <= 0.0);
        match ctx.boxes {
            None => {
                assert_eq!(ctl, Err(QueryError::NoModel));
                assert_eq!(dist, Err(QueryError::NoModel));
            }
            Some((cb, db)) => {
                assert_eq!(ctl, v.optimal_control_for(x, &s.gradient), "optimal_control at {x:?}");
                assert_eq!(dist, v.optimal_disturbance_for(x, &s.gradient), "optimal_disturbance at {x:?}");
                if let Ok(u) = ctl {
                    cb.check(&u, "control");
                }
                if let Ok(d) = dist {
                    db.check(&d, "disturbance");
                }
            }
        }
    } else {
        assert!(ctl.is_err() && dist.is_err(), "an input answered where the gradient is not: {vg:?}");
    }
    // An arbitrary gradient.
    let pf = p.iter().all(|c| c.is_finite());
    for (r, b) in [
        (v.optimal_control_for(x, p), ctx.boxes.map(|b| b.0)),
        (v.optimal_disturbance_for(x, p), ctx.boxes.map(|b| b.1)),
    ] {
        match (r, b) {
            (Ok(u), Some(b)) => {
                assert!(pf, "answered for the gradient {p:?}");
                b.check(&u, "input");
            }
            (Ok(u), None) => panic!("an input {u:?} without a model"),
            (Err(e), _) => assert!(!pf || matches!(e, QueryError::Model(_) | QueryError::NoModel), "{e:?}"),
        }
    }
}

fn check_model<const D: usize>(m: &Model, x: &[f32; D], p: &[f32; D], ctx: &Ctx<'_, D>, t: &Table<'_>) {
    assert_eq!(m.state_dim(), D);
    let (cb, db) = ctx.boxes.expect("a model has boxes");
    let (nu, nd) = (m.id().control_dim(), m.id().disturbance_dim());
    assert_eq!((cb.len, db.len), (nu, nd));
    let finite = x.iter().chain(p).all(|c| c.is_finite());
    for roles in
        [(t.control_role(), t.disturbance_role()), (Role::Maximize, Role::Minimize), (Role::Absent, Role::Absent)]
    {
        match m.hamiltonian(x, p, roles.0, roles.1) {
            Ok(h) => assert!(finite && h.is_finite(), "hamiltonian {h} at {x:?}, {p:?}"),
            Err(e) => assert!(matches!(e, ModelError::NonFinite { .. }), "{e:?}"),
        }
        for (role, r, b) in
            [(roles.0, m.optimal_control(x, p, roles.0), cb), (roles.1, m.optimal_disturbance(x, p, roles.1), db)]
        {
            match r {
                Ok(u) => {
                    assert!(finite, "an input for {x:?}, {p:?}");
                    b.check(&u, role.name());
                }
                Err(e) => assert!(matches!(e, ModelError::NonFinite { .. }), "{e:?}"),
            }
        }
    }
    if D > 1 {
        assert!(matches!(
            m.hamiltonian(&x[1..], &p[1..], Role::Maximize, Role::Minimize),
            Err(ModelError::StateDim { .. })
        ));
    }
    let mut f = [0.0f32; D];
    let (cm, dm) = (cb.mid(), db.mid());
    let raw: Vec<f32> = (0..MAX_INPUTS).map(|k| p[k % D]).collect();
    for (u, d) in [(cm.as_slice(), dm.as_slice()), (&raw[..nu], &raw[..nd]), (&cb.hi[..nu], &db.lo[..nd])] {
        if m.dynamics(x, u, d, &mut f).is_ok() {
            assert!(f.iter().all(|c| c.is_finite()), "dynamics {f:?} at {x:?}, {u:?}, {d:?}");
            assert!(x.iter().chain(u).chain(d).all(|c| c.is_finite()), "dynamics answered for {x:?}, {u:?}, {d:?}");
        }
    }
    assert!(m.dynamics(x, &raw[..nu + 1], dm.as_slice(), &mut f).is_err(), "dynamics with a control too long");
}

/// Why `Tracker::<D>::new` refused a table no view can read.
fn check_tracker_refused<const D: usize>(t: &Table<'_>) {
    match Tracker::<D>::new(t) {
        Ok(_) => panic!("a tracker on a table no view reads"),
        Err(e) => {
            let _ = e.to_string();
        }
    }
}

fn check_trackers<const D: usize>(
    t: &Table<'_>,
    view: &ValueTable<'_, D>,
    states: &[[f32; D]],
    probe: &Probe,
    ctx: &Ctx<'_, D>,
) {
    let teb = t.scalar("teb");
    let voa = t.scalar("value_at_origin");
    let tr = match Tracker::<D>::new(t) {
        Ok(tr) => tr,
        Err(e) => {
            let _ = e.to_string();
            match e {
                TrackerError::NotTracking { .. } => assert_ne!(t.kind(), TableKind::TrackingErrorBound),
                TrackerError::NoModel => assert!(view.model().is_none()),
                TrackerError::Roles { control } => assert_ne!(control, Role::Minimize),
                TrackerError::Scalar { name } => {
                    assert!(t.scalar(name).is_none(), "scalar {name} is {:?}", t.scalar(name))
                }
                other => panic!("Tracker::new on a viewable table: {other:?}"),
            }
            return;
        }
    };
    assert_eq!(t.kind(), TableKind::TrackingErrorBound);
    assert_eq!(view.roles().0, Role::Minimize);
    let (teb, voa) = (teb.expect("teb") as f32, voa.expect("value_at_origin") as f32);
    assert_eq!((tr.teb(), tr.value_at_origin(), tr.level()), (teb, voa, teb));
    assert_eq!(tr.table().policy(), DomainPolicy::Reject);
    let mut trackers = vec![tr];
    for level in [voa, teb / 2.0 + voa / 2.0, probe.f(0), f32::NAN, f32::INFINITY, teb.next_down()] {
        let ok = level.is_finite() && level >= teb && level <= voa;
        let r = tr.with_level(level);
        assert_eq!(r.is_ok(), ok, "with_level({level}) with teb {teb}, value_at_origin {voa}: {r:?}");
        if let Ok(l) = r {
            assert_eq!(l.level(), level);
            for band in [(level - teb) / 2.0, level - teb, probe.f(1), -1.0, f32::NAN, 0.0] {
                let ok = band.is_finite() && band >= 0.0 && level - band >= teb;
                let b = l.with_band(band);
                assert_eq!(b.is_ok(), ok, "with_band({band}) below {level}, teb {teb}: {b:?}");
                if let Ok(b) = b {
                    trackers.push(b);
                }
            }
            trackers.push(l);
        }
    }
    trackers.truncate(2);
    let (cb, _) = ctx.boxes.expect("a tracker has a model");
    for (j, tr) in trackers.iter().enumerate() {
        for (i, x) in states.iter().enumerate() {
            check_tracker_at(tr, x, i + j, probe, ctx, &cb);
        }
    }
}

fn check_tracker_at<const D: usize>(
    tr: &Tracker<'_, D>,
    x: &[f32; D],
    i: usize,
    probe: &Probe,
    ctx: &Ctx<'_, D>,
    cb: &InputBox,
) {
    let view = tr.table();
    let level = tr.level();
    let c = tr.control(x);
    match c {
        Ok(s) => {
            assert!(ctx.in_domain(x), "a tracker answered outside the grid at {x:?}");
            assert!(ctx.hull.holds(s.value), "tracker value {} outside {:?}", s.value, ctx.hull);
            assert_eq!((s.inside, s.weight), (s.value <= level, 1.0));
            cb.check(&s.control, "tracking control");
            let vg = view.value_and_gradient(x).expect("the tracker read it");
            assert_eq!(vg.value, s.value);
            assert_eq!(view.optimal_control_for(x, &vg.gradient), Ok(s.control));
        }
        Err(e) => {
            if !x.iter().all(|c| c.is_finite()) {
                assert!(matches!(e, QueryError::NonFiniteState { .. }), "{e:?} at {x:?}");
            } else if !ctx.in_domain(x) {
                assert!(matches!(e, QueryError::OutOfDomain { .. }), "{e:?} at {x:?}");
            }
        }
    }
    match tr.is_inside(x) {
        Ok(b) => assert_eq!(Ok(b), view.value(x).map(|v| v <= level)),
        Err(_) => assert!(c.is_err()),
    }
    let raw: Vec<f32> = (0..cb.len).map(|k| probe.f(i + k)).collect();
    let raw = InputVec::from_slice(&raw).expect("short");
    let wrong = InputVec::from_slice(&[0.0; MAX_INPUTS][..(cb.len + 1).min(MAX_INPUTS)]).expect("short");
    for (perf, in_box) in [(cb.mid(), true), (raw, cb.holds(raw.as_slice(), 0.0)), (wrong, false)] {
        let b = tr.blend(x, &perf);
        let finite = perf.as_slice().iter().all(|v| v.is_finite());
        match b {
            Ok(s) => {
                assert!(finite, "blend answered for the command {perf:?}");
                assert!(ctx.hull.holds(s.value), "blend value {} outside {:?}", s.value, ctx.hull);
                assert!((0.0..=1.0).contains(&s.weight), "weight {}", s.weight);
                assert_eq!(s.inside, s.value <= level);
                let opt = c.expect("blend answered where control did not");
                if s.weight == 1.0 {
                    assert_eq!(s.control, opt.control);
                } else {
                    assert_eq!(perf.as_slice().len(), cb.len);
                    assert!(s.control.as_slice().iter().all(|v| v.is_finite()), "{s:?}");
                    if in_box {
                        assert!(
                            cb.holds(s.control.as_slice(), 1e-6),
                            "blend of two commands in the box left it: {s:?}"
                        );
                    }
                    if s.weight == 0.0 && in_box {
                        assert_eq!(s.control, perf);
                    }
                }
            }
            Err(e) => {
                if !finite {
                    assert_eq!(e, QueryError::NonFiniteInput { what: "performance command" });
                } else if in_box {
                    assert!(c.is_err(), "blend of a command in the box refused ({e:?}) where control answers");
                }
            }
        }
    }
    if tr.blend(x, &InputVec::new(&[f32::NAN])).is_ok() {
        panic!("blend answered for a NaN command");
    }
}

/// The air3D supervisor on a 3-axis table: when it builds, and its rules tick by tick.
fn check_supervisor(t: &Table<'_>, view: &ValueTable<'_, 3>, states: &[[f32; 3]], probe: &Probe) {
    let air3d = matches!(view.model(), Some(Model::Air3d(_)));
    let bmin = view.boundary_min();
    let builds = |leave: f32| air3d && view.roles().0 == Role::Maximize && bmin > leave;
    let pairs = [(0.05, 0.2), (bmin / 4.0, bmin / 2.0), (probe.f(0), probe.f(1)), (0.2, 0.05), (f32::NAN, 1.0)];
    let mut built = Vec::new();
    for (enter, leave) in pairs {
        let r = Air3dSupervisor::new(t, enter, leave);
        let valid = enter.is_finite() && leave.is_finite() && enter > 0.0 && enter < leave;
        match r {
            Err(SupervisorError::Thresholds { .. }) => assert!(!valid),
            Err(e) => {
                let _ = e.to_string();
                assert!(valid && !builds(leave), "Air3dSupervisor::new({enter}, {leave}) refused: {e:?}");
            }
            Ok(s) => {
                assert!(valid && builds(leave), "Air3dSupervisor::new({enter}, {leave}) built");
                assert_eq!((s.thresholds(), s.mode(), s.lookahead()), ((enter, leave), Mode::Track, 0.0));
                built.push(s);
            }
        }
    }
    for alpha in [0.1, bmin / 2.0, probe.f(2), -1.0] {
        match Air3dSupervisor::single_threshold(t, alpha) {
            Ok(s) => {
                assert!(alpha.is_finite() && alpha > 0.0 && builds(alpha));
                built.push(s);
            }
            Err(e) => assert!(!(alpha.is_finite() && alpha > 0.0 && builds(alpha)), "{e:?}"),
        }
    }
    let Some(&Model::Air3d(game)) = view.model() else { return };
    let reject = view.with_policy(DomainPolicy::Reject);
    let reach = 2.0 * (game.evader_speed + game.pursuer_speed);
    for (j, sup) in built.into_iter().take(2).enumerate() {
        for period in [if j == 0 { 0.0 } else { f32::NAN }, if j == 0 { 0.08 } else { probe.f(j + 3).abs() }] {
            let mut s = sup.with_lookahead(period);
            let expected = if period.is_finite() && period > 0.0 { period } else { 0.0 };
            assert_eq!(s.lookahead(), expected);
            let (enter, leave) = s.thresholds();
            for (i, x) in states.iter().enumerate() {
                let before = s.mode();
                let nominal = if i % 7 == 6 { f32::NAN } else { probe.f(i + j) };
                let filtered = i % 2 == 0;
                let r = if filtered {
                    s.filter(x, nominal).map(|d| (d.mode, d.value, d.switched, Some(d.control)))
                } else {
                    s.update(x).map(|v| (v.mode, v.value, v.switched, v.evasive))
                };
                let finite = x.iter().all(|c| c.is_finite());
                let (mode, value, switched, control) = match r {
                    Ok(r) => r,
                    Err(e) => {
                        if !finite || (filtered && !nominal.is_finite()) {
                            assert_eq!(s.mode(), before, "an error on a non-finite input changed the mode");
                        }
                        if filtered && !nominal.is_finite() {
                            assert_eq!(e, QueryError::NonFiniteInput { what: "nominal command" });
                        }
                        continue;
                    }
                };
                assert!(finite && (!filtered || nominal.is_finite()), "supervisor answered for {x:?}, {nominal}");
                assert_eq!(mode, s.mode());
                assert_eq!(switched, mode != before);
                match reject.value(x) {
                    Ok(v) => assert_eq!(value, v, "supervisor value at {x:?}"),
                    Err(QueryError::OutOfDomain { .. }) => {
                        assert_eq!(value, f32::MAX);
                        assert_eq!(mode, Mode::Track, "avoiding a pursuer beyond the grid");
                    }
                    Err(e) => panic!("supervisor answered where the table does not: {e:?}"),
                }
                match (before, mode) {
                    (Mode::Avoid, Mode::Track) => assert!(value > leave),
                    (Mode::Avoid, Mode::Avoid) => assert!(value <= leave),
                    (Mode::Track, Mode::Avoid) => {
                        assert!(value <= enter || (expected > 0.0 && value <= enter + reach * expected), "{value}")
                    }
                    (Mode::Track, Mode::Track) => assert!(value > enter),
                }
                let we = game.evader_turn_rate;
                match (mode, filtered, control) {
                    (Mode::Track, true, Some(u)) => assert_eq!(u.to_bits(), nominal.to_bits()),
                    (Mode::Track, false, e) => assert_eq!(e, None),
                    (Mode::Avoid, _, Some(u)) => assert!(u.is_finite() && u.abs() <= we, "evasive {u}, bound {we}"),
                    other => panic!("supervisor answered {other:?}"),
                }
            }
        }
    }
}

/// The 5D car tracker on a 5-axis table.
fn check_car(t: &Table<'_>, view: &ValueTable<'_, 5>, states: &[[f32; 5]], probe: &Probe) {
    let Ok(tr) = Tracker::<5>::new(t) else { return };
    let car = DynamicCarTracker::new(tr);
    let is_car = matches!(view.model(), Some(Model::DynamicCarRelative(_)));
    assert_eq!(car.is_ok(), is_car, "{car:?}");
    let Ok(car) = car else { return };
    let hull = Hull::of(t.section(SectionKind::Value).and_then(|s| s.as_f32()).expect("values"));
    let (cb, _) = boxes(view.model().expect("car"));
    let cars = [Ok(car), tr.with_level(tr.value_at_origin()).and_then(DynamicCarTracker::new)];
    for car in cars.into_iter().flatten() {
        for (i, x) in states.iter().enumerate() {
            for planner in [[0.0; 3], [probe.f(i), probe.f(i + 1), probe.f(i + 2)]] {
                let rel = DynamicCarTracker::relative(x, &planner);
                let r = car.control(x, &planner);
                assert_eq!(r, car.tracker().control(&rel));
                if let Ok(s) = r {
                    assert!(hull.holds(s.value), "car value {} outside {hull:?}", s.value);
                    cb.check(&s.control, "car control");
                }
                let b = car.blend(x, &planner, &cb.mid());
                assert_eq!(b, car.tracker().blend(&rel, &cb.mid()));
                if let Ok(s) = b {
                    assert!(cb.holds(s.control.as_slice(), 1e-6), "car blend {s:?}");
                }
            }
        }
    }
}

/// The 10D quadrotor's decomposed tracker on a lateral (4-axis) and a vertical (2-axis) table.
pub fn check_quadrotor(lateral: &Table<'_>, vertical: &Table<'_>, probe: &Probe) {
    let (Ok(x), Ok(z)) = (Tracker::<4>::new(lateral), Tracker::<2>::new(vertical)) else { return };
    let lat = matches!(x.table().model(), Some(Model::QuadrotorLateral(_)));
    let vert = matches!(z.table().model(), Some(Model::QuadrotorVertical(_)));
    let q = QuadrotorTracker::new(x, x, z);
    assert_eq!(q.is_ok(), lat && vert, "{q:?}");
    let Ok(q) = q else { return };
    assert_eq!(q.bound_box(), [x.level(), x.level(), z.level()]);
    let value = |t: &Table<'_>| Hull::of(t.section(SectionKind::Value).and_then(|s| s.as_f32()).expect("values"));
    let (hx, hz) = (value(lateral), value(vertical));
    let mut states: Vec<[f32; 10]> = vec![[0.0; 10], [f32::NAN; 10]];
    states.extend((0..4).map(|i| core::array::from_fn(|k| probe.f(10 * i + k) * 0.1)));
    states.extend((0..2).map(|i| core::array::from_fn(|k| probe.f(10 * i + k))));
    for (i, s) in states.iter().enumerate() {
        let planner = [probe.f(i), probe.f(i + 1), probe.f(i + 2)];
        let r = q.control(s, &planner);
        let (rx, ry, rz) = QuadrotorTracker::relative(s, &planner);
        let chains = (x.control(&rx), x.control(&ry), z.control(&rz));
        match (r, chains) {
            (Ok(step), (Ok(a), Ok(b), Ok(c))) => {
                assert_eq!(step.values, [a.value, b.value, c.value]);
                assert_eq!(step.inside, a.inside && b.inside && c.inside);
                let first = |s: &reachtab_runtime::tracker::TrackStep| s.control.as_slice()[0];
                assert_eq!(step.control, [first(&a), first(&b), first(&c)]);
                assert!(hx.holds(a.value) && hx.holds(b.value) && hz.holds(c.value), "{step:?}");
            }
            (Err(_), (a, b, c)) => assert!(a.is_err() || b.is_err() || c.is_err(), "quadrotor refused {s:?}"),
            (Ok(step), _) => panic!("quadrotor answered {step:?} where a chain does not"),
        }
    }
}

/// Capture-set tables: parameters, membership, the override and the estimator.
fn check_capture(t: &Table<'_>, probe: &Probe) {
    let c = match CaptureTable::from_table(t) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.to_string();
            return;
        }
    };
    assert_eq!(t.kind(), TableKind::CaptureSet);
    assert_eq!(t.axes().len(), 4 + c.delay());
    let params = c.to_params();
    assert_eq!(&params[..], t.params(), "to_params is not what the table stores");
    assert_eq!(CaptureTable::from_params(&params), Ok(c));
    let m = c.model();
    let p = m.params();
    let (lo, hi) = (p.u_low, p.u_high);
    assert!(m.is_bad(f64::NAN, 0.0) && m.is_bad(0.0, f64::INFINITY));
    let [[l1, h1], [l2, h2]] = p.bad;
    let (vmin, vmax) = (p.vmin, p.vmax);
    let vmid = vmin / 2.0 + vmax / 2.0;
    let mut states: Vec<[f64; 4]> = vec![
        [l1 - 2.0 * (h1 - l1), vmid, l2 - 2.0 * (h2 - l2), vmid],
        [l1 - (h1 - l1) / 2.0, vmax, l2 - (h2 - l2) / 3.0, vmin],
        [l1 / 2.0 + h1 / 2.0, vmid, l2 / 2.0 + h2 / 2.0, vmid],
        [h1 + 1.0, vmid, h2 + 1.0, vmid],
        [l1, 0.0, l2, vmid],
        [l1, 2.0 * vmax, l2, 1e300],
        [f64::NAN, vmid, l2, vmid],
    ];
    if let (Some(a), Some(b), Some(c2), Some(d)) = (probe.d(0), probe.d(1), probe.d(2), probe.d(3)) {
        states.push([a, b, c2, d]);
    }
    states.push(core::array::from_fn(|k| {
        let f = f64::from(probe.f(k));
        match k {
            0 => l1 + f * (h1 - l1),
            2 => l2 + f * (h2 - l2),
            _ => vmin + f.abs() * (vmax - vmin),
        }
    }));
    let d = c.delay();
    let flights: [Vec<f64>; 4] =
        [vec![lo; d], vec![hi; d], (0..d).map(|k| f64::from(probe.f(k + 4))).collect(), vec![f64::NAN; d]];
    // Farther than MAX_STEPS samples from the area (with the paper's numbers): the longest search.
    let _ = c.in_capture([l1 - 1e9, vmin, l2, vmax], &flights[0], Estimate::AB);
    for x in &states {
        let finite = x.iter().all(|c| c.is_finite());
        for (j, fl) in flights.iter().enumerate() {
            let fl_finite = fl.iter().all(|u| u.is_finite());
            let mut member = [false; 3];
            for (k, e) in Estimate::ALL.into_iter().enumerate() {
                let inside = c.in_capture(*x, fl, e);
                assert_eq!(inside, m.in_capture_after(*x, fl, e, c.timing()));
                assert!(finite && fl_finite || inside, "non-finite {x:?}, {fl:?} answered outside");
                member[k] = inside;
                let sampled = m.in_capture_after(*x, fl, e, Timing::Sampled);
                let swept = m.in_capture_after(*x, fl, e, Timing::Swept);
                assert!(!sampled || swept, "in the sampled set but not the swept one: {x:?}, {fl:?}, {e:?}");
            }
            // Narrowing the estimate only shrinks the set.
            assert!(member[0] || !(member[1] || member[2]), "{x:?}, {fl:?}: AB/A/B = {member:?}");
            if j == 0 && d < MAX_DELAY {
                let mut longer = fl.clone();
                longer.push(lo);
                assert!(c.in_capture(*x, &longer, Estimate::AB), "wrong number of inputs in flight answered outside");
            }
        }
    }
    for initial in [0.0, lo, hi, f64::from(probe.f(9)), f64::NAN] {
        let r = c.exact_override(initial);
        assert_eq!(r.is_ok(), initial.is_finite(), "exact_override({initial})");
        let Ok(mut ov) = r else { continue };
        for (i, x) in states.iter().enumerate() {
            let e = Estimate::ALL[i % 3];
            let nominal = match i % 4 {
                0 => f64::from(probe.f(i)),
                1 => lo / 2.0 + hi / 2.0,
                2 => f64::NAN,
                _ => 1e300,
            };
            let in_flight: Vec<f64> = ov.in_flight().to_vec();
            assert_eq!(in_flight.len(), d);
            assert!(in_flight.iter().all(|u| (lo..=hi).contains(u)), "{in_flight:?}");
            let cap = ov.in_capture(*x, e);
            let dec = ov.decide(*x, e, nominal);
            assert!((lo..=hi).contains(&dec.commanded) && (lo..=hi).contains(&dec.applied), "{dec:?}");
            assert!(!dec.captured || (dec.overridden && dec.commanded == lo && cap), "{dec:?}, in capture {cap}");
            if !dec.overridden {
                assert!(nominal.is_finite() && dec.commanded == nominal.clamp(lo, hi), "{dec:?} for {nominal}");
            }
            if !x.iter().all(|c| c.is_finite()) {
                assert!(dec.captured, "{dec:?} at {x:?}");
            }
            match in_flight.first() {
                Some(first) => {
                    assert_eq!(dec.applied, *first);
                    assert_eq!(ov.in_flight().last(), Some(&dec.commanded));
                }
                None => assert_eq!(dec.applied, dec.commanded),
            }
        }
    }
    check_estimator::<3>(&c, probe);
    check_estimator::<4>(&c, probe);
    check_estimator::<22>(&c, probe);
}

fn check_estimator<const W: usize>(c: &CaptureTable, probe: &Probe) {
    let r = c.estimator::<W>();
    assert_eq!(r.is_ok(), c.window() + 2 == W, "estimator::<{W}> for window {}", c.window());
    let Ok(est) = r else { return };
    let m = c.model();
    let p = m.params();
    // Vehicle 2 in mode A, then in mode B, then a broken measurement, then the probe.
    for beta in [p.mode_a.beta, p.mode_b.beta, f64::NAN] {
        let mut e: ModeEstimator<W> = est;
        let mut seen = Seen { narrowed: None, fault: e.fault() };
        for k in 0..(W + 4) {
            let tk = k as f64 * p.dt;
            let pos = if k == W + 2 && beta.is_nan() { f64::NAN } else { 600.0 * tk + 0.5 * beta * tk * tk };
            let q = e.push(m, pos);
            seen.check(&e, q, pos);
        }
        for k in 0..probe.doubles.len().min(8) {
            let pos = probe.d(k).unwrap_or(0.0);
            let q = e.push(m, pos);
            seen.check(&e, q, pos);
        }
    }
}

/// What an estimator has said so far.
struct Seen {
    narrowed: Option<Estimate>,
    fault: bool,
}

impl Seen {
    fn check<const W: usize>(&mut self, e: &ModeEstimator<W>, q: Estimate, pos: f64) {
        assert_eq!(q, e.estimate());
        if !pos.is_finite() {
            assert!(e.fault() && q == Estimate::AB, "a non-finite position left {q:?}, fault {}", e.fault());
        }
        assert!(e.fault() || !self.fault, "a fault cleared");
        self.fault = e.fault();
        if e.fault() {
            assert_eq!(q, Estimate::AB, "a faulted estimator narrowed");
        }
        match (self.narrowed, q) {
            (Some(a), b) if b != a => assert!(e.fault() && b == Estimate::AB, "{a:?} became {b:?} without a fault"),
            (None, Estimate::A | Estimate::B) => self.narrowed = Some(q),
            _ => {}
        }
    }
}
