//! `reachtab query`: the runtime's answers at given states, one result line per state in
//! input order. Uses the same `ValueTable` a controller embeds.

use crate::{Format, Outcome};
use anyhow::{Context, bail};
use reachtab_runtime::{DomainPolicy, QueryError, Table, TableFile, ValueTable};
use serde::Serialize;
use std::io::{BufRead, BufWriter, Write};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The table (.rtab).
    table: PathBuf,
    /// One state, comma-separated (e.g. `--state 2,-1.5,0.3`).
    #[arg(long, allow_hyphen_values = true, conflicts_with = "states", required_unless_present = "states")]
    state: Option<String>,
    /// A file of states, one comma-separated state per line (`-` for stdin); blank lines and
    /// lines starting with `#` are skipped.
    #[arg(long)]
    states: Option<PathBuf>,
    /// Output format: text, or one JSON object per state.
    #[arg(long, value_enum, default_value_t)]
    format: Format,
    /// What to answer outside the grid: an error, or the conservative value (see docs).
    #[arg(long, value_enum, default_value_t)]
    outside: Outside,
    /// Capture-set tables: the mode estimate whose capture set to test (AB, A or B); states
    /// are `p1,v1,p2,v2` and, with a delay, the inputs in flight (next first).
    #[arg(long, value_parser = ["AB", "A", "B", "ab", "a", "b"])]
    mode: Option<String>,
}

/// One capture-set answer.
#[derive(Serialize)]
struct CaptureAnswer<'a> {
    state: &'a [f64],
    mode: &'static str,
    inside: bool,
    in_pre_u_low: bool,
    in_pre_u_high: bool,
    bad: bool,
    in_domain: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Default)]
enum Outside {
    /// An error for that state (exit code 2 at the end).
    #[default]
    Reject,
    /// The conservative value and the gradient at the nearest grid point.
    Conservative,
}

/// One answer. Every number in it is finite (the runtime answers nothing else), so no JSON
/// number field is ever null.
#[derive(Serialize)]
struct Answer<'a> {
    state: &'a [f32],
    value: f32,
    gradient: &'a [f32],
    control: Option<&'a [f32]>,
    disturbance: Option<&'a [f32]>,
    inside: bool,
    in_domain: bool,
}

#[derive(Serialize)]
struct Failure<'a> {
    line: usize,
    state: Option<&'a [f32]>,
    error: String,
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let file = TableFile::open(&args.table)?;
    let table = file.table();
    let policy = match args.outside {
        Outside::Reject => DomainPolicy::Reject,
        Outside::Conservative => DomainPolicy::Conservative,
    };
    let lines: Box<dyn Iterator<Item = std::io::Result<String>>> = match (&args.state, &args.states) {
        (Some(s), _) => Box::new(std::iter::once(Ok(s.clone()))),
        (None, Some(p)) if p.as_os_str() == "-" => Box::new(std::io::stdin().lock().lines()),
        (None, Some(p)) => {
            let f = std::fs::File::open(p).with_context(|| format!("cannot read states from {}", p.display()))?;
            Box::new(std::io::BufReader::new(f).lines())
        }
        (None, None) => bail!("give --state or --states"),
    };
    let mut out = BufWriter::new(std::io::stdout().lock());
    if table.kind() == reachtab_runtime::TableKind::CaptureSet {
        let c = reachtab_runtime::capture::CaptureTable::from_table(&table)
            .with_context(|| format!("{}", args.table.display()))?;
        let Some(mode) = args.mode.as_deref().and_then(reachtab_runtime::capture::Estimate::from_name) else {
            bail!("a capture-set table needs --mode AB, A or B");
        };
        let failed = capture(&c, mode, args.outside, lines, &mut out, args.format)?;
        out.flush()?;
        return Ok(if failed { Outcome::BadInput } else { Outcome::Success });
    }
    if args.mode.is_some() {
        bail!("--mode is for capture-set tables; this is a {} table", table.kind().name());
    }
    if table.kind() == reachtab_runtime::TableKind::Occupancy {
        let t = reachtab_runtime::occupancy::OccupancyTable::new(&table)
            .with_context(|| format!("{}", args.table.display()))?;
        let failed = occupancy(&t, lines, &mut out, args.format)?;
        out.flush()?;
        return Ok(if failed { Outcome::BadInput } else { Outcome::Success });
    }
    if table.kind() == reachtab_runtime::TableKind::SafeDistance {
        let t = reachtab_runtime::acc::SafeDistanceTable::from_table(&table)
            .with_context(|| format!("{}", args.table.display()))?;
        let failed = safe_distance(&t, args.outside, lines, &mut out, args.format)?;
        out.flush()?;
        return Ok(if failed { Outcome::BadInput } else { Outcome::Success });
    }
    let any_failed = match table.axes().len() {
        1 => answer::<1>(&table, policy, lines, &mut out, args.format)?,
        2 => answer::<2>(&table, policy, lines, &mut out, args.format)?,
        3 => answer::<3>(&table, policy, lines, &mut out, args.format)?,
        4 => answer::<4>(&table, policy, lines, &mut out, args.format)?,
        5 => answer::<5>(&table, policy, lines, &mut out, args.format)?,
        6 => answer::<6>(&table, policy, lines, &mut out, args.format)?,
        7 => answer::<7>(&table, policy, lines, &mut out, args.format)?,
        8 => answer::<8>(&table, policy, lines, &mut out, args.format)?,
        d => bail!("table has {d} axes; query supports 1 to 8"),
    };
    out.flush()?;
    Ok(if any_failed { Outcome::BadInput } else { Outcome::Success })
}

fn parse_state(line: &str) -> Result<Vec<f32>, String> {
    line.split(',')
        .map(|t| t.trim())
        .enumerate()
        .map(|(i, t)| match t.parse::<f32>() {
            Ok(x) if x.is_finite() => Ok(x),
            // `1e39` parses as inf in f32: say so rather than let it pass as a number.
            Ok(_) => Err(format!("coordinate {i} `{t}` is not finite in f32 (NaN, inf, or beyond 3.4e38)")),
            Err(_) => Err(format!("coordinate {i} `{t}` is not a number")),
        })
        .collect()
}

fn answer<const D: usize>(
    table: &Table<'_>,
    policy: DomainPolicy,
    lines: Box<dyn Iterator<Item = std::io::Result<String>> + '_>,
    out: &mut impl Write,
    format: Format,
) -> anyhow::Result<bool> {
    let view = ValueTable::<D>::new(table).context("cannot query this table")?.with_policy(policy);
    let mut any_failed = false;
    for (i, line) in lines.enumerate() {
        let line = line.context("reading states")?;
        let trimmed = line.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        let lineno = i + 1;
        let parsed = parse_state(trimmed);
        let result = parsed.as_ref().map_err(Clone::clone).and_then(|v| {
            let x: [f32; D] =
                v.as_slice().try_into().map_err(|_| format!("{} coordinates, the table has {D} axes", v.len()))?;
            query(&view, &x).map_err(|e| e.to_string()).map(|r| (x, r))
        });
        match result {
            Ok((x, (s, u, d))) => {
                let a = Answer {
                    state: &x,
                    value: s.value,
                    gradient: &s.gradient,
                    control: u.as_ref().map(|u| u.as_slice()),
                    disturbance: d.as_ref().map(|d| d.as_slice()),
                    inside: s.inside(),
                    in_domain: s.in_domain,
                };
                match format {
                    Format::Json => writeln!(out, "{}", serde_json::to_string(&a)?)?,
                    Format::Text => writeln!(out, "{}", text(&a))?,
                }
            }
            Err(error) => {
                any_failed = true;
                let f = Failure { line: lineno, state: parsed.as_deref().ok(), error };
                match format {
                    Format::Json => writeln!(out, "{}", serde_json::to_string(&f)?)?,
                    Format::Text => writeln!(out, "line {}: error: {}", f.line, f.error)?,
                }
            }
        }
    }
    Ok(any_failed)
}

type Inputs = Option<reachtab_runtime::models::InputVec>;

fn query<const D: usize>(
    view: &ValueTable<'_, D>,
    x: &[f32; D],
) -> Result<(reachtab_runtime::Sample<D>, Inputs, Inputs), QueryError> {
    let s = view.value_and_gradient(x)?;
    let (u, d) = match view.model() {
        Some(_) => {
            (Some(view.optimal_control_for(x, &s.gradient)?), Some(view.optimal_disturbance_for(x, &s.gradient)?))
        }
        None => (None, None),
    };
    Ok((s, u, d))
}

fn list(v: &[f32]) -> String {
    v.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(", ")
}

fn text(a: &Answer<'_>) -> String {
    let mut s = format!(
        "state ({}): value {} {}{}, gradient ({})",
        list(a.state),
        a.value,
        if a.inside { "inside" } else { "outside" },
        if a.in_domain { "" } else { " (outside the grid: conservative)" },
        list(a.gradient)
    );
    if let Some(u) = a.control {
        s += &format!(", control ({})", list(u));
    }
    if let Some(d) = a.disturbance {
        s += &format!(", disturbance ({})", list(d));
    }
    s
}

/// The state lines as `f64` coordinates, blank and `#` lines skipped: (0-based line, the
/// coordinates or why not).
fn f64_states<'a>(
    lines: Box<dyn Iterator<Item = std::io::Result<String>> + 'a>,
) -> impl Iterator<Item = anyhow::Result<(usize, Result<Vec<f64>, String>)>> + 'a {
    lines.enumerate().filter_map(|(i, line)| {
        let line = match line.context("reading states") {
            Ok(l) => l,
            Err(e) => return Some(Err(e)),
        };
        let trimmed = line.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            return None;
        }
        let parsed = trimmed
            .split(',')
            .map(str::trim)
            .enumerate()
            .map(|(i, t)| t.parse::<f64>().map_err(|_| format!("coordinate {i} `{t}` is not a number")))
            .collect();
        Some(Ok((i, parsed)))
    })
}

/// One failed line, in the output's format.
fn failure(out: &mut impl Write, format: Format, line: usize, error: String) -> anyhow::Result<()> {
    let f = Failure { line, state: None, error };
    match format {
        Format::Json => writeln!(out, "{}", serde_json::to_string(&f)?)?,
        Format::Text => writeln!(out, "line {}: error: {}", f.line, f.error)?,
    }
    Ok(())
}

/// One safe-distance answer (m, s).
#[derive(Serialize)]
struct SafeDistanceAnswer<'a> {
    state: &'a [f64],
    /// The table's worst-corner reading (the closed form where the host is beyond the table
    /// and `--outside conservative`): never below the exact value.
    value: f64,
    /// The closed form.
    exact: f64,
    case: &'static str,
    closest_at_s: f64,
    in_domain: bool,
}

/// `d_safe` at each `v_host,v_lead` (m/s): the table's conservative reading and the closed form.
fn safe_distance(
    t: &reachtab_runtime::acc::SafeDistanceTable<'_>,
    outside: Outside,
    lines: Box<dyn Iterator<Item = std::io::Result<String>> + '_>,
    out: &mut impl Write,
    format: Format,
) -> anyhow::Result<bool> {
    use reachtab_runtime::acc::AccError;
    let mut any_failed = false;
    let (h, l) = (t.host_axis(), t.lead_axis());
    for item in f64_states(lines) {
        let (i, parsed) = item?;
        let result = parsed.as_ref().map_err(Clone::clone).and_then(|v| {
            let [vh, vl] = v[..] else {
                return Err(format!("{} coordinates, the table takes 2: v_host,v_lead (m/s)", v.len()));
            };
            let exact = t.model().worst(vh, vl).map_err(|e| e.to_string())?;
            let in_domain = vh <= h.node(h.n - 1) && vh >= h.lo && vl <= l.node(l.n - 1) && vl >= l.lo;
            let value = match t.upper(vh, vl) {
                Ok(v) => f64::from(v),
                Err(AccError::OutOfDomain) if outside == Outside::Conservative => exact.d_safe,
                Err(e) => {
                    return Err(format!(
                        "{e}: speeds on [{}, {}] m/s (--outside conservative answers the closed form)",
                        h.lo, h.hi
                    ));
                }
            };
            if !in_domain && outside == Outside::Reject {
                return Err(format!(
                    "speeds must lie in [{}, {}] m/s (--outside conservative answers the conservative value)",
                    l.lo, l.hi
                ));
            }
            Ok((value, exact, in_domain))
        });
        match result {
            Ok((value, exact, in_domain)) => {
                let v = parsed.as_deref().unwrap_or(&[]);
                let a = SafeDistanceAnswer {
                    state: v,
                    value,
                    exact: exact.d_safe,
                    case: exact.case.name(),
                    closest_at_s: exact.time,
                    in_domain,
                };
                match format {
                    Format::Json => writeln!(out, "{}", serde_json::to_string(&a)?)?,
                    Format::Text => writeln!(
                        out,
                        "v_host {} m/s, v_lead {} m/s: d_safe {} m (never below the exact {} m), closest {} at t = {} s{}",
                        v[0],
                        v[1],
                        value,
                        exact.d_safe,
                        exact.case.name(),
                        exact.time,
                        if in_domain { "" } else { " (outside the table: conservative)" }
                    )?,
                }
            }
            Err(error) => {
                any_failed = true;
                failure(out, format, i + 1, error)?;
            }
        }
    }
    Ok(any_failed)
}

/// One occupancy answer (s, m).
#[derive(Serialize)]
struct OccupancyAnswer<'a> {
    state: &'a [f64],
    /// Signed distance of `(x, y)` to the occupancy of the interval holding `t` (m, negative
    /// inside).
    value: f64,
    inside: bool,
    interval: usize,
    t0: f64,
    t1: f64,
}

/// At each `t,x,y` (maneuver frame): the signed distance to the interval's occupancy polygon.
fn occupancy(
    t: &reachtab_runtime::occupancy::OccupancyTable<'_>,
    lines: Box<dyn Iterator<Item = std::io::Result<String>> + '_>,
    out: &mut impl Write,
    format: Format,
) -> anyhow::Result<bool> {
    let mut any_failed = false;
    for item in f64_states(lines) {
        let (i, parsed) = item?;
        let result = parsed.as_ref().map_err(Clone::clone).and_then(|v| {
            let [time, x, y] = v[..] else {
                return Err(format!("{} coordinates, the table takes 3: t,x,y (s, m, m)", v.len()));
            };
            if !(x.is_finite() && y.is_finite()) {
                return Err("x and y must be finite".into());
            }
            let k =
                t.interval_at(time).ok_or_else(|| format!("t = {time} s: the table covers [0, {}] s", t.horizon()))?;
            let (Some(poly), Some((t0, t1))) = (t.polygon(k), t.times(k)) else {
                return Err(format!("interval {k} missing"));
            };
            Ok((poly.signed_distance([x, y]), k, t0, t1))
        });
        match result {
            Ok((value, interval, t0, t1)) => {
                let v = parsed.as_deref().unwrap_or(&[]);
                let a = OccupancyAnswer { state: v, value, inside: value <= 0.0, interval, t0, t1 };
                match format {
                    Format::Json => writeln!(out, "{}", serde_json::to_string(&a)?)?,
                    Format::Text => writeln!(
                        out,
                        "t {} s, ({} m, {} m): {} the occupancy of [{}, {}] s, signed distance {} m",
                        v[0],
                        v[1],
                        v[2],
                        if a.inside { "inside" } else { "outside" },
                        t0,
                        t1,
                        value
                    )?,
                }
            }
            Err(error) => {
                any_failed = true;
                failure(out, format, i + 1, error)?;
            }
        }
    }
    Ok(any_failed)
}

/// Capture-set membership at each state (exact: computed from the state by the runtime).
fn capture(
    c: &reachtab_runtime::capture::CaptureTable,
    mode: reachtab_runtime::capture::Estimate,
    outside: Outside,
    lines: Box<dyn Iterator<Item = std::io::Result<String>> + '_>,
    out: &mut impl Write,
    format: Format,
) -> anyhow::Result<bool> {
    let m = c.model();
    let p = m.params();
    let mut any_failed = false;
    let want = 4 + c.delay();
    for item in f64_states(lines) {
        let (i, parsed) = item?;
        let result = parsed.as_ref().map_err(Clone::clone).and_then(|v| {
            if v.len() != want {
                let what = if c.delay() > 0 { format!("p1,v1,p2,v2 and {} inputs in flight", c.delay()) } else { "p1,v1,p2,v2".into() };
                return Err(format!("{} coordinates, the table takes {want}: {what}", v.len()));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err("coordinates must be finite".into());
            }
            let x = [v[0], v[1], v[2], v[3]];
            let flight = &v[4..];
            let speeds_ok = [x[1], x[3]].iter().all(|s| (p.vmin..=p.vmax).contains(s));
            let inputs_ok = flight.iter().all(|u| (p.u_low..=p.u_high).contains(u));
            let in_domain = speeds_ok && inputs_ok;
            if !in_domain && outside == Outside::Reject {
                return Err(format!(
                    "speeds must lie in [{}, {}] mm/s and inputs in flight in [{}, {}] mm/s² (--outside conservative answers inside)",
                    p.vmin, p.vmax, p.u_low, p.u_high
                ));
            }
            let pre = |u: f64| m.in_pre_after(x, flight, u, mode, c.timing());
            let (lo, hi) = if in_domain { (pre(p.u_low), pre(p.u_high)) } else { (true, true) };
            Ok((lo, hi, m.is_bad(x[0], x[2]), in_domain))
        });
        match result {
            Ok((lo, hi, bad, in_domain)) => {
                let v = parsed.as_deref().unwrap_or(&[]);
                let a = CaptureAnswer {
                    state: v,
                    mode: mode.name(),
                    inside: lo && hi,
                    in_pre_u_low: lo,
                    in_pre_u_high: hi,
                    bad,
                    in_domain,
                };
                match format {
                    Format::Json => writeln!(out, "{}", serde_json::to_string(&a)?)?,
                    Format::Text => {
                        let state: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
                        let escape = match (lo, hi) {
                            (true, true) => "no input held is certain to avoid the area".to_string(),
                            (false, true) => "holding uL avoids it".into(),
                            (true, false) => "holding uH avoids it".into(),
                            (false, false) => "holding uL or uH avoids it".into(),
                        };
                        writeln!(
                            out,
                            "state ({}): {} the capture set of {{{}}} ({escape}){}{}",
                            state.join(", "),
                            if a.inside { "inside" } else { "outside" },
                            if mode.name() == "AB" { "A,B" } else { mode.name() },
                            if bad { ", in the bad set now" } else { "" },
                            if in_domain { "" } else { " (outside the domain: conservative)" }
                        )?
                    }
                }
            }
            Err(error) => {
                any_failed = true;
                failure(out, format, i + 1, error)?;
            }
        }
    }
    Ok(any_failed)
}
