//! `reachtab inspect`: one report of what a table is, how it was made and whether it is
//! intact, printed for people or as one JSON object. Reads with the same parser as everything
//! else; the checksum is verified separately so a corrupt table's header can still be shown.

use crate::{Format, Outcome};
use reachtab_runtime::models::ModelId;
use reachtab_tables::{Dtype, Metadata, ReadOptions, SECTION_ALIGN, SectionKind, Table, TableFile};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The table (.rtab).
    table: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    format: Format,
    /// Also draw a 2D slice of the value as a PNG: axes with units, a title naming the table
    /// and the slice, V on a diverging colour scale about the level (blue below, red above)
    /// with its colour bar, and the level's contour in black. For a capture-set table: the
    /// (p1, p2) slices of C{A,B}, C{A}, C{B} side by side, each panel titled, with a legend.
    #[arg(long, value_name = "FILE")]
    png: Option<PathBuf>,
    /// The same picture as SVG (text as text).
    #[arg(long, value_name = "FILE")]
    svg: Option<PathBuf>,
    /// For an occupancy table: draw its stored state sets projected onto (β, ψ), (ψ', v) and
    /// (s_x, s_y) with the initial set (the paper's Fig. 6).
    #[arg(long, value_name = "FILE")]
    png_states: Option<PathBuf>,
    /// The slice's horizontal and vertical axes [default: 0,1].
    #[arg(long, value_name = "I,J")]
    axes: Option<String>,
    /// Where the other axes sit, e.g. `--at 2=1.57` [default: each axis's middle].
    #[arg(long, value_name = "AXIS=VALUE")]
    at: Vec<String>,
    /// The level drawn [default: 0; for a tracking-error-bound table its `value_at_origin`,
    /// the set a tracker started at the planner stays in].
    #[arg(long, allow_negative_numbers = true)]
    level: Option<f64>,
}

#[derive(Serialize)]
struct Report {
    path: String,
    valid: bool,
    kind: &'static str,
    version: Version,
    file_len: u64,
    checksum: String,
    checksum_ok: bool,
    storage: &'static str,
    axes: Vec<AxisReport>,
    sections: Vec<SectionReport>,
    model: Option<ModelReport>,
    control_role: &'static str,
    disturbance_role: &'static str,
    scalars: BTreeMap<String, f64>,
    values: Option<ValueStats>,
    #[serde(skip_serializing_if = "Option::is_none")]
    capture: Option<CaptureReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    safe_distance: Option<SafeDistanceReport>,
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    occupancy: Option<OccupancyReport>,
    metadata: Option<MetaReport>,
    /// Why the table is not valid (only when `valid` is false).
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
}

/// An occupancy table's closed loop, enough to simulate it: the reference samples, the
/// vehicle, the initial set and the noise (fields at the report's top level).
#[derive(Serialize)]
struct OccupancyReport {
    /// `[t, s_x_d, s_y_d, psi_d, dpsi_d, v_d]` per interval.
    reference: Vec<[f64; 6]>,
    vehicle: OccupancyVehicle,
    initial_set: OccupancyInitial,
    /// `u_x, u_y, u_psi, u_dpsi, u_v`.
    noise: [f64; 5],
    occupancy: OccupancySummary,
}

#[derive(Serialize)]
#[allow(non_snake_case)]
struct OccupancyVehicle {
    m: f64,
    Iz: f64,
    Cf: f64,
    Cr: f64,
    lf: f64,
    lr: f64,
    k: [f64; 5],
    length: f64,
    width: f64,
}

#[derive(Serialize)]
struct OccupancyInitial {
    lo: [f64; 6],
    hi: [f64; 6],
}

#[derive(Serialize)]
struct OccupancySummary {
    intervals: usize,
    step: f64,
    duration: f64,
    vertices_max: usize,
    /// Area of the last interval's polygon (m²).
    final_area: f64,
    /// Each polygon's bounding box over the whole maneuver `[x_lo, x_hi, y_lo, y_hi]`.
    extent: [f64; 4],
}

/// A safe-distance table's parameters (m, s, m/s²), as the runtime reads them, and whether
/// every node is at or above the closed form.
#[derive(Serialize)]
struct SafeDistanceReport {
    profile: &'static str,
    lead_min_accel: f64,
    host_min_accel: f64,
    host_max_accel: f64,
    reaction_time: f64,
    margin: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    exp_base: Option<f64>,
    /// Duration of the mixed profile's exponential part (s).
    #[serde(skip_serializing_if = "Option::is_none")]
    exp_duration: Option<f64>,
    /// Its largest jerk (m/s³).
    #[serde(skip_serializing_if = "Option::is_none")]
    peak_jerk: Option<f64>,
    /// Every stored value at or above the closed form at its node.
    nodes_at_or_above_exact: bool,
}

/// A capture-set table's parameters (units mm, s), as the runtime reads them.
#[derive(Serialize)]
struct CaptureReport {
    timing: &'static str,
    delay_steps: usize,
    dt: f64,
    speed: [f64; 2],
    input: [f64; 2],
    d_bar: f64,
    bad: [[f64; 2]; 2],
    mode_a: CaptureMode,
    mode_b: CaptureMode,
    band_ab: [f64; 2],
    estimator_window: usize,
    estimator_tolerance: f64,
}

#[derive(Serialize)]
struct CaptureMode {
    beta: f64,
    gamma: f64,
    band: [f64; 2],
}

#[derive(Serialize)]
struct Version {
    major: u16,
    minor: u16,
}

#[derive(Serialize)]
struct AxisReport {
    name: String,
    unit: String,
    lo: f64,
    hi: f64,
    n: u64,
    periodic: bool,
    spacing: f64,
}

#[derive(Serialize)]
struct SectionReport {
    kind: &'static str,
    dtype: &'static str,
    offset: u64,
    length: u64,
    shape: Vec<u64>,
    aligned: bool,
}

#[derive(Serialize)]
struct ModelReport {
    id: u32,
    name: Option<&'static str>,
    #[serde(serialize_with = "ordered_map")]
    params: Vec<(String, f64)>,
}

#[derive(Serialize)]
struct ValueStats {
    nodes: usize,
    min: Option<f64>,
    max: Option<f64>,
    nan_count: usize,
    inside_fraction: f64,
}

#[derive(Serialize)]
struct MetaReport {
    solver: String,
    created_unix_s: u64,
    created_utc: String,
    spec_name: String,
    spec_path: Option<String>,
    status: &'static str,
    steps: u64,
    wall_time_s: f64,
    threads: u32,
    #[serde(serialize_with = "ordered_map")]
    settings: Vec<(String, String)>,
    notes: Vec<String>,
    spec_toml: String,
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let path = args.table.display().to_string();
    let file = match TableFile::open_with(&args.table, ReadOptions { verify_checksum: false }) {
        Ok(f) => f,
        Err(e) => {
            let msg = crate::chain(&e);
            eprintln!("error: {msg}");
            if args.format == Format::Json {
                let v = serde_json::json!({ "path": path, "valid": false, "error": msg });
                print_out(&format!("{v}\n"))?;
            }
            return Ok(Outcome::BadInput);
        }
    };
    let table = file.table();
    let report = report(&table, path);
    match args.format {
        Format::Json => print_out(&format!("{}\n", serde_json::to_string_pretty(&report)?))?,
        Format::Text => print_out(&text(&report))?,
    }
    if let Some(e) = &report.error {
        eprintln!("error: {}: {e}", report.path);
        return Ok(Outcome::BadInput);
    }
    if let Some(path) = &args.png_states {
        let t = reachtab_runtime::occupancy::OccupancyTable::new(&table)
            .map_err(|e| anyhow::anyhow!("--png-states draws an occupancy table's state sets: {e}"))?;
        let name = report.metadata.as_ref().map_or_else(|| "table".into(), |m| m.spec_name.clone());
        let fig = crate::picture::occupancy_states::StatesFigure::from_table(&name, &t, &[])?;
        let states = crate::picture::Outputs::new(Some(path), None);
        crate::picture::save(&fig, &states)?;
        eprintln!("drew {} ({} state sets in three projections)", states.describe(), t.intervals());
    }
    let out = crate::picture::Outputs::new(args.png.as_deref(), args.svg.as_deref());
    if out.is_empty() {
        anyhow::ensure!(
            args.axes.is_none() && args.at.is_empty() && args.level.is_none(),
            "--axes, --at and --level shape a picture: give --png FILE or --svg FILE as well"
        );
        return Ok(Outcome::Success);
    }
    let name = report.metadata.as_ref().map_or_else(
        || args.table.file_stem().map_or("table".into(), |s| s.to_string_lossy().into_owned()),
        |m| m.spec_name.clone(),
    );
    if let Ok(t) = reachtab_runtime::occupancy::OccupancyTable::new(&table) {
        anyhow::ensure!(
            args.axes.is_none() && args.at.is_empty() && args.level.is_none(),
            "--axes, --at and --level shape value slices; an occupancy picture takes none"
        );
        let fig = crate::picture::occupancy::OccupancyFigure::from_table(&name, &table, &t, Vec::new());
        crate::picture::save(&fig, &out)?;
        eprintln!("drew {} ({} occupancy polygons with the reference)", out.describe(), t.intervals());
        return Ok(Outcome::Success);
    }
    if let Ok(c) = reachtab_runtime::capture::CaptureTable::from_table(&table) {
        // Capture sets: the (p1, p2) slices of C{A,B}, C{A}, C{B} at the speeds of `--at 1=V1
        // --at 3=V2` (default: the table's slice_v1, slice_v2) and inputs in flight `--at 4=U`
        // ... (default 0).
        let slice =
            crate::picture::Slice::parse(Some(args.axes.as_deref().unwrap_or("0,2")), &args.at, table.axes().len())?;
        anyhow::ensure!(slice.axes == (0, 2), "--axes: a capture-set picture is the (p1, p2) slice, --axes 0,2");
        let get = |k: usize, default: f64| slice.at.iter().find(|(a, _)| *a == k).map_or(default, |(_, v)| *v);
        let speeds =
            [get(1, table.scalar("slice_v1").unwrap_or(600.0)), get(3, table.scalar("slice_v2").unwrap_or(600.0))];
        let m = c.model();
        let p = m.params();
        anyhow::ensure!(
            speeds.iter().all(|v| (p.vmin..=p.vmax).contains(v)),
            "--at 1=, 3=: speeds within [{}, {}] mm/s",
            p.vmin,
            p.vmax
        );
        let flight: Vec<f64> = (0..c.delay()).map(|i| get(4 + i, 0.0f64.clamp(p.u_low, p.u_high))).collect();
        anyhow::ensure!(
            flight.iter().all(|u| (p.u_low..=p.u_high).contains(u)),
            "--at 4=...: inputs in flight within [{}, {}] mm/s²",
            p.u_low,
            p.u_high
        );
        anyhow::ensure!(args.level.is_none(), "--level: a capture-set picture draws sets, not a level");
        crate::simulate::intersection::draw_slices(&name, m, c.timing(), speeds, &flight, None, &out)?;
        eprintln!("drew {} (C{{A,B}}, C{{A}}, C{{B}} at v1 = {}, v2 = {} mm/s)", out.describe(), speeds[0], speeds[1]);
        return Ok(Outcome::Success);
    }
    let slice = crate::picture::Slice::parse(args.axes.as_deref(), &args.at, table.axes().len())?;
    let level = args.level.unwrap_or_else(|| match table.kind() {
        reachtab_runtime::TableKind::TrackingErrorBound => table.scalar("value_at_origin").unwrap_or(0.0),
        _ => 0.0,
    });
    anyhow::ensure!(level.is_finite(), "--level must be finite");
    let fig = crate::picture::value::ValueSlice::new(&table, &name, &slice, level as f32)?;
    crate::picture::save(&fig, &out)?;
    eprintln!("drew {}", out.describe());
    Ok(Outcome::Success)
}

/// The default picture of a table as PNG bytes, the one `inspect --png` draws without
/// `--axes`, `--at` or `--level`: an occupancy table's polygons, a capture set's three
/// slices, a value slice through the middle of the other axes (at `value_at_origin` for a
/// tracking table). `Err` for a kind without one (a safe distance).
pub(crate) fn default_png(table: &Table<'_>, name: &str) -> anyhow::Result<Vec<u8>> {
    if let Ok(t) = reachtab_runtime::occupancy::OccupancyTable::new(table) {
        let fig = crate::picture::occupancy::OccupancyFigure::from_table(name, table, &t, Vec::new());
        return crate::picture::png_bytes(&fig);
    }
    if let Ok(c) = reachtab_runtime::capture::CaptureTable::from_table(table) {
        let speeds = [table.scalar("slice_v1").unwrap_or(600.0), table.scalar("slice_v2").unwrap_or(600.0)];
        let p = c.model().params();
        let flight = vec![0.0f64.clamp(p.u_low, p.u_high); c.delay()];
        return crate::simulate::intersection::slices_png(name, c.model(), c.timing(), speeds, &flight);
    }
    let slice = crate::picture::Slice::parse(None, &[], table.axes().len())?;
    let level = match table.kind() {
        reachtab_runtime::TableKind::TrackingErrorBound => table.scalar("value_at_origin").unwrap_or(0.0),
        _ => 0.0,
    };
    let fig = crate::picture::value::ValueSlice::new(table, name, &slice, level as f32)?;
    crate::picture::png_bytes(&fig)
}

/// The text report of a table (what `inspect TABLE` prints).
pub(crate) fn report_text(table: &Table<'_>, path: String) -> String {
    text(&report(table, path))
}

fn print_out(s: &str) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(s.as_bytes())?;
    out.flush()
}

/// The `--format json` report of a table, as a JSON value (`export` writes it beside the
/// sections).
pub(crate) fn report_value(table: &Table<'_>, path: String) -> serde_json::Result<serde_json::Value> {
    serde_json::to_value(report(table, path))
}

fn report(table: &Table<'_>, path: String) -> Report {
    let model_id = ModelId::from_u32(table.model_id());
    let capture = reachtab_runtime::capture::CaptureTable::from_table(table).ok();
    let labels = crate::labels::axis_labels(table);
    let axes = table
        .axes()
        .iter()
        .zip(labels)
        .map(|(a, l)| AxisReport {
            name: l.name,
            unit: l.unit,
            lo: a.lo,
            hi: a.hi,
            n: a.n,
            periodic: a.periodic,
            spacing: a.spacing(),
        })
        .collect();
    let sections = table
        .sections()
        .iter()
        .map(|s| SectionReport {
            kind: s.kind.name(),
            dtype: s.dtype.name(),
            offset: s.offset,
            length: s.length,
            shape: s.shape().to_vec(),
            aligned: s.offset % SECTION_ALIGN as u64 == 0,
        })
        .collect();
    let model = (table.model_id() != 0).then(|| ModelReport {
        id: table.model_id(),
        name: model_id.map(ModelId::name),
        params: table
            .params()
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let name = model_id.and_then(|m| m.param_names().get(i).copied());
                (name.map_or_else(|| format!("p{i}"), str::to_string), *v)
            })
            .collect(),
    });
    let scalars = table.scalars().iter().map(|s| (s.name().to_string(), s.value)).collect();
    let values = table.section(SectionKind::Value).map(|s| match s.info.dtype {
        Dtype::F64 => stats(s.as_f64().unwrap_or(&[]).iter().copied()),
        _ => stats(s.as_f32().unwrap_or(&[]).iter().map(|&v| f64::from(v))),
    });
    let (metadata, meta_error) = match table.metadata_bytes().map(Metadata::decode) {
        None => (None, None),
        Some(Ok(m)) => (Some(meta_report(m)), None),
        Some(Err(e)) => (None, Some(e.to_string())),
    };
    let checksum_ok = table.checksum_ok();
    let error = if !checksum_ok {
        Some(format!(
            "checksum mismatch: header says {:#010x}, bytes give {:#010x} (file is corrupt)",
            table.checksum(),
            reachtab_tables::checksum(table.bytes())
        ))
    } else {
        meta_error.map(|e| format!("metadata section: {e}"))
    };
    let (major, minor) = table.version();
    let capture_error = match reachtab_runtime::capture::CaptureTable::from_table(table) {
        Err(e) if table.kind() == reachtab_runtime::TableKind::CaptureSet => Some(e.to_string()),
        _ => None,
    };
    let error = error.or(capture_error);
    let (safe_distance, sd_error) = match reachtab_runtime::acc::SafeDistanceTable::from_table(table) {
        Ok(t) => {
            let p = t.model().params();
            let check = t.check();
            let mixed = matches!(p.profile, reachtab_runtime::acc::Profile::Mixed { .. });
            let report = SafeDistanceReport {
                profile: p.profile.name(),
                lead_min_accel: p.lead_min_accel,
                host_min_accel: p.host_min_accel,
                host_max_accel: p.host_max_accel,
                reaction_time: p.reaction_time,
                margin: p.margin,
                exp_base: match p.profile {
                    reachtab_runtime::acc::Profile::Mixed { base } => Some(base),
                    reachtab_runtime::acc::Profile::Full => None,
                },
                exp_duration: mixed.then(|| t.model().exponential_duration()),
                peak_jerk: mixed.then(|| t.model().peak_jerk()),
                nodes_at_or_above_exact: check.is_ok(),
            };
            let err = check.err().map(|(i, j)| {
                format!(
                    "node ({i}, {j}) at v_host {}, v_lead {} m/s holds less than the closed form's d_safe",
                    t.host_axis().node(i),
                    t.lead_axis().node(j)
                )
            });
            (Some(report), err)
        }
        Err(e) if table.kind() == reachtab_runtime::TableKind::SafeDistance => (None, Some(e.to_string())),
        Err(_) => (None, None),
    };
    let error = error.or(sd_error);
    let (occupancy, occ_error) = match reachtab_runtime::occupancy::OccupancyTable::new(table) {
        Ok(t) => {
            let p = t.params();
            let mut extent = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
            let mut vertices_max = 0;
            for k in 0..t.intervals() {
                if let Some(poly) = t.polygon(k) {
                    let b = poly.bounds();
                    extent =
                        [extent[0].min(b.x_lo), extent[1].max(b.x_hi), extent[2].min(b.y_lo), extent[3].max(b.y_hi)];
                    vertices_max = vertices_max.max(poly.vertices().len());
                }
            }
            let last = t.intervals().checked_sub(1).and_then(|k| t.polygon(k));
            let report = OccupancyReport {
                reference: t.reference().to_vec(),
                vehicle: OccupancyVehicle {
                    m: p.m,
                    Iz: p.iz,
                    Cf: p.cf,
                    Cr: p.cr,
                    lf: p.lf,
                    lr: p.lr,
                    k: p.k,
                    length: p.length,
                    width: p.width,
                },
                initial_set: OccupancyInitial { lo: p.initial_lo, hi: p.initial_hi },
                noise: p.noise,
                occupancy: OccupancySummary {
                    intervals: t.intervals(),
                    step: p.r,
                    duration: t.horizon(),
                    vertices_max,
                    final_area: last.map_or(0.0, |q| reachtab_precompute::occupancy_spec::polygon_area(q.vertices())),
                    extent,
                },
            };
            (Some(report), None)
        }
        Err(e) if table.kind() == reachtab_runtime::TableKind::Occupancy => (None, Some(e.to_string())),
        Err(_) => (None, None),
    };
    let error = error.or(occ_error);
    let capture = capture.map(|c| {
        use reachtab_runtime::capture::Estimate;
        let m = c.model();
        let p = m.params();
        CaptureReport {
            timing: c.timing().name(),
            delay_steps: c.delay(),
            dt: p.dt,
            speed: [p.vmin, p.vmax],
            input: [p.u_low, p.u_high],
            d_bar: p.d_bar,
            bad: p.bad,
            mode_a: CaptureMode { beta: p.mode_a.beta, gamma: p.mode_a.gamma, band: m.band(Estimate::A) },
            mode_b: CaptureMode { beta: p.mode_b.beta, gamma: p.mode_b.gamma, band: m.band(Estimate::B) },
            band_ab: m.band(Estimate::AB),
            estimator_window: c.window(),
            estimator_tolerance: c.tolerance(),
        }
    });
    Report {
        path,
        valid: error.is_none(),
        kind: table.kind().name(),
        version: Version { major, minor },
        file_len: table.bytes().len() as u64,
        checksum: format!("{:#010x}", table.checksum()),
        checksum_ok,
        storage: "row-major (last axis fastest)",
        axes,
        sections,
        model,
        control_role: table.control_role().name(),
        disturbance_role: table.disturbance_role().name(),
        scalars,
        values,
        capture,
        safe_distance,
        occupancy,
        metadata,
        error,
    }
}

/// Serializes pairs as a JSON object in their own order (the registry's, the solver's).
fn ordered_map<S: serde::Serializer, V: Serialize>(pairs: &[(String, V)], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(pairs.len()))?;
    for (k, v) in pairs {
        m.serialize_entry(k, v)?;
    }
    m.end()
}

fn stats(values: impl Iterator<Item = f64>) -> ValueStats {
    let (mut nodes, mut nan, mut inside) = (0usize, 0usize, 0usize);
    let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        nodes += 1;
        if v.is_nan() {
            nan += 1;
            continue;
        }
        min = min.min(v);
        max = max.max(v);
        if v <= 0.0 {
            inside += 1;
        }
    }
    let finite = nan < nodes;
    ValueStats {
        nodes,
        min: finite.then_some(min),
        max: finite.then_some(max),
        nan_count: nan,
        inside_fraction: if nodes > 0 { inside as f64 / nodes as f64 } else { 0.0 },
    }
}

fn meta_report(m: Metadata) -> MetaReport {
    MetaReport {
        created_utc: utc(m.created_unix_s),
        solver: m.solver,
        created_unix_s: m.created_unix_s,
        spec_name: m.spec_name,
        spec_path: m.spec_path,
        status: m.status.name(),
        steps: m.steps,
        wall_time_s: m.wall_time_s,
        threads: m.threads,
        settings: m.settings,
        notes: m.notes,
        spec_toml: m.spec_toml,
    }
}

/// `YYYY-MM-DD hh:mm:ss UTC` from Unix seconds (Hinnant's days-to-civil).
pub(crate) fn utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC", rem / 3600, rem / 60 % 60, rem % 60)
}

fn num(v: f64) -> String {
    if v == v.trunc() && v.abs() < 1e9 { format!("{v}") } else { format!("{v:.6}").trim_end_matches('0').to_string() }
}

fn text(r: &Report) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {} table, format {}.{}, {} bytes, checksum {} {}",
        r.path,
        r.kind,
        r.version.major,
        r.version.minor,
        r.file_len,
        r.checksum,
        if r.checksum_ok { "ok" } else { "MISMATCH" }
    );
    let _ = writeln!(s, "grid, {}:", r.storage);
    for (i, a) in r.axes.iter().enumerate() {
        let close = if a.periodic { ")" } else { "]" };
        let _ = writeln!(
            s,
            "  {i} {:<20} [{}, {}{close}  {} nodes  spacing {}{}",
            if a.unit.is_empty() { a.name.clone() } else { format!("{} [{}]", a.name, a.unit) },
            num(a.lo),
            num(a.hi),
            a.n,
            num(a.spacing),
            if a.periodic { "  periodic" } else { "" }
        );
    }
    match &r.model {
        Some(m) => {
            let params: Vec<String> = m.params.iter().map(|(k, v)| format!("{k}={}", num(*v))).collect();
            let _ = writeln!(s, "model: {} (id {})  {}", m.name.unwrap_or("unknown"), m.id, params.join(" "));
            let _ = writeln!(s, "roles: control {}, disturbance {}", r.control_role, r.disturbance_role);
        }
        None if r.capture.is_some() || r.safe_distance.is_some() || r.occupancy.is_some() => {}
        None => {
            let _ = writeln!(s, "model: none");
        }
    }
    if let Some(o) = &r.occupancy {
        let v = &o.vehicle;
        let list = |x: &[f64]| x.iter().map(|v| num(*v)).collect::<Vec<_>>().join(", ");
        let _ = writeln!(
            s,
            "occupancy: {} intervals of {} s ({} s), at most {} vertices per polygon, last polygon {} m²",
            o.occupancy.intervals,
            num(o.occupancy.step),
            num(o.occupancy.duration),
            o.occupancy.vertices_max,
            num(o.occupancy.final_area)
        );
        let _ = writeln!(
            s,
            "vehicle: m {} kg, Iz {} kg m², Cf {} and Cr {} N/rad, lf {} and lr {} m, gains [{}], body {} x {} m",
            num(v.m),
            num(v.Iz),
            num(v.Cf),
            num(v.Cr),
            num(v.lf),
            num(v.lr),
            list(&v.k),
            num(v.length),
            num(v.width)
        );
        let _ = writeln!(
            s,
            "initial set (beta, psi, dpsi, v, s_x, s_y): lo [{}], hi [{}]; noise (u_x, u_y, u_psi, u_dpsi, u_v) [{}]",
            list(&o.initial_set.lo),
            list(&o.initial_set.hi),
            list(&o.noise)
        );
    }
    if let Some(c) = &r.capture {
        let band = |b: [f64; 2]| format!("[{}, {}]", num(b[0]), num(b[1]));
        let _ = writeln!(
            s,
            "capture sets: {} timing, {} inputs in flight; dT {} s, speeds {} mm/s, vehicle 1 input {} mm/s², bad {} x {} mm",
            c.timing,
            c.delay_steps,
            num(c.dt),
            band(c.speed),
            band(c.input),
            band(c.bad[0]),
            band(c.bad[1])
        );
        let _ = writeln!(
            s,
            "modes (a2 = beta + gamma d, |d| <= {}): A beta {} gamma {} band {}; B beta {} gamma {} band {}; AB band {}",
            num(c.d_bar),
            num(c.mode_a.beta),
            num(c.mode_a.gamma),
            band(c.mode_a.band),
            num(c.mode_b.beta),
            num(c.mode_b.gamma),
            band(c.mode_b.band),
            band(c.band_ab)
        );
        let _ = writeln!(
            s,
            "estimator: window {} samples, tolerance {} mm/s²",
            c.estimator_window,
            num(c.estimator_tolerance)
        );
    }
    if let Some(d) = &r.safe_distance {
        let profile = match (d.exp_base, d.exp_duration, d.peak_jerk) {
            (Some(c), Some(t), Some(j)) => format!(
                "mixed profile, 1 - c^t with c = {} until full braking after {} s (peak jerk {} m/s³)",
                num(c),
                num(t),
                num(j)
            ),
            _ => "full profile".into(),
        };
        let _ = writeln!(
            s,
            "safe distance: {profile}; leader brakes at {} m/s², host at {} m/s² after {} s at up to {} m/s², margin {} m",
            num(d.lead_min_accel),
            num(d.host_min_accel),
            num(d.reaction_time),
            num(d.host_max_accel),
            num(d.margin)
        );
        let _ = writeln!(
            s,
            "every node at or above the closed form: {}",
            if d.nodes_at_or_above_exact { "yes" } else { "NO" }
        );
    }
    if !r.scalars.is_empty() {
        let sc: Vec<String> = r.scalars.iter().map(|(k, v)| format!("{k}={}", num(*v))).collect();
        let _ = writeln!(s, "scalars: {}", sc.join(" "));
    }
    let _ = writeln!(s, "sections:");
    for sec in &r.sections {
        let shape: Vec<String> = sec.shape.iter().map(u64::to_string).collect();
        let _ = writeln!(
            s,
            "  {:<13} {:<4} offset {:>10}  length {:>10}  shape [{}]  {}",
            sec.kind,
            sec.dtype,
            sec.offset,
            sec.length,
            shape.join(", "),
            if sec.aligned { "aligned" } else { "MISALIGNED" }
        );
    }
    if let (Some(v), Some(_)) = (&r.values, &r.safe_distance) {
        let _ = writeln!(
            s,
            "d_safe: min {} m, max {} m over {} nodes",
            v.min.map_or("-".into(), num),
            v.max.map_or("-".into(), num),
            v.nodes
        );
    } else if let Some(v) = &r.values {
        let _ = writeln!(
            s,
            "values: min {} max {}, {} NaN, {:.2}% of {} nodes with V <= 0",
            v.min.map_or("-".into(), num),
            v.max.map_or("-".into(), num),
            v.nan_count,
            100.0 * v.inside_fraction,
            v.nodes
        );
    }
    if let Some(m) = &r.metadata {
        let _ = writeln!(
            s,
            "made by {} on {}: status {}, {} steps, {:.3} s on {} threads",
            m.solver, m.created_utc, m.status, m.steps, m.wall_time_s, m.threads
        );
        let settings: Vec<String> = m.settings.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let _ = writeln!(s, "settings: {}", settings.join(" "));
        let _ = writeln!(s, "spec: {} ({})", m.spec_name, m.spec_path.as_deref().unwrap_or("inline"));
        for n in &m.notes {
            let _ = writeln!(s, "note: {n}");
        }
    }
    if let Some(e) = &r.error {
        let _ = writeln!(s, "INVALID: {e}");
    }
    s
}
