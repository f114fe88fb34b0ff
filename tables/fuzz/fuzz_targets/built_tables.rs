//! Structured input: one or two tables assembled by the writer (`TableBuilder`) from arbitrary
//! axes, values, models, parameters, roles and scalars, then the checks of `src/lib.rs`. Every
//! input the writer accepts is a valid table, so mutations are spent on the runtime rather
//! than on the header and the checksum. Two tables of the quadrotor's lateral and vertical
//! chains also drive `QuadrotorTracker`.
#![no_main]

use libfuzzer_sys::arbitrary::{self, Arbitrary};
use libfuzzer_sys::fuzz_target;
use reachtab_runtime::capture::{CAPTURE_PARAMS, CaptureTable, Intersection, Timing};
use reachtab_runtime::models::ModelId;
use reachtab_tables::{Axis, Role, SectionKind, Table, TableBuilder, TableKind};
use reachtab_tables_fuzz::{Probe, check_quadrotor, check_table};

/// Most grid nodes of a built table.
const MAX_NODES: u64 = 4096;

/// A number: mostly small and exact, sometimes of any magnitude, sometimes any `f64`.
#[derive(Arbitrary, Debug, Clone, Copy)]
enum Num {
    Small(i8),
    Scaled(i8, i8),
    Raw(f64),
}

impl Num {
    fn get(self) -> f64 {
        match self {
            Num::Small(i) => f64::from(i) / 4.0,
            Num::Scaled(m, e) => f64::from(m) * 10f64.powi(i32::from(e % 45)),
            Num::Raw(v) => v,
        }
    }
}

#[derive(Arbitrary, Debug)]
struct AxisSpec {
    lo: Num,
    span: Num,
    n: u8,
    periodic: bool,
}

#[derive(Arbitrary, Debug)]
enum Values {
    /// Distance-like from the centre, scaled and shifted: a zero level inside the grid.
    Bowl {
        scale: Num,
        offset: Num,
    },
    Constant(Num),
    /// Alternating `big` and `-big`: cells whose corners differ by more than `f32::MAX`.
    Alternate(Num),
    Raw(Vec<f32>),
}

#[derive(Arbitrary, Debug)]
struct Spec {
    kind: u8,
    model: u8,
    dims: u8,
    axes: [AxisSpec; 8],
    params: Vec<Num>,
    roles: u8,
    values: Values,
    pokes: Vec<(u16, f32)>,
    teb: Option<Num>,
    value_at_origin: Option<Num>,
    f64_values: bool,
}

#[derive(Arbitrary, Debug)]
struct Input {
    first: Spec,
    second: Option<Spec>,
    probe: Vec<f32>,
}

/// `partner`: the model of the other table, so that the quadrotor's two chain tables meet.
fn build(s: &Spec, partner: Option<u8>) -> Option<reachtab_tables::AlignedBytes> {
    let kind = match s.kind % 16 {
        0..=6 => TableKind::ValueFunction,
        7..=12 => TableKind::TrackingErrorBound,
        13 | 14 => TableKind::CaptureSet,
        _ => TableKind::Occupancy,
    };
    if kind == TableKind::CaptureSet {
        return build_capture(s);
    }
    let pick = match (partner, s.model % 2) {
        (Some(8), 0) => 9,
        (Some(9), 0) => 8,
        _ => s.model % 12,
    };
    let model = match pick {
        0 => None,
        11 => Some((u32::from(s.model) + 11, vec![1.0; 3], 1 + usize::from(s.dims % 8))),
        i => {
            let id = ModelId::ALL[usize::from(i - 1)];
            let mut p = vec![1.0; id.param_names().len()];
            for (k, v) in s.params.iter().enumerate().take(p.len() + 1) {
                match p.get_mut(k) {
                    Some(slot) => *slot = v.get(),
                    None => p.push(v.get()),
                }
            }
            // Now and then a grid of another dimension than the model's.
            let d = if s.dims >= 240 { 1 + usize::from(s.dims % 8) } else { id.state_dim() };
            Some((id as u32, p, d))
        }
    };
    let d = model.as_ref().map_or(1 + usize::from(s.dims % 8), |m| m.2);
    let mut axes = Vec::with_capacity(d);
    let mut nodes = 1u64;
    for a in &s.axes[..d] {
        let n = (2 + u64::from(a.n % 5)).min(MAX_NODES / nodes).max(2);
        nodes *= n;
        let lo = a.lo.get();
        let hi = lo + a.span.get().abs();
        axes.push(Axis { lo, hi, n, periodic: a.periodic });
    }
    let total = nodes as usize;
    let mut values: Vec<f32> = match &s.values {
        Values::Bowl { scale, offset } => (0..total)
            .map(|flat| {
                let mut rest = flat as u64;
                let mut r2 = 0.0f64;
                for a in axes.iter().rev() {
                    let i = rest % a.n;
                    rest /= a.n;
                    let t = i as f64 / (a.n - 1) as f64 - 0.5;
                    r2 += 4.0 * t * t;
                }
                ((r2.sqrt() - 0.5) * scale.get() + offset.get()) as f32
            })
            .collect(),
        Values::Constant(c) => vec![c.get() as f32; total],
        Values::Alternate(big) => {
            let b = big.get() as f32;
            (0..total).map(|i| if i % 2 == 0 { b } else { -b }).collect()
        }
        Values::Raw(v) if !v.is_empty() => (0..total).map(|i| v[i % v.len()]).collect(),
        Values::Raw(_) => vec![0.0; total],
    };
    for (i, v) in &s.pokes {
        values[usize::from(*i) % total] = *v;
    }
    let shape: Vec<u64> = axes.iter().map(|a| a.n).collect();
    let mut b = TableBuilder::new(kind, &axes);
    b = if s.f64_values {
        let v: Vec<f64> = values.iter().map(|x| f64::from(*x)).collect();
        b.section_f64(SectionKind::Value, &shape, &v)
    } else {
        b.section_f32(SectionKind::Value, &shape, &values)
    };
    if let Some((id, p, _)) = &model {
        b = b.model(*id, p);
    }
    let roles = match (kind, s.roles % 8) {
        (_, 0) => (Role::Maximize, Role::Minimize),
        (_, 1) => (Role::Absent, Role::Absent),
        (_, 2) => (Role::Minimize, Role::Minimize),
        (_, 3) => (Role::Maximize, Role::Maximize),
        (TableKind::TrackingErrorBound, _) => (Role::Minimize, Role::Maximize),
        (_, r) if r < 6 => (Role::Maximize, Role::Minimize),
        _ => (Role::Minimize, Role::Maximize),
    };
    b = b.roles(roles.0, roles.1);
    let teb = s.teb.map_or(0.1, Num::get);
    let voa = s.value_at_origin.map_or(teb + 0.5, Num::get);
    if kind == TableKind::TrackingErrorBound || s.teb.is_some() {
        b = b.scalar("teb", teb);
    }
    if kind == TableKind::TrackingErrorBound || s.value_at_origin.is_some() {
        b = b.scalar("value_at_origin", voa);
    }
    b.build().ok()
}

fn build_capture(s: &Spec) -> Option<reachtab_tables::AlignedBytes> {
    let base = CaptureTable::new(Intersection::paper(), Timing::Sampled, 0, 20, 1e-6).ok()?;
    let mut p = base.to_params().to_vec();
    for (k, v) in s.params.iter().enumerate() {
        // Each entry names a parameter with its small part and replaces it.
        let at = match v {
            Num::Small(i) | Num::Scaled(i, _) => usize::from(i.unsigned_abs()),
            Num::Raw(_) => k,
        } % CAPTURE_PARAMS;
        p[at] = match (at, v) {
            (14, Num::Small(i)) => f64::from(i.rem_euclid(2)),
            (15, Num::Small(i)) => f64::from(i.rem_euclid(9)),
            (16, Num::Small(i)) => f64::from(i.rem_euclid(30)),
            _ => v.get(),
        };
    }
    if s.dims == u8::MAX {
        p.push(0.0);
    }
    let delay = match p.get(15) {
        Some(&v) if (0.0..=8.0).contains(&v) && v.fract() == 0.0 => v as usize,
        _ => 0,
    };
    let axes: Vec<Axis> = (0..4 + delay).map(|_| Axis::bounded(0.0, 1.0, 2)).collect();
    TableBuilder::new(TableKind::CaptureSet, &axes).model(0, &p).build().ok()
}

fuzz_target!(|input: Input| {
    let probe = Probe::from_floats(input.probe);
    let first = build(&input.first, None);
    let second = input.second.as_ref().and_then(|s| build(s, Some(input.first.model % 12)));
    let tables: Vec<Table<'_>> = [first.as_ref(), second.as_ref()]
        .into_iter()
        .flatten()
        .map(|b| Table::from_bytes(b).expect("the writer's tables read back"))
        .collect();
    for t in &tables {
        check_table(t, &probe);
    }
    if let [a, b] = &tables[..] {
        check_quadrotor(a, b, &probe);
        check_quadrotor(b, a, &probe);
    }
});
