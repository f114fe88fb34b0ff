//! Safe-distance specs (`[safe_distance]`, Magdici & Althoff) and their tables (format kind
//! 4).
//!
//! `solve` evaluates the closed form (`reachtab_runtime::acc::SafeDistance`) at every node
//! of the `(v_host, v_lead)` grid and stores it rounded up to `f32`, so the runtime's
//! worst-corner reading is never below the exact value. Before writing, it checks the two
//! facts that reading rests on and records the figures: the stored values rise along
//! `v_host` and fall along `v_lead` at every node, and at every `check_every`-th node in each
//! axis the closed form agrees with an independent fine-step simulation
//! (`reachtab_runtime::acc::simulate`) to
//! [`SIM_TOLERANCE`].

use crate::spec::{Ctx, SpecError, SpecFile};
use crate::table::SOLVER;
use rayon::prelude::*;
use reachtab_runtime::acc::{Profile, SafeDistance, SafeDistanceParams, SafeDistanceTable, f32_up, simulate};
use reachtab_tables::{
    Axis, METADATA_VERSION, Metadata, SectionKind, SolveStatus, TableBuilder, TableKind, WriteError,
};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// The mixed profile's default base `c`: the profile's average jerk over its first second is
/// `c - 1` = 2 m/s³, the jerk bound of the nominal controller (the paper's Table 2), so a
/// brief engagement feels like ordinary driving; with `host_min_accel = -10` full braking
/// starts after `ln 11 / ln 3` = 2.18 s, at a peak jerk of `11 ln 3` = 12.1 m/s³.
pub const DEFAULT_EXP_BASE: f64 = 3.0;

/// Largest allowed `|closed form - simulation|` (m) at the checked nodes with the default
/// 1 ms step (measured: below 2e-6 m on the shipped specs).
pub const SIM_TOLERANCE: f64 = 1e-4;

/// `[safe_distance]`: the leader's braking, the host's emergency profile, the table's grid.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafeDistanceSpec {
    /// `"full"` or `"mixed"`.
    pub profile: String,
    /// The mixed profile's base `c` (> 1; default [`DEFAULT_EXP_BASE`]).
    pub exp_base: Option<f64>,
    /// The leader's braking (m/s², < 0).
    pub lead_min_accel: f64,
    /// The host's full braking (m/s², < 0).
    pub host_min_accel: f64,
    /// The host's acceleration during the reaction time (m/s², >= 0; default 0).
    #[serde(default)]
    pub host_max_accel: f64,
    /// Reaction time (s, default 0).
    #[serde(default)]
    pub reaction_time: f64,
    /// Gap kept at the closest approach (m, default 0).
    #[serde(default)]
    pub margin: f64,
    /// Speed range of both axes (m/s, default `[0, 60]`).
    #[serde(default = "speed_range")]
    pub speed: [f64; 2],
    /// Nodes per axis `[v_host, v_lead]` (default `[601, 601]`, 0.1 m/s).
    #[serde(default = "default_nodes")]
    pub nodes: [u64; 2],
    /// Step (s) of the simulation check (default 1e-3).
    #[serde(default = "default_check_step")]
    pub check_step: f64,
    /// Every how many nodes per axis the simulation checks (default 10).
    #[serde(default = "default_check_every")]
    pub check_every: u64,
}

fn speed_range() -> [f64; 2] {
    [0.0, 60.0]
}
fn default_nodes() -> [u64; 2] {
    [601, 601]
}
fn default_check_step() -> f64 {
    1e-3
}
fn default_check_every() -> u64 {
    10
}

/// A validated safe-distance spec.
#[derive(Debug, Clone)]
pub struct SafeDistanceProblem {
    /// The spec's name (default output `<name>.rtab`).
    pub name: String,
    /// One line for people.
    pub description: Option<String>,
    /// The closed form.
    pub model: SafeDistance,
    /// The axes `v_host`, `v_lead`.
    pub axes: [Axis; 2],
    /// Simulation step (s).
    pub check_step: f64,
    /// Every how many nodes the simulation checks.
    pub check_every: u64,
    /// The spec's text, for the metadata.
    pub spec_text: String,
    /// Where it was read from.
    pub spec_path: Option<PathBuf>,
}

impl SafeDistanceProblem {
    /// Reads and validates a spec file.
    pub fn from_file(path: &Path) -> Result<Self, SpecError> {
        let text = crate::spec::read(path)?;
        Self::from_str(&text, Some(path))
    }

    /// Validates spec text.
    pub fn from_str(text: &str, path: Option<&Path>) -> Result<Self, SpecError> {
        Self::from_spec(&crate::spec::parse(text, path)?, &Ctx { text, path })
    }

    /// Validates a parsed spec: `[safe_distance]` and no table of another kind of spec.
    pub(crate) fn from_spec(f: &SpecFile, cx: &Ctx<'_>) -> Result<Self, SpecError> {
        let err = |key: &str, message: String| cx.err(key, message);
        for key in [
            "grid",
            "model",
            "game",
            "target",
            "obstacle",
            "tracking",
            "solve",
            "intersection",
            "estimator",
            "check",
            "occupancy",
        ] {
            if cx.has(key) {
                return Err(err(key, format!("a safe-distance spec ([safe_distance]) takes no [{key}]")));
            }
        }
        let Some(s) = &f.safe_distance else {
            return Err(err("safe_distance", "missing [safe_distance]".into()));
        };
        let profile = match s.profile.as_str() {
            "full" => {
                if s.exp_base.is_some() {
                    return Err(err("safe_distance.exp_base", "only the mixed profile has a base".into()));
                }
                Profile::Full
            }
            "mixed" => Profile::Mixed { base: s.exp_base.unwrap_or(DEFAULT_EXP_BASE) },
            other => return Err(err("safe_distance.profile", format!("`{other}`: expected \"full\" or \"mixed\""))),
        };
        let params = SafeDistanceParams {
            lead_min_accel: s.lead_min_accel,
            host_min_accel: s.host_min_accel,
            host_max_accel: s.host_max_accel,
            reaction_time: s.reaction_time,
            margin: s.margin,
            profile,
        };
        let model = SafeDistance::new(params).map_err(|e| match e {
            reachtab_runtime::acc::AccError::Param { name, why } => err(&format!("safe_distance.{name}"), why.into()),
            other => err("safe_distance", other.to_string()),
        })?;
        let [lo, hi] = s.speed;
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi && hi <= reachtab_runtime::acc::MAX_SPEED) {
            return Err(err("safe_distance.speed", "need 0 <= speed[0] < speed[1] <= 1000 (m/s)".into()));
        }
        for (k, n) in s.nodes.iter().enumerate() {
            if !(2..=20_001).contains(n) {
                return Err(err(&format!("safe_distance.nodes[{k}]"), format!("{n}: 2 to 20001 nodes")));
            }
        }
        if !(s.check_step.is_finite() && (1e-5..=0.1).contains(&s.check_step)) {
            return Err(err("safe_distance.check_step", "1e-5 to 0.1 s".into()));
        }
        if s.check_every == 0 {
            return Err(err("safe_distance.check_every", "at least 1".into()));
        }
        let name = f
            .name
            .clone()
            .or_else(|| cx.path.and_then(|p| p.file_stem()).map(|s| s.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "safe_distance".into());
        Ok(Self {
            name,
            description: f.description.clone(),
            model,
            axes: [Axis::bounded(lo, hi, s.nodes[0]), Axis::bounded(lo, hi, s.nodes[1])],
            check_step: s.check_step,
            check_every: s.check_every,
            spec_text: cx.text.to_string(),
            spec_path: cx.path.map(Path::to_path_buf),
        })
    }
}

/// What `solve` computed for a safe-distance spec.
#[derive(Debug, Clone)]
pub struct SafeDistanceSolution {
    /// `d_safe` rounded up to `f32`, row-major `[v_host][v_lead]` (m).
    pub values: Vec<f32>,
    /// Nodes per case of the closest approach (`Case::name`).
    pub cases: BTreeMap<&'static str, u64>,
    /// Nodes the simulation checked.
    pub sim_checked: u64,
    /// Largest `|closed form - simulation|` among them (m).
    pub sim_max_error: f64,
    /// Pairs of neighbouring nodes out of order (rising along `v_lead` or falling along
    /// `v_host`); 0 unless the closed form is wrong.
    pub monotone_violations: u64,
    /// Seconds.
    pub wall_time_s: f64,
}

impl SafeDistanceSolution {
    /// Whether the checks hold (the table may be written).
    pub fn ok(&self) -> bool {
        self.monotone_violations == 0 && self.sim_max_error <= SIM_TOLERANCE
    }
}

/// Evaluates, checks and measures (rows in parallel; the result does not depend on the
/// thread count).
pub fn solve(p: &SafeDistanceProblem) -> SafeDistanceSolution {
    let start = Instant::now();
    let [ah, al] = p.axes;
    let m = &p.model;
    let rows: Vec<(Vec<f32>, Vec<&'static str>, u64, f64)> = (0..ah.n)
        .into_par_iter()
        .map(|i| {
            let vh = ah.node(i);
            let mut row = Vec::with_capacity(al.n as usize);
            let mut cases = Vec::with_capacity(al.n as usize);
            let (mut checked, mut worst) = (0u64, 0.0f64);
            for j in 0..al.n {
                let vl = al.node(j);
                // Speeds on the grid are within [0, 1000] m/s (checked with the spec).
                let w = m.worst(vh, vl).unwrap_or(reachtab_runtime::acc::Worst {
                    d_safe: f64::INFINITY,
                    time: 0.0,
                    case: reachtab_runtime::acc::Case::Apart,
                });
                row.push(f32_up(w.d_safe));
                cases.push(w.case.name());
                let last = |k: u64, n: u64| k == n - 1;
                if (i % p.check_every == 0 || last(i, ah.n)) && (j % p.check_every == 0 || last(j, al.n)) {
                    checked += 1;
                    let sim = simulate(m, vh, vl, p.check_step).unwrap_or(f64::INFINITY);
                    worst = worst.max((w.d_safe - sim).abs());
                }
            }
            (row, cases, checked, worst)
        })
        .collect();
    let mut values = Vec::with_capacity((ah.n * al.n) as usize);
    let mut cases = BTreeMap::new();
    let (mut sim_checked, mut sim_max_error) = (0, 0.0f64);
    for (row, c, n, e) in rows {
        values.extend(row);
        for name in c {
            *cases.entry(name).or_insert(0) += 1;
        }
        sim_checked += n;
        sim_max_error = sim_max_error.max(e);
    }
    let at = |i: u64, j: u64| values[(i * al.n + j) as usize];
    let mut monotone_violations = 0;
    for i in 0..ah.n {
        for j in 0..al.n {
            monotone_violations += u64::from(i + 1 < ah.n && at(i + 1, j) < at(i, j));
            monotone_violations += u64::from(j + 1 < al.n && at(i, j + 1) > at(i, j));
        }
    }
    SafeDistanceSolution {
        values,
        cases,
        sim_checked,
        sim_max_error,
        monotone_violations,
        wall_time_s: start.elapsed().as_secs_f64(),
    }
}

/// The table for a solved safe-distance spec.
pub fn table_builder(p: &SafeDistanceProblem, s: &SafeDistanceSolution) -> Result<TableBuilder, WriteError> {
    let params = p.model.params();
    let [ah, al] = p.axes;
    let cases: Vec<String> = s.cases.iter().map(|(k, v)| format!("{k} {v}")).collect();
    let meta = Metadata {
        version: METADATA_VERSION,
        solver: SOLVER.into(),
        created_unix_s: SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs()),
        spec_name: p.name.clone(),
        spec_path: p.spec_path.as_ref().map(|q| q.display().to_string()),
        spec_toml: p.spec_text.clone(),
        settings: vec![
            ("profile".into(), params.profile.name().into()),
            ("check_step".into(), p.check_step.to_string()),
            ("check_every".into(), p.check_every.to_string()),
        ],
        status: SolveStatus::Converged,
        steps: 0,
        wall_time_s: s.wall_time_s,
        threads: rayon::current_num_threads() as u32,
        notes: vec![
            "d_safe from the closed form at each node, rounded up to f32; read a query at the cell's \
             worst corner (v_host rounded up, v_lead rounded down): never below the exact value"
                .into(),
            format!(
                "checked: values rise with v_host and fall with v_lead at every node ({} pairs out of order); \
                 {} nodes against a {} s step simulation, largest difference {:.2e} m",
                s.monotone_violations, s.sim_checked, p.check_step, s.sim_max_error
            ),
            format!("closest approach by case (nodes): {}", cases.join(", ")),
        ],
    };
    let corner = s.values.last().copied().unwrap_or(0.0);
    let max_at_slow_leader = (0..ah.n).map(|i| s.values[(i * al.n) as usize]).fold(0.0f32, f32::max);
    let mut b = TableBuilder::new(TableKind::SafeDistance, &p.axes)
        .axis_labels(&[("v_host", "m/s"), ("v_lead", "m/s")])
        .model(0, &SafeDistanceTable::to_params(params))
        .scalar("lead_min_accel", params.lead_min_accel)
        .scalar("host_min_accel", params.host_min_accel)
        .scalar("host_max_accel", params.host_max_accel)
        .scalar("reaction_time", params.reaction_time)
        .scalar("margin", params.margin);
    if let Profile::Mixed { base } = params.profile {
        b = b
            .scalar("exp_base", base)
            .scalar("exp_duration", p.model.exponential_duration())
            .scalar("peak_jerk", p.model.peak_jerk());
    }
    b.scalar("d_safe_max", f64::from(max_at_slow_leader))
        .scalar("d_safe_at_top_corner", f64::from(corner))
        .scalar("sim_checked", s.sim_checked as f64)
        .scalar("sim_max_error", s.sim_max_error)
        .scalar("monotone_violations", s.monotone_violations as f64)
        .section_f32(SectionKind::Value, &[ah.n, al.n], &s.values)
        .metadata(&meta)
}
