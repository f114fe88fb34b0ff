//! `reachtab batch`: solve many specs into one directory, each in its own `reachtab solve`
//! process, so that a spec that fails to parse, diverges, is refused or crashes costs only
//! itself. A table whose metadata records the same spec text and solver is up to date and
//! skipped; a solve killed with its checkpoint on disk is resumed from it. One JSON line per
//! spec goes to the log and a summary table to stdout; the exit code is the worst outcome.

use crate::Outcome;
use anyhow::Context;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use reachtab_precompute::problem::AnyProblem;
use reachtab_tables::{Metadata, TableFile};
use serde::Serialize;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// The environment variable through which a child `solve` reports its peak memory.
pub(crate) const PEAK_FILE_ENV: &str = "REACHTAB_PEAK_FILE";

#[derive(clap::Args)]
pub struct Args {
    /// Spec files, or directories whose `*.toml` files are specs (not recursive).
    #[arg(required = true)]
    specs: Vec<PathBuf>,
    /// Where the tables (`<name>.rtab`), the solves' logs and the batch log go.
    #[arg(short, long, default_value = "tables")]
    output: PathBuf,
    /// Specs solved side by side.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Worker threads of each solve [default: the spec's `solve.threads`].
    #[arg(long)]
    threads: Option<usize>,
    /// Solve again even where the table is up to date.
    #[arg(long)]
    force: bool,
    /// The JSON-lines log [default: OUTPUT/batch.jsonl]; appended to.
    #[arg(long, value_name = "FILE")]
    log: Option<PathBuf>,
    /// Run only part I (from 0) of N: the specs split into N parts balanced by estimated
    /// cost, the same split on every machine, so that N jobs of a scheduler run one part each.
    #[arg(long, value_name = "I/N")]
    shard: Option<Shard>,
    /// After each spec, run `reachtab verify` on its table (solved now or up to date) and
    /// record the verdict; a violation, or a table that cannot be verified, makes the exit
    /// code at least 1.
    #[arg(long)]
    verify: bool,
    /// Runs of each verification [default: `verify`'s for the table's kind].
    #[arg(long, requires = "verify")]
    verify_runs: Option<usize>,
    /// Memory the running jobs may hold together (bytes; suffixes K, M, G, T for powers of
    /// 1024): a job starts only while its estimate fits beside the running ones, and a spec
    /// whose estimate alone exceeds it is refused before it starts [default: 80 % of the
    /// machine's memory].
    #[arg(long, value_name = "BYTES", value_parser = parse_bytes)]
    max_memory: Option<u128>,
    /// Print nothing but the summary and errors (no progress display).
    #[arg(short, long)]
    quiet: bool,
}

/// `--max-memory`: a byte count with an optional binary suffix (`512M`, `8G`, `1.5GiB`).
fn parse_bytes(s: &str) -> Result<u128, String> {
    let t = s.trim();
    let split = t.find(|c: char| c.is_ascii_alphabetic()).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let scale: u128 = match unit.to_ascii_uppercase().trim_end_matches("IB").trim_end_matches('B') {
        "" => 1,
        "K" => 1 << 10,
        "M" => 1 << 20,
        "G" => 1 << 30,
        "T" => 1 << 40,
        _ => return Err(format!("`{s}`: the unit must be K, M, G or T (powers of 1024), or none")),
    };
    let v: f64 = num.trim().parse().map_err(|_| format!("`{s}`: not a number of bytes"))?;
    if !(v.is_finite() && v > 0.0 && v * (scale as f64) < 1e20) {
        return Err(format!("`{s}`: must be positive"));
    }
    Ok((v * scale as f64) as u128)
}

/// 80 % of the machine's memory (`MemTotal` of `/proc/meminfo`); no limit where it cannot
/// be read.
fn default_budget() -> u128 {
    let total = std::fs::read_to_string("/proc/meminfo").ok().and_then(|m| {
        let line = m.lines().find(|l| l.starts_with("MemTotal:"))?.to_string();
        line.split_whitespace().nth(1)?.parse::<u128>().ok()
    });
    total.map_or(u128::MAX, |kib| kib * 1024 / 10 * 8)
}

/// What a `reachtab` process holds besides its problem's buffers (code, threads' stacks,
/// allocator): the estimates add it per process. Small shipped specs peak at 6 to 15 MiB
/// with buffers below 2 MiB (`docs/batch.md`).
const PROCESS_BASELINE: u128 = 16 << 20;

/// The memory the running jobs have reserved, against the budget.
struct Budget {
    limit: u128,
    used: Mutex<u128>,
    freed: std::sync::Condvar,
}

impl Budget {
    /// Waits until `bytes` fit beside what is reserved (at once when nothing is), reserves
    /// them. The caller has checked that `bytes <= limit`.
    fn acquire(&self, bytes: u128) {
        let Ok(mut used) = self.used.lock() else { return };
        while *used > 0 && *used + bytes > self.limit {
            match self.freed.wait(used) {
                Ok(u) => used = u,
                Err(_) => return,
            }
        }
        *used += bytes;
    }
    fn release(&self, bytes: u128) {
        if let Ok(mut used) = self.used.lock() {
            *used = used.saturating_sub(bytes);
        }
        self.freed.notify_all();
    }
}

fn mib(bytes: u128) -> String {
    format!("{:.1} MiB", bytes as f64 / f64::from(1 << 20))
}

/// `--shard I/N`: part `I` (from 0) of `N`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    index: usize,
    parts: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (i, n) = s.split_once('/').ok_or_else(|| format!("`{s}`: give I/N, e.g. 0/3"))?;
        let index: usize = i.trim().parse().map_err(|_| format!("`{i}` is not a part number"))?;
        let parts: usize = n.trim().parse().map_err(|_| format!("`{n}` is not a number of parts"))?;
        if parts == 0 || index >= parts {
            return Err(format!("part {index} of {parts}: I runs from 0 to N - 1"));
        }
        Ok(Self { index, parts })
    }
}

/// The part of each spec when `costs` (one per spec, in the batch's order) are split into
/// `parts` parts: the longest-processing-time rule, specs by decreasing cost (ties by their
/// order) each to the part with the least cost so far (ties to the lowest part). The same
/// specs give the same split on every machine; every spec is in exactly one part, and no
/// part exceeds the mean by more than the largest cost.
fn assign(costs: &[f64], parts: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..costs.len()).collect();
    order.sort_by(|&a, &b| costs[b].total_cmp(&costs[a]).then(a.cmp(&b)));
    let mut load = vec![0.0f64; parts.max(1)];
    let mut part = vec![0; costs.len()];
    for i in order {
        let best = (0..load.len()).min_by(|&a, &b| load[a].total_cmp(&load[b]).then(a.cmp(&b))).unwrap_or(0);
        load[best] += costs[i].max(0.0);
        part[i] = best;
    }
    part
}

/// How one spec came out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
enum Status {
    /// Up to date: the table records the same spec text and solver.
    Skipped,
    /// Solved now.
    Solved,
    /// Solved, short of success (not converged, diverged, refused): exit 1 of `solve`.
    Numerical,
    /// Killed by a signal, or no exit code.
    Killed,
    /// Refused before it started: its memory estimate alone exceeds `--max-memory`.
    TooBig,
    /// The spec did not parse or validate, or `solve` exited 2.
    BadInput,
}

impl Status {
    fn name(self) -> &'static str {
        match self {
            Self::Skipped => "skipped",
            Self::Solved => "solved",
            Self::Numerical => "numerical",
            Self::Killed => "killed",
            Self::TooBig => "too_big",
            Self::BadInput => "bad_input",
        }
    }
}

/// One line of the log.
#[derive(Clone, Debug, Serialize)]
struct Record {
    spec: String,
    name: Option<String>,
    status: Status,
    start_unix_s: f64,
    end_unix_s: f64,
    wall_time_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    memory_estimate_bytes: Option<u128>,
    #[serde(skip_serializing_if = "Option::is_none")]
    waited_for_memory_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    solve_start_unix_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    solve_end_unix_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    peak_memory_bytes: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    steps: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    solve_status: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    table: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    resumed: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    solve_log: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    verification: Option<Verification>,
}

/// What `reachtab verify` said of a table (its `--format json` summary, less the details).
#[derive(Clone, Debug, Serialize)]
struct Verification {
    /// `passed`, `violated`, or `error` (verify could not run; see `error`).
    verdict: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    runs: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    violations: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    closest: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    unit: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    closest_cells: Option<f64>,
    wall_time_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    guarantee: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
    log: String,
}

impl Verification {
    fn passed(&self) -> bool {
        self.verdict == "passed"
    }
}

/// A verification that has not (yet) given a verdict: `error`, nothing measured.
fn verification_error(log: &Path) -> Verification {
    Verification {
        verdict: "error".into(),
        runs: None,
        violations: None,
        closest: None,
        unit: None,
        closest_cells: None,
        wall_time_s: 0.0,
        guarantee: None,
        error: None,
        log: log.display().to_string(),
    }
}

/// Runs `reachtab verify TABLE --format json` in its own process, its stderr to `log`.
fn verify_table(exe: &Path, table: &Path, runs: Option<usize>, log: &Path) -> Verification {
    let clock = Instant::now();
    let mut v = verification_error(log);
    let stderr = match std::fs::File::create(log) {
        Ok(f) => f,
        Err(e) => {
            v.error = Some(format!("creating {}: {e}", log.display()));
            return v;
        }
    };
    let mut cmd = Command::new(exe);
    cmd.arg("verify").arg(table).arg("--format").arg("json");
    if let Some(n) = runs {
        cmd.arg("--runs").arg(n.to_string());
    }
    let out = cmd.stdin(Stdio::null()).stderr(stderr).output();
    v.wall_time_s = clock.elapsed().as_secs_f64();
    let out = match out {
        Ok(o) => o,
        Err(e) => {
            v.error = Some(format!("starting {}: {e}", exe.display()));
            return v;
        }
    };
    let json: Option<serde_json::Value> = serde_json::from_slice(&out.stdout).ok();
    match (out.status.code(), json) {
        (Some(0 | 1), Some(j)) => {
            let get = |k: &str| j.get(k).cloned().unwrap_or(serde_json::Value::Null);
            v.verdict = get("verdict").as_str().unwrap_or("error").to_string();
            v.runs = get("runs").as_u64();
            v.violations = get("violations").as_u64();
            v.closest = get("closest").as_f64();
            v.unit = get("unit").as_str().map(str::to_string);
            v.closest_cells = get("closest_cells").as_f64();
            v.guarantee = get("guarantee").as_str().map(str::to_string);
        }
        (code, _) => {
            let tail = std::fs::read_to_string(log).unwrap_or_default();
            let last = tail.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").to_string();
            v.error = Some(match code {
                Some(c) => format!("verify exited {c}: {last}"),
                None => format!("verify was killed ({}): {last}", out.status),
            });
        }
    }
    v
}

fn unix_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// The specs named: files as given, directories' `*.toml` files sorted by name; each once.
fn collect(paths: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("reading {}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.is_file() && f.extension().is_some_and(|x| x == "toml"))
                .collect();
            found.sort();
            anyhow::ensure!(!found.is_empty(), "{}: no *.toml specs in this directory", p.display());
            out.extend(found);
        } else {
            anyhow::ensure!(p.is_file(), "{}: no such spec file or directory", p.display());
            out.push(p.clone());
        }
    }
    let mut seen = std::collections::HashSet::new();
    out.retain(|p| seen.insert(p.canonicalize().unwrap_or_else(|_| p.clone())));
    Ok(out)
}

/// Whether `table` records exactly `text` as its spec and this solver.
fn up_to_date(table: &Path, text: &str) -> bool {
    let Ok(file) = TableFile::open(table) else { return false };
    let t = file.table();
    let Some(Ok(meta)) = t.metadata_bytes().map(Metadata::decode) else { return false };
    meta.spec_toml == text && meta.solver == reachtab_precompute::SOLVER
}

/// The peak resident memory of this process (`VmHWM` of `/proc/self/status`), in bytes.
pub(crate) fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Solves one spec (or skips it) and returns its record.
fn run_one(spec: &Path, args: &Args, exe: &Path, bar: &ProgressBar, budget: &Budget) -> Record {
    let start = unix_now();
    let clock = Instant::now();
    let mut rec = Record {
        spec: spec.display().to_string(),
        name: None,
        status: Status::BadInput,
        start_unix_s: start,
        end_unix_s: start,
        wall_time_s: 0.0,
        memory_estimate_bytes: None,
        waited_for_memory_s: None,
        solve_start_unix_s: None,
        solve_end_unix_s: None,
        peak_memory_bytes: None,
        steps: None,
        solve_status: None,
        table: None,
        resumed: None,
        solve_log: None,
        error: None,
        verification: None,
    };
    let finish = |mut r: Record| {
        r.end_unix_s = unix_now();
        r.wall_time_s = clock.elapsed().as_secs_f64();
        r
    };
    let text = match std::fs::read_to_string(spec) {
        Ok(t) => t,
        Err(e) => {
            rec.error = Some(format!("reading the spec: {e}"));
            return finish(rec);
        }
    };
    let problem = match AnyProblem::from_str(&text, Some(spec)) {
        Ok(p) => p,
        Err(e) => {
            rec.error = Some(e.to_string());
            return finish(rec);
        }
    };
    let name = problem.name().to_string();
    let need = problem.memory_estimate() + PROCESS_BASELINE;
    rec.memory_estimate_bytes = Some(need);
    let verify_need = need
        + match &problem {
            AnyProblem::Grid(p) => reachtab_studies::verify::slice_memory(p),
            _ => 0,
        };
    rec.name = Some(name.clone());
    let table = args.output.join(format!("{name}.rtab"));
    rec.table = Some(table.display().to_string());
    let logs = args.output.join("logs");
    let verify = |rec: &mut Record| {
        if args.verify && table.is_file() {
            let log = logs.join(format!("{name}.verify.log"));
            if verify_need > budget.limit {
                let mut v = verification_error(&log);
                v.error = Some(format!(
                    "verifying needs about {} (estimate), more than --max-memory {}",
                    mib(verify_need),
                    mib(budget.limit)
                ));
                rec.verification = Some(v);
                return;
            }
            bar.set_message(format!("{name}: verifying"));
            budget.acquire(verify_need);
            rec.verification = Some(verify_table(exe, &table, args.verify_runs, &log));
            budget.release(verify_need);
        }
    };
    if !args.force && up_to_date(&table, &text) {
        rec.status = Status::Skipped;
        verify(&mut rec);
        return finish(rec);
    }
    if need > budget.limit {
        rec.status = Status::TooBig;
        rec.error = Some(format!(
            "needs about {} (estimate), more than --max-memory {}; not started",
            mib(need),
            mib(budget.limit)
        ));
        return finish(rec);
    }
    bar.set_message(format!("{name}: waiting for memory"));
    let waiting = Instant::now();
    budget.acquire(need);
    rec.waited_for_memory_s = Some(waiting.elapsed().as_secs_f64());
    bar.set_message(format!("{name}: solving"));
    let log_path = logs.join(format!("{name}.log"));
    let peak_path = logs.join(format!("{name}.peak"));
    let _ = std::fs::remove_file(&peak_path);
    let ckpt = reachtab_precompute::checkpoint::path_for(&table);
    let resume = !args.force && ckpt.exists();
    let log = match std::fs::File::create(&log_path) {
        Ok(f) => f,
        Err(e) => {
            rec.error = Some(format!("creating {}: {e}", log_path.display()));
            return finish(rec);
        }
    };
    let mut cmd = Command::new(exe);
    cmd.arg("solve").arg(spec).arg("-o").arg(&table).arg("--quiet");
    if let Some(t) = args.threads {
        cmd.arg("--threads").arg(t.to_string());
    }
    if resume {
        cmd.arg("--resume");
    }
    cmd.env(PEAK_FILE_ENV, &peak_path).stdin(Stdio::null()).stdout(Stdio::null()).stderr(log);
    rec.resumed = Some(resume);
    rec.solve_log = Some(log_path.display().to_string());
    // The solve's own interval, inside its reservation: a job that waited for this one's
    // memory starts after `solve_end_unix_s`.
    rec.solve_start_unix_s = Some(unix_now());
    let status = cmd.status();
    rec.solve_end_unix_s = Some(unix_now());
    budget.release(need);
    let status = match status {
        Ok(s) => s,
        Err(e) => {
            rec.status = Status::Killed;
            rec.error = Some(format!("starting {}: {e}", exe.display()));
            return finish(rec);
        }
    };
    rec.peak_memory_bytes = std::fs::read_to_string(&peak_path).ok().and_then(|s| s.trim().parse().ok());
    let _ = std::fs::remove_file(&peak_path);
    rec.status = match status.code() {
        Some(0) => Status::Solved,
        Some(1) => Status::Numerical,
        Some(_) => Status::BadInput,
        None => Status::Killed,
    };
    if rec.status != Status::Solved {
        let tail = std::fs::read_to_string(&log_path).unwrap_or_default();
        let last = tail.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").to_string();
        rec.error = Some(match status.code() {
            Some(c) => format!("solve exited {c}: {last}"),
            None => format!("solve was killed ({status}): {last}"),
        });
    }
    if let Ok(file) = TableFile::open(&table)
        && let Some(Ok(meta)) = file.table().metadata_bytes().map(Metadata::decode)
        && meta.spec_toml == text
    {
        rec.steps = Some(meta.steps);
        rec.solve_status = Some(meta.status.name().to_string());
    }
    if matches!(rec.status, Status::Solved | Status::Numerical) {
        verify(&mut rec);
    }
    finish(rec)
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    anyhow::ensure!(args.jobs >= 1, "--jobs: at least 1");
    let mut specs = collect(&args.specs)?;
    if let Some(sh) = args.shard {
        // A spec that does not parse costs nothing and still lands in one part, which
        // records it.
        let costs: Vec<f64> =
            specs.iter().map(|p| AnyProblem::from_file(p).map_or(0.0, |p| p.cost_estimate())).collect();
        let part = assign(&costs, sh.parts);
        let total: f64 = costs.iter().sum();
        let mine: f64 = costs.iter().zip(&part).filter(|(_, p)| **p == sh.index).map(|(c, _)| c).sum();
        let all = specs.len();
        specs = specs.into_iter().zip(&part).filter(|(_, p)| **p == sh.index).map(|(s, _)| s).collect();
        if !args.quiet {
            eprintln!(
                "shard {}/{}: {} of {all} specs, {:.0} % of the estimated cost",
                sh.index,
                sh.parts,
                specs.len(),
                if total > 0.0 { 100.0 * mine / total } else { 0.0 }
            );
        }
    }
    std::fs::create_dir_all(args.output.join("logs"))
        .with_context(|| format!("creating {}", args.output.join("logs").display()))?;
    let log_path = args.log.clone().unwrap_or_else(|| args.output.join("batch.jsonl"));
    let log = Mutex::new(
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .with_context(|| format!("opening the log {}", log_path.display()))?,
    );
    let exe = std::env::current_exe().context("finding the reachtab executable")?;
    let budget = Budget {
        limit: args.max_memory.unwrap_or_else(default_budget),
        used: Mutex::new(0),
        freed: std::sync::Condvar::new(),
    };
    let draw = !args.quiet && std::io::stderr().is_terminal();
    let multi =
        MultiProgress::with_draw_target(if draw { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() });
    let total = multi.add(ProgressBar::new(specs.len() as u64));
    total.set_style(
        ProgressStyle::with_template("batch [{bar:30}] {pos}/{len} specs  {elapsed} < {eta}  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let next = std::sync::atomic::AtomicUsize::new(0);
    let records: Mutex<Vec<(usize, Record)>> = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..args.jobs.min(specs.len()) {
            s.spawn(|| {
                let bar = multi.add(ProgressBar::new_spinner());
                bar.set_style(
                    ProgressStyle::with_template("  {spinner} {elapsed:>4} {msg}")
                        .unwrap_or_else(|_| ProgressStyle::default_spinner()),
                );
                bar.enable_steady_tick(std::time::Duration::from_millis(200));
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    let Some(spec) = specs.get(i) else { break };
                    bar.reset_elapsed();
                    bar.set_message(spec.display().to_string());
                    let rec = run_one(spec, &args, &exe, &bar, &budget);
                    if let Ok(line) = serde_json::to_string(&rec)
                        && let Ok(mut f) = log.lock()
                    {
                        // One whole line per write: a killed batch leaves whole records.
                        let _ = f.write_all(format!("{line}\n").as_bytes());
                        let _ = f.flush();
                    }
                    total.inc(1);
                    total.set_message(format!("last: {} {}", rec.name.as_deref().unwrap_or("?"), rec.status.name()));
                    if let Ok(mut r) = records.lock() {
                        r.push((i, rec));
                    }
                }
                bar.finish_and_clear();
            });
        }
    });
    total.finish_and_clear();
    let mut records = records.into_inner().unwrap_or_default();
    records.sort_by_key(|(i, _)| *i);
    print_summary(&records.iter().map(|(_, r)| r).collect::<Vec<_>>(), &log_path);
    let report_path = match args.shard {
        Some(sh) => args.output.join(format!("report.{}.html", sh.index)),
        None => args.output.join("report.html"),
    };
    let rows: Vec<crate::report::Row> = records.iter().map(|(_, r)| report_row(r)).collect();
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, m)| m.trim().to_string())
        })
        .unwrap_or_else(|| "an unknown CPU".into());
    let written = format!(
        "Written {} by {} {} on {cpu} ({} threads)",
        crate::inspect::utc(unix_now() as u64),
        env!("CARGO_PKG_NAME"),
        env!("CARGO_PKG_VERSION"),
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    let page = crate::report::html(&args.output.display().to_string(), &written, &rows);
    match reachtab_tables::write_atomic(&report_path, page.as_bytes()) {
        Ok(()) => {
            if !args.quiet {
                eprintln!("report: {}", report_path.display());
            }
        }
        Err(e) => eprintln!("error: writing the report {}: {e}", report_path.display()),
    }
    let worst = records.iter().map(|(_, r)| r.status).max().unwrap_or(Status::Skipped);
    let unverified = records.iter().any(|(_, r)| r.verification.as_ref().is_some_and(|v| !v.passed()));
    Ok(match worst {
        Status::Skipped | Status::Solved if unverified => Outcome::Shortfall,
        Status::Skipped | Status::Solved => Outcome::Success,
        Status::Numerical | Status::Killed => Outcome::Shortfall,
        Status::TooBig | Status::BadInput => Outcome::BadInput,
    })
}

/// A record as the report's row.
fn report_row(r: &Record) -> crate::report::Row {
    let verification = r.verification.as_ref().map(|v| {
        let mut detail = String::new();
        if let Some(g) = &v.guarantee {
            detail.push_str(g);
            detail.push('\n');
        }
        if let (Some(n), Some(k)) = (v.runs, v.violations) {
            detail.push_str(&format!("{k} of {n} runs violate it ({:.1} s)\n", v.wall_time_s));
        }
        if let Some(c) = v.closest {
            let cells = v.closest_cells.map_or(String::new(), |c| format!(" ({c:+.3} cells)"));
            detail.push_str(&format!(
                "closest {c:+.4} {}{cells} from the guarantee's edge (negative: beyond it)\n",
                v.unit.as_deref().unwrap_or("")
            ));
        }
        if let Some(e) = &v.error {
            detail.push_str(e);
            detail.push('\n');
        }
        detail.push_str(&format!("log {}", v.log));
        (verify_cell(r), detail)
    });
    // Only a table this spec's solve made or kept: after a refused or failed solve a file of
    // that name is an older one.
    let made = matches!(r.status, Status::Solved | Status::Skipped | Status::Numerical);
    let table = r.table.as_ref().map(PathBuf::from).filter(|t| made && t.is_file());
    crate::report::Row {
        spec: r.spec.clone(),
        name: r.name.clone(),
        status: r.status.name(),
        failed: !matches!(r.status, Status::Solved | Status::Skipped)
            || r.verification.as_ref().is_some_and(|v| !v.passed()),
        wall_time_s: r.wall_time_s,
        peak_memory_bytes: r.peak_memory_bytes,
        memory_estimate_bytes: r.memory_estimate_bytes,
        steps: r.steps,
        verification,
        table,
        error: r.error.clone(),
    }
}

/// The summary's verify column: `passed`, `VIOLATED k/n`, `error` or `-`.
fn verify_cell(r: &Record) -> String {
    match &r.verification {
        None => "-".into(),
        Some(v) if v.passed() => "passed".into(),
        Some(v) if v.verdict == "violated" => {
            format!("VIOLATED {}/{}", v.violations.unwrap_or(0), v.runs.unwrap_or(0))
        }
        Some(_) => "error".into(),
    }
}

fn print_summary(records: &[&Record], log: &Path) {
    let w = records.iter().map(|r| r.spec.len()).max().unwrap_or(4).max(4);
    let verified = records.iter().any(|r| r.verification.is_some());
    let vw = records.iter().map(|r| verify_cell(r).len()).max().unwrap_or(6).max(6);
    let head_v = if verified { format!("  {:<vw$}", "verify") } else { String::new() };
    println!(
        "{:<w$}  {:<9}  {:>9}  {:>10}  {:>8}{head_v}  table / error",
        "spec", "status", "wall (s)", "peak (MiB)", "steps"
    );
    for r in records {
        let peak = r.peak_memory_bytes.map_or("-".into(), |b| format!("{:.1}", b as f64 / f64::from(1 << 20)));
        let steps = r.steps.map_or("-".into(), |s| s.to_string());
        let what = r
            .error
            .clone()
            .or_else(|| r.verification.as_ref().and_then(|v| v.error.clone()))
            .or_else(|| r.table.clone())
            .unwrap_or_default();
        let cell = if verified { format!("  {:<vw$}", verify_cell(r)) } else { String::new() };
        println!(
            "{:<w$}  {:<9}  {:>9.2}  {:>10}  {:>8}{cell}  {what}",
            r.spec,
            r.status.name(),
            r.wall_time_s,
            peak,
            steps
        );
    }
    let count = |s: Status| records.iter().filter(|r| r.status == s).count();
    println!(
        "{} specs: {} solved, {} skipped (up to date), {} numerical, {} killed, {} too big, {} bad input; log {}",
        records.len(),
        count(Status::Solved),
        count(Status::Skipped),
        count(Status::Numerical),
        count(Status::Killed),
        count(Status::TooBig),
        count(Status::BadInput),
        log.display()
    );
    if verified {
        let v: Vec<&Verification> = records.iter().filter_map(|r| r.verification.as_ref()).collect();
        let passed = v.iter().filter(|v| v.passed()).count();
        let violated = v.iter().filter(|v| v.verdict == "violated").count();
        println!(
            "verified {} tables: {passed} passed, {violated} violated, {} could not be verified",
            v.len(),
            v.len() - passed - violated
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every spec lands in exactly one part, no part exceeds the mean load by more than the
    /// largest cost (the longest-processing-time rule's guarantee), and the split depends only
    /// on the costs.
    #[test]
    fn shards_cover_every_spec_once_and_balance_the_cost() {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        for case in 0..200 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let n = 1 + (x % 40) as usize;
            let parts = 1 + case % 7;
            let costs: Vec<f64> = (0..n)
                .map(|i| {
                    let h = x.wrapping_mul(i as u64 + 1).rotate_left(17);
                    (h % 1000) as f64 * if i % 5 == 0 { 100.0 } else { 1.0 }
                })
                .collect();
            let part = assign(&costs, parts);
            assert_eq!(part.len(), n);
            assert!(part.iter().all(|&p| p < parts));
            let mut load = vec![0.0; parts];
            for (c, &p) in costs.iter().zip(&part) {
                load[p] += c;
            }
            let mean = costs.iter().sum::<f64>() / parts as f64;
            let biggest = costs.iter().copied().fold(0.0, f64::max);
            let worst = load.iter().copied().fold(0.0, f64::max);
            assert!(worst <= mean + biggest + 1e-9, "case {case}: {worst} > {mean} + {biggest}");
            assert_eq!(assign(&costs, parts), part, "deterministic");
        }
        // Four equal specs in two parts: two each.
        assert_eq!(assign(&[1.0; 4], 2), vec![0, 1, 0, 1]);
    }

    #[test]
    fn a_shard_is_i_of_n() {
        assert_eq!("2/3".parse::<Shard>(), Ok(Shard { index: 2, parts: 3 }));
        for bad in ["3/3", "0/0", "1", "a/2", "1/b", "-1/2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }
}
