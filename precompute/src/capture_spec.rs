//! Capture-set specs (`[intersection]`, Verma & Del Vecchio) and their tables.
//!
//! The runtime computes membership exactly from the state (`reachtab_runtime::capture`), so a
//! capture-set table stores no per-node data: it records the intersection's parameters, the
//! timing of its sets (the paper's sample-time sets, or swept over each step), the delay its
//! states account for, and the estimator's window and tolerance, all in the header's
//! parameters (read by `reachtab_runtime::capture::CaptureTable`). Its axes are the domain
//! the spec's checks covered: `p1, v1, p2, v2` and one axis per input in flight. `solve`
//! checks the sets on that domain (nesting across estimates, swept containing sampled) and
//! records the areas of the `(p1, p2)` slice at the spec's speeds for each estimate.

use crate::rng::SplitMix64;
use crate::spec::{Ctx, SpecError, SpecFile};
use crate::table::SOLVER;
use reachtab_runtime::capture::{
    CaptureTable, Estimate, Intersection, IntersectionError, IntersectionParams, MAX_DELAY, Mode, Timing,
};
use reachtab_tables::{Axis, METADATA_VERSION, Metadata, SolveStatus, TableBuilder, TableKind, WriteError};
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// A validated capture-set spec.
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureProblem {
    /// The spec's name (default output `<name>.rtab`).
    pub name: String,
    /// One line for people.
    pub description: Option<String>,
    /// What the table records.
    pub table: CaptureTable,
    /// Position range of the checks (mm), both paths.
    pub position: [f64; 2],
    /// Speeds `(v1, v2)` of the recorded slice areas (mm/s).
    pub slice_speeds: [f64; 2],
    /// Cell of the area count (mm).
    pub cell: f64,
    /// Random states the nesting check samples.
    pub samples: usize,
    /// The spec's text and path, for the metadata.
    pub spec_text: String,
    /// Where it was read from.
    pub spec_path: Option<PathBuf>,
}

impl CaptureProblem {
    /// Reads and validates a spec file.
    pub fn from_file(path: &Path) -> Result<Self, SpecError> {
        let text = crate::spec::read(path)?;
        Self::from_str(&text, Some(path))
    }

    /// Validates spec text.
    pub fn from_str(text: &str, path: Option<&Path>) -> Result<Self, SpecError> {
        Self::from_spec(&crate::spec::parse(text, path)?, &Ctx { text, path })
    }

    /// Validates a parsed spec: it must have `[intersection]` and none of a grid solve's tables.
    pub(crate) fn from_spec(f: &SpecFile, cx: &Ctx<'_>) -> Result<Self, SpecError> {
        let (text, path) = (cx.text, cx.path);
        let err = |key: &str, message: String| cx.err(key, message);
        for key in ["grid", "model", "game", "target", "obstacle", "tracking", "solve", "safe_distance", "occupancy"] {
            if cx.has(key) {
                return Err(err(key, format!("a capture-set spec ([intersection]) takes no [{key}]")));
            }
        }
        let Some(s) = &f.intersection else {
            return Err(err("intersection", "missing [intersection]".into()));
        };
        let params = IntersectionParams {
            dt: s.dt,
            vmin: s.speed[0],
            vmax: s.speed[1],
            u_low: s.input[0],
            u_high: s.input[1],
            mode_a: Mode { beta: s.modes.a.beta, gamma: s.modes.a.gamma },
            mode_b: Mode { beta: s.modes.b.beta, gamma: s.modes.b.gamma },
            d_bar: s.d_bar,
            bad: s.bad,
        };
        let model = Intersection::new(params).map_err(|IntersectionError::Param { name, why }| {
            let key = match name {
                "dt" => "intersection.dt",
                "vmin" | "vmax" => "intersection.speed",
                "u_low" | "u_high" => "intersection.input",
                "d_bar" => "intersection.d_bar",
                _ if name.starts_with("mode_a") => "intersection.modes.A",
                _ if name.starts_with("mode_b") => "intersection.modes.B",
                _ if name.starts_with("bad") => "intersection.bad",
                _ => "intersection",
            };
            // The ordering checks in the spec's terms; the others name the model's parameter.
            let why = if name == "vmin" && why.starts_with("need 0 < vmin < vmax") {
                "need 0 < speed[0] < speed[1] (mm/s)".to_string()
            } else if name == "u_low" && why.starts_with("need u_low < u_high") {
                "need input[0] < input[1] (mm/s²)".to_string()
            } else {
                format!("{name}: {why}")
            };
            err(key, why)
        })?;
        let timing = Timing::from_name(&s.timing)
            .ok_or_else(|| err("intersection.timing", format!("`{}`: expected \"sampled\" or \"swept\"", s.timing)))?;
        if s.delay_steps > MAX_DELAY {
            return Err(err("intersection.delay_steps", format!("{}: at most {MAX_DELAY} samples", s.delay_steps)));
        }
        if s.delay_steps > 0 && timing == Timing::Sampled {
            return Err(err(
                "intersection.delay_steps",
                "a delay-aware set is meant to be safe: use timing = \"swept\" with it".into(),
            ));
        }
        let e = &f.estimator.clone().unwrap_or_default();
        if !(1..=1000).contains(&e.window) {
            return Err(err("estimator.window", format!("{}: 1 to 1000 samples", e.window)));
        }
        if !(e.tolerance.is_finite() && e.tolerance >= 0.0) {
            return Err(err("estimator.tolerance", "must be finite and >= 0 (mm/s²)".into()));
        }
        let c = &f.check.clone().unwrap_or_default();
        if !(c.position[0].is_finite() && c.position[1].is_finite() && c.position[0] < c.position[1]) {
            return Err(err("check.position", "need lo < hi (mm)".into()));
        }
        if c.slice_speeds.iter().any(|v| !(model.vmin()..=model.vmax()).contains(v)) {
            return Err(err("check.slice_speeds", "each within intersection.speed".into()));
        }
        if !(c.cell.is_finite() && c.cell > 0.0) || (c.position[1] - c.position[0]) / c.cell > 4000.0 {
            return Err(err("check.cell", "positive, at most 4000 cells across check.position".into()));
        }
        if !(1..=10_000_000).contains(&c.samples) {
            return Err(err("check.samples", "1 to 10 000 000 random states".into()));
        }
        // Every checked state within the membership test's reach (MAX_STEPS samples).
        let reach = reachtab_runtime::capture::MAX_STEPS as f64 * model.dt() * model.vmin();
        let [[_, hi1], [_, hi2]] = model.bad();
        if hi1.max(hi2) - c.position[0] > 0.5 * reach {
            return Err(err(
                "check.position",
                format!(
                    "starts more than {:.0} mm before the area's end: beyond half the membership test's reach",
                    0.5 * reach
                ),
            ));
        }
        let name = f
            .name
            .clone()
            .or_else(|| path.and_then(|p| p.file_stem()).map(|s| s.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "intersection".into());
        Ok(Self {
            name,
            description: f.description.clone(),
            table: CaptureTable::new(model, timing, s.delay_steps, e.window, e.tolerance)
                .map_err(|x| err("intersection", x.to_string()))?,
            position: c.position,
            slice_speeds: c.slice_speeds,
            cell: c.cell,
            samples: c.samples,
            spec_text: text.to_string(),
            spec_path: path.map(Path::to_path_buf),
        })
    }
}

/// What `solve` computed for a capture-set spec.
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureSolution {
    /// Areas (m²) of the `(p1, p2)` slice over the checked positions, `{A,B}`, `{A}`, `{B}`.
    pub areas: [f64; 3],
    /// Random states at which nesting and swept ⊇ sampled were checked.
    pub checked: usize,
    /// States among them that violated a check (0 unless the parameters break the
    /// computation's assumptions).
    pub violations: usize,
    /// Seconds.
    pub wall_time_s: f64,
}

impl CaptureSolution {
    /// The area reduction of `{A}` and `{B}` against `{A, B}` (fractions).
    pub fn reductions(&self) -> [f64; 2] {
        let [ab, a, b] = self.areas;
        if ab > 0.0 { [1.0 - a / ab, 1.0 - b / ab] } else { [0.0, 0.0] }
    }
}

/// Checks and measures the sets on the spec's domain.
pub fn solve(p: &CaptureProblem) -> CaptureSolution {
    let start = Instant::now();
    let t = &p.table;
    let m = t.model();
    let [lo, hi] = p.position;
    // With a delay, the slice holds the speeds: zero inputs in flight (clamped into the box).
    let flight = [0.0f64.clamp(m.u_low(), m.u_high()); MAX_DELAY];
    let flight = flight.get(..t.delay()).unwrap_or(&[]);
    let areas = Estimate::ALL.map(|e| slice_area(m, e, t.timing(), p.slice_speeds, flight, lo, hi, p.cell));
    let mut rng = SplitMix64::for_stream(0x6361_7074, 0);
    let mut violations = 0;
    let u = |r: &mut SplitMix64| m.u_low() + (m.u_high() - m.u_low()) * r.next_f64();
    for _ in 0..p.samples {
        let pos = |r: &mut SplitMix64| lo + (hi - lo) * r.next_f64();
        let v = |r: &mut SplitMix64| m.vmin() + (m.vmax() - m.vmin()) * r.next_f64();
        let x = [pos(&mut rng), v(&mut rng), pos(&mut rng), v(&mut rng)];
        let mut flight = [0.0; MAX_DELAY];
        for f in flight.iter_mut().take(t.delay()) {
            *f = u(&mut rng);
        }
        let flight = &flight[..t.delay()];
        let c = |e, timing| m.in_capture_after(x, flight, e, timing);
        let ab = c(Estimate::AB, t.timing());
        let narrow = c(Estimate::A, t.timing()) || c(Estimate::B, t.timing());
        let bad = (narrow && !ab) || (c(Estimate::AB, Timing::Sampled) && !c(Estimate::AB, Timing::Swept));
        violations += usize::from(bad);
    }
    CaptureSolution { areas, checked: p.samples, violations, wall_time_s: start.elapsed().as_secs_f64() }
}

/// The table for a solved capture-set spec.
pub fn table_builder(p: &CaptureProblem, s: &CaptureSolution) -> Result<TableBuilder, WriteError> {
    let t = &p.table;
    let m = t.model();
    let [lo, hi] = p.position;
    let mut axes = vec![
        Axis::bounded(lo, hi, 2),
        Axis::bounded(m.vmin(), m.vmax(), 2),
        Axis::bounded(lo, hi, 2),
        Axis::bounded(m.vmin(), m.vmax(), 2),
    ];
    axes.extend((0..t.delay()).map(|_| Axis::bounded(m.u_low(), m.u_high(), 2)));
    let [ra, rb] = s.reductions();
    let meta = Metadata {
        version: METADATA_VERSION,
        solver: SOLVER.into(),
        created_unix_s: SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs()),
        spec_name: p.name.clone(),
        spec_path: p.spec_path.as_ref().map(|q| q.display().to_string()),
        spec_toml: p.spec_text.clone(),
        settings: vec![
            ("timing".into(), t.timing().name().into()),
            ("delay_steps".into(), t.delay().to_string()),
            ("estimator_window".into(), t.window().to_string()),
            ("estimator_tolerance".into(), t.tolerance().to_string()),
        ],
        status: SolveStatus::Converged,
        steps: 0,
        wall_time_s: s.wall_time_s,
        threads: 1,
        notes: vec![format!(
            "capture sets are computed exactly from the state at query time ({} sets{}); \
             checked at {} random states: {} violations",
            t.timing().name(),
            if t.delay() > 0 { format!(", {} inputs in flight", t.delay()) } else { String::new() },
            s.checked,
            s.violations
        )],
    };
    // The state, then the inputs in flight.
    let flight: Vec<String> = (1..=t.delay()).map(|i| format!("in_flight_{i}")).collect();
    let mut labels = vec![("p1", "mm"), ("v1", "mm/s"), ("p2", "mm"), ("v2", "mm/s")];
    labels.extend(flight.iter().map(|n| (n.as_str(), "mm/s²")));
    TableBuilder::new(TableKind::CaptureSet, &axes)
        .axis_labels(&labels)
        .model(0, &t.to_params())
        .scalar("area_ab", s.areas[0])
        .scalar("area_a", s.areas[1])
        .scalar("area_b", s.areas[2])
        .scalar("reduction_a", ra)
        .scalar("reduction_b", rb)
        .scalar("slice_v1", p.slice_speeds[0])
        .scalar("slice_v2", p.slice_speeds[1])
        .scalar("checked_states", s.checked as f64)
        .scalar("violations", s.violations as f64)
        .metadata(&meta)
}

/// Area (m²) of the capture set's `(p1, p2)` slice at speeds `(v1, v2)` with `in_flight`
/// inputs over `[lo, hi]²` (mm), counted on square cells of `cell` mm at their centres.
#[allow(clippy::too_many_arguments)]
pub fn slice_area(
    m: &Intersection,
    e: Estimate,
    timing: Timing,
    speeds: [f64; 2],
    in_flight: &[f64],
    lo: f64,
    hi: f64,
    cell: f64,
) -> f64 {
    let n = ((hi - lo) / cell).round() as usize;
    let mut inside = 0usize;
    for i in 0..n {
        let p1 = lo + (i as f64 + 0.5) * cell;
        for j in 0..n {
            let p2 = lo + (j as f64 + 0.5) * cell;
            inside += usize::from(m.in_capture_after([p1, speeds[0], p2, speeds[1]], in_flight, e, timing));
        }
    }
    inside as f64 * cell * cell * 1e-6
}
