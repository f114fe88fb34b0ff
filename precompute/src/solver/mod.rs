//! The level-set solver: CFL-adaptive TVD Runge–Kutta in τ = -t over the row kernel, with
//! the modes' post-processing fused into each step's last stage. Owns only the buffers it
//! needs: the value and the RK stages, plus the target, obstacle and time-to-reach grids when
//! the mode uses them.

mod coefficients;
mod kernel;
mod lanes;
pub mod schemes;
mod semi_lagrangian;
pub mod settings;

use crate::grid::Grid;
use crate::shapes::Shape;
use coefficients::Coefficients;
pub use kernel::Simd;
use kernel::{Alpha, Clamp, Finish, Kernel, Scratch, Stage, TargetOp};
use rayon::prelude::*;
use reachtab_runtime::Role;
use reachtab_runtime::models::{ControlAffine, ModelId, Parts, max_abs_partials_from_parts};
use reachtab_tables::SolveStatus;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

pub use settings::{Dissipation, Integrator, Mode, SEMI_LAGRANGIAN_FEET_LIMIT, Scheme, Settings, SettingsError, Tube};

/// A registered model: its id and its `f64` parameter vector in registry order.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSpec {
    /// Registry id.
    pub id: ModelId,
    /// Parameters, in the order of `id.param_names()`.
    pub params: Vec<f64>,
}

/// Where the convergence test looks: among the nodes [`ConvergeRegion::counts`] accepts,
/// those whose value at the window's start is at most the cap of the current value (every
/// node where there is no cap). A NaN is always counted, so a divergence is seen.
pub trait ConvergeRegion: Sync {
    /// The cap for the current value `v` on `grid`, or `None` to count every node.
    fn cap(&self, grid: &Grid, v: &[f32]) -> Option<f32>;
    /// Whether node `i` of `grid` may count.
    fn counts(&self, grid: &Grid, i: usize) -> bool;
}

/// Everything the solver reads: the grid, the model (for [`run`]), the inputs' roles, the
/// target (its signed distance is l(x)) and obstacle, the settings, and where the
/// convergence test looks. [`Problem::job`](crate::Problem::job) makes one from a spec.
#[derive(Clone, Copy)]
pub struct Job<'a> {
    /// The state grid.
    pub grid: &'a Grid,
    /// The registered model, if any (a horizon of 0 needs none).
    pub model: Option<&'a ModelSpec>,
    /// Roles of the control and of the disturbance.
    pub roles: (Role, Role),
    /// The target set.
    pub target: &'a Shape,
    /// The obstacle set, if any.
    pub obstacle: Option<&'a Shape>,
    /// What to compute and how (validated: [`check`]).
    pub settings: &'a Settings,
    /// Where the convergence test looks (`None`: every node).
    pub region: Option<&'a dyn ConvergeRegion>,
}

impl Job<'_> {
    /// l(x): the target's signed distance at every node.
    pub fn initial_value(&self) -> Vec<f32> {
        let periods = self.grid.periods();
        self.grid.tabulate(|x| self.target.signed_distance(x, &periods))
    }
}

/// Checks a job before any buffer is allocated: [`Settings::validate`], then what the
/// settings need of the grid and the model (semi-Lagrangian dimensions, axis lengths, splits
/// and the memory of the feet; a Hamiltonian separable by axis for Godunov's flux).
pub fn check(job: &Job<'_>) -> Result<(), SettingsError> {
    let settings = job.settings;
    settings.validate()?;
    let grid = job.grid;
    if settings.scheme == Scheme::SemiLagrangian {
        // Each foot reads 4^N nodes (the cubic's taps), and its cell must have a node
        // either side of it.
        if grid.ndim() > 4 && settings.split.is_empty() {
            return Err(SettingsError::SemiLagrangianDims { dims: grid.ndim() });
        }
        if let Some(axis) = grid.axes().iter().position(|a| a.n < 4) {
            return Err(SettingsError::SemiLagrangianAxis { axis });
        }
        if let Some(m) = job.model {
            if !settings.split.is_empty()
                && let Some(why) = model_split_refusal(m, grid, job.roles, &settings.split)
            {
                return Err(SettingsError::Split(why));
            }
            let bytes = model_feet_bytes(m, grid, job.roles, &settings.split);
            if bytes > SEMI_LAGRANGIAN_FEET_LIMIT {
                return Err(SettingsError::SemiLagrangianFeet { bytes });
            }
        }
    }
    if settings.dissipation == Dissipation::Godunov
        && let Some(why) = job.model.and_then(|m| model_inseparable(m, grid, job.roles))
    {
        return Err(SettingsError::Inseparable(why));
    }
    Ok(())
}

/// Where a solve stands: everything needed to continue it exactly (a checkpoint holds this).
#[derive(Debug, Clone, PartialEq)]
pub struct SolveState {
    /// Time integrated so far, τ = -t (s).
    pub tau: f64,
    /// Steps taken.
    pub steps: u64,
    /// The value at τ.
    pub value: Vec<f32>,
    /// Earliest τ each node entered V <= 0 (infinite where not yet), if recorded.
    pub time_to_reach: Option<Vec<f32>>,
    /// Values stored at the requested times so far.
    pub slices: Vec<(f64, Vec<f32>)>,
    /// Convergence bookkeeping: τ at the start of the current window.
    pub window_start: f64,
    /// The value at `window_start` (kept only when the spec sets `converge_tol`): the
    /// convergence test compares max |V(τ) - V(window start)| with the tolerance.
    pub window_value: Option<Vec<f32>>,
    /// max |ΔV| of the last step.
    pub last_change: f64,
}

/// How a run ended (a numerical outcome, not an error).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// τ reached the horizon.
    Horizon,
    /// The convergence test passed at `state.tau`.
    Converged,
    /// Stopped by the interrupt flag; `state` is consistent and resumable.
    Interrupted,
    /// The value became non-finite.
    Diverged,
}

/// Facts about a run, known once it starts.
#[derive(Debug, Clone)]
pub struct RunInfo {
    /// Horizon (s).
    pub horizon: f64,
    /// CFL time step (s), constant: the dissipation bounds do not depend on V.
    pub dt: f64,
    /// Grid nodes.
    pub nodes: usize,
    /// Bytes of all full-grid buffers the solver holds.
    pub memory_bytes: usize,
    /// Worker threads.
    pub threads: usize,
    /// Whether the model's pieces were tabulated (else evaluated per node).
    pub tabulated: bool,
    /// The kernel build that ran.
    pub simd: Simd,
}

/// Progress after a step.
#[derive(Debug, Clone)]
pub struct Progress {
    /// τ reached.
    pub tau: f64,
    /// Horizon.
    pub horizon: f64,
    /// Steps taken.
    pub steps: u64,
    /// The step just taken.
    pub dt: f64,
    /// max |ΔV| over that step.
    pub max_change: f64,
    /// Seconds since the run (or the resumed run) started.
    pub elapsed: f64,
}

/// Receives progress. The CLI draws a bar; tests record; the default ignores.
pub trait Observer: Send {
    /// Once, before the first step.
    fn started(&mut self, _info: &RunInfo) {}
    /// After every step.
    fn stepped(&mut self, _progress: &Progress) {}
}

/// An observer that ignores everything.
pub struct Silent;
impl Observer for Silent {}

/// Writes a checkpoint of the state it is given.
pub type CheckpointFn<'a> = dyn FnMut(&SolveState) + Send + 'a;

/// Things the caller controls during a run.
pub struct Control<'a> {
    /// Progress sink.
    pub observer: &'a mut dyn Observer,
    /// Set to stop after the current step (Ctrl-C).
    pub interrupt: Option<&'a AtomicBool>,
    /// Called with the state now and then (`every` seconds of wall time) and when
    /// interrupted; the driver writes checkpoints here.
    pub checkpoint: Option<(f64, &'a mut CheckpointFn<'a>)>,
    /// The kernel build to run; `None`: [`simd_level`]. One the CPU lacks is replaced by the
    /// best it has below it.
    pub simd: Option<Simd>,
}

/// The result of [`run`].
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Final state.
    pub state: SolveState,
    /// Why it stopped.
    pub ending: Ending,
    /// Facts of the run.
    pub info: RunInfo,
    /// When the convergence test passed (τ) and the residual it saw.
    pub converged: Option<(f64, f64)>,
}

/// What a solve produced: [`Outcome`] with its status and wall time.
#[derive(Debug, Clone)]
pub struct Solution {
    /// Final state (value, time to reach, stored slices).
    pub state: SolveState,
    /// How the solve ended.
    pub status: SolveStatus,
    /// Wall-clock seconds of this run (not counting earlier runs of a resumed solve).
    pub wall_time_s: f64,
    /// Facts of the run (time step, memory, threads).
    pub info: RunInfo,
    /// τ at which the convergence test passed, and the residual it saw.
    pub converged: Option<(f64, f64)>,
}

impl Solution {
    /// The value function at the final time.
    pub fn values(&self) -> &[f32] {
        &self.state.value
    }
}

/// The builds of the row kernel this CPU can run, from the baseline up.
pub fn simd_levels() -> Vec<Simd> {
    let mut levels = vec![Simd::Baseline];
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx2") && has!("fma") {
            levels.push(Simd::Avx2);
            if has!("avx512f") && has!("avx512vl") {
                levels.push(Simd::Avx512);
            }
        }
    }
    levels
}

/// The best build of the row kernel this CPU runs, capped by `REACHTAB_SIMD`
/// (`baseline`, `avx2` or `avx512`; for comparisons). All builds give bit-identical tables.
pub fn simd_level() -> Simd {
    let cap = std::env::var("REACHTAB_SIMD")
        .ok()
        .and_then(|c| [Simd::Baseline, Simd::Avx2, Simd::Avx512].into_iter().find(|l| l.name() == c));
    simd_levels().into_iter().filter(|l| cap.is_none_or(|c| *l <= c)).max().unwrap_or(Simd::Baseline)
}

/// The larger of two changes, NaN if either is (`f32::max` would drop a NaN and hide a
/// divergence).
fn nan_max(a: f32, b: f32) -> f32 {
    if a.is_nan() || b.is_nan() { f32::NAN } else { a.max(b) }
}

/// The starting state of a job: l(x), and the time-to-reach grid if asked for.
pub fn initial_state(job: &Job<'_>) -> SolveState {
    let value = job.initial_value();
    let time_to_reach =
        job.settings.time_to_reach.then(|| value.iter().map(|&v| if v <= 0.0 { 0.0 } else { f32::INFINITY }).collect());
    let window_value = job.settings.converge_tol.map(|_| value.clone());
    SolveState {
        tau: 0.0,
        steps: 0,
        value,
        time_to_reach,
        slices: Vec::new(),
        window_start: 0.0,
        window_value,
        last_change: 0.0,
    }
}

use reachtab_runtime::for_each_model;

/// Why `model`'s Hamiltonian is not a sum of one term per axis on `grid`, if it is not: an
/// input whose column of G or E has non-zero entries in two rows at some node (such an input
/// couples the axes, and Godunov's flux then has no closed form). An input whose role is
/// `Absent` enters linearly and never couples. Every node is checked up to 2^20 nodes, else
/// 2^20 nodes drawn at random (the models' sparsity patterns do not depend on the state beyond
/// isolated zeros).
pub fn inseparable<S, const N: usize, const M: usize, const K: usize>(
    model: &S,
    grid: &Grid,
    roles: (Role, Role),
) -> Option<String>
where
    S: ControlAffine<f32, N, M, K>,
{
    let all = grid.len() <= 1 << 20;
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut x = vec![0.0f64; N];
    for i in 0..grid.len().min(1 << 20) {
        let node = if all {
            i
        } else {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % grid.len() as u64) as usize
        };
        grid.coords(node, &mut x);
        let xs: [f32; N] = std::array::from_fn(|k| x[k] as f32);
        let parts: Parts<f32, N, M, K> = Parts::of(model, &xs);
        let coupled = |col: &dyn Fn(usize) -> f32| (0..N).filter(|&k| col(k) != 0.0).count() > 1;
        let axes = |col: &dyn Fn(usize) -> f32| (0..N).filter(|&k| col(k) != 0.0).collect::<Vec<_>>();
        for j in 0..M {
            if roles.0 != Role::Absent && coupled(&|k| parts.control[k][j]) {
                return Some(format!("control {j} moves axes {:?} at x = {xs:?}", axes(&|k| parts.control[k][j])));
            }
        }
        for q in 0..K {
            if roles.1 != Role::Absent && coupled(&|k| parts.disturbance[k][q]) {
                let a = axes(&|k| parts.disturbance[k][q]);
                return Some(format!("disturbance {q} moves axes {a:?} at x = {xs:?}"));
            }
        }
    }
    None
}

/// An upper bound, known before any buffer is allocated, of the bytes a fresh solve of `job`
/// holds in grids: what [`RunInfo::memory_bytes`] counts (the value, the integrator's
/// stages, the target, obstacle, time-to-reach and convergence grids the mode reads, the
/// stored slices, the semi-Lagrangian feet) plus one grid for the model's coefficient
/// tables, which never take more (`coefficients`).
pub fn memory_bound(job: &Job<'_>) -> u128 {
    let nodes = job.grid.len() as u128;
    let settings = job.settings;
    let Some(spec) = job.model else { return 4 * nodes };
    let one = |b: bool| u128::from(b);
    let window = one(settings.converge_tol.is_some());
    let saved = settings.save_times.len() as u128;
    if settings.scheme == Scheme::SemiLagrangian {
        let scratch = settings.split.len().saturating_sub(1).min(2) as u128;
        let feet = model_feet_bytes(spec, job.grid, job.roles, &settings.split);
        return (3 + scratch + window + saved) * 4 * nodes + feet;
    }
    let stages: u128 = match settings.integrator {
        Integrator::Rk1 | Integrator::Rk2 => 2,
        Integrator::Rk3 => 3,
    };
    let target = one(!matches!((settings.mode, settings.tube), (Mode::Brs, _) | (Mode::Brt, Tube::Hamiltonian)));
    let grids = stages + target + one(job.obstacle.is_some()) + one(settings.time_to_reach) + window + saved + 1;
    grids * 4 * nodes
}

/// Bytes of the semi-Lagrangian feet of a registered model on `grid` (nodes x input
/// candidates x axes floats, summed over the groups of `split`), to refuse a spec before
/// allocating them.
fn model_feet_bytes(spec: &ModelSpec, grid: &Grid, roles: (Role, Role), split: &[Vec<usize>]) -> u128 {
    let p = &spec.params;
    macro_rules! go {
        ($t:ty, $n:literal, $m:literal, $k:literal) => {
            match <$t>::from_params(p) {
                Ok(model) => {
                    let masks = semi_lagrangian::input_rows(&model, grid, roles);
                    semi_lagrangian::feet_bytes::<$t, $n, $m, $k>(&model, grid, roles, &masks, split)
                }
                Err(_) => unreachable!("model parameters validated with the same constructor"),
            }
        };
    }
    for_each_model!(spec.id, go)
}

/// Why `split` cannot split the semi-Lagrangian steps of a registered model on `grid`
/// (`solve.split`), or `None`.
fn model_split_refusal(spec: &ModelSpec, grid: &Grid, roles: (Role, Role), split: &[Vec<usize>]) -> Option<String> {
    let p = &spec.params;
    macro_rules! go {
        ($t:ty, $n:literal, $m:literal, $k:literal) => {
            match <$t>::from_params(p) {
                Ok(model) => semi_lagrangian::split_refusal::<$n, $m, $k>(
                    &semi_lagrangian::input_rows(&model, grid, roles),
                    split,
                ),
                Err(_) => unreachable!("model parameters validated with the same constructor"),
            }
        };
    }
    for_each_model!(spec.id, go)
}

/// [`inseparable`] for a registered model on `grid`.
fn model_inseparable(spec: &ModelSpec, grid: &Grid, roles: (Role, Role)) -> Option<String> {
    let p = &spec.params;
    macro_rules! go {
        ($t:ty, $n:literal, $m:literal, $k:literal) => {
            match <$t>::from_params(p) {
                Ok(model) => inseparable::<$t, $n, $m, $k>(&model, grid, roles),
                Err(_) => unreachable!("model parameters validated with the same constructor"),
            }
        };
    }
    for_each_model!(spec.id, go)
}

/// Integrates `job` from `state` to its horizon (or convergence, or interrupt).
pub fn run(job: &Job<'_>, state: SolveState, threads: usize, control: &mut Control<'_>) -> Outcome {
    let Some(spec) = job.model else {
        let info = RunInfo {
            horizon: 0.0,
            dt: 0.0,
            nodes: job.grid.len(),
            memory_bytes: 4 * job.grid.len(),
            threads,
            tabulated: false,
            simd: Simd::Baseline,
        };
        return Outcome { state, ending: Ending::Horizon, info, converged: None };
    };
    let p = &spec.params;
    // Parameters were validated with the same constructors when the job's model was made.
    macro_rules! go {
        ($t:ty, $n:literal, $m:literal, $k:literal) => {
            match <$t>::from_params(p) {
                Ok(model) => run_with_model::<$t, $n, $m, $k>(job, &model, state, threads, control),
                Err(_) => unreachable!("model parameters validated with the same constructor"),
            }
        };
    }
    for_each_model!(spec.id, go)
}

/// Integrates `job` with an explicit model (any `ControlAffine` type, registered or not;
/// the job's own model is ignored). `N` must equal the grid's dimension.
pub fn run_with_model<S, const N: usize, const M: usize, const K: usize>(
    job: &Job<'_>,
    model: &S,
    state: SolveState,
    threads: usize,
    control: &mut Control<'_>,
) -> Outcome
where
    S: ControlAffine<f32, N, M, K> + Sync,
{
    assert_eq!(job.grid.ndim(), N, "model state dimension must match the grid");
    let settings = job.settings;
    let grid = job.grid;
    let axes = grid.axes();
    let shape: [usize; N] = std::array::from_fn(|k| axes[k].n as usize);
    let inv_dx: [f32; N] = std::array::from_fn(|k| (1.0 / axes[k].spacing()) as f32);
    let periodic: [bool; N] = std::array::from_fn(|k| axes[k].periodic);
    let row_len = shape[N - 1];
    let rows = grid.len() / row_len;
    let coef = Coefficients::new(model, grid);
    let entries = Coefficients::<S, N, M, K>::ENTRIES;

    // One pass for the time step and the global dissipation: max over nodes of Σ a_i / dx_i
    // and of each a_i, with a = max |∂H/∂p| over all inputs.
    let bounds = (&coef.control_bounds, &coef.disturbance_bounds);
    let (cfl_rate, alpha_max) = (0..rows)
        .into_par_iter()
        .fold(
            || (vec![vec![0.0f32; row_len]; entries], vec![None; entries], vec![0usize; N], 0.0f64, [0.0f32; N]),
            |(mut rows_buf, mut konst, mut lead, mut rate, mut amax), row| {
                let mut r = row;
                for k in (0..N - 1).rev() {
                    lead[k] = r % shape[k];
                    r /= shape[k];
                }
                coef.fill_row(&lead[..N - 1], row_len, &mut rows_buf, &mut konst);
                for i in 0..row_len {
                    let parts: Parts<f32, N, M, K> = Coefficients::<S, N, M, K>::parts_at(&rows_buf, &konst, i);
                    let a = max_abs_partials_from_parts(&parts, bounds);
                    let s: f64 = a.iter().zip(&inv_dx).map(|(a, d)| f64::from(*a) * f64::from(*d)).sum();
                    rate = rate.max(s);
                    for (m, v) in amax.iter_mut().zip(&a) {
                        *m = m.max(*v);
                    }
                }
                (rows_buf, konst, lead, rate, amax)
            },
        )
        .map(|(_, _, _, r, a)| (r, a))
        .reduce(|| (0.0, [0.0; N]), |(r1, a1), (r2, a2)| (r1.max(r2), std::array::from_fn(|k| a1[k].max(a2[k]))));
    // The CFL bound must use the dissipation coefficients the scheme actually applies: with
    // global Lax–Friedrichs those are the per-axis maxima over the grid, whose sum of
    // α_i / dx_i can far exceed max_x Σ a_i(x) / dx_i when the maxima sit in different places.
    let rate = match settings.dissipation {
        Dissipation::Global => alpha_max.iter().zip(&inv_dx).map(|(a, d)| f64::from(*a) * f64::from(*d)).sum(),
        Dissipation::Local | Dissipation::LocalLocal | Dissipation::Godunov => cfl_rate,
    };
    let dt_cfl = if rate > 0.0 { settings.cfl / rate } else { f64::INFINITY };
    if settings.scheme == Scheme::SemiLagrangian {
        drop(coef); // the finite differences' tables: not needed by the feet
        return run_semi_lagrangian(job, model, state, threads, control, cfl_rate);
    }

    let alpha = match settings.dissipation {
        Dissipation::Global => Alpha::Global(alpha_max),
        Dissipation::Local => Alpha::Local,
        Dissipation::LocalLocal => Alpha::LocalLocal,
        Dissipation::Godunov => {
            // Registered models are checked by `check`; this catches an
            // explicit model passed here.
            if let Some(why) = inseparable(model, grid, job.roles) {
                panic!("dissipation = \"godunov\" needs a Hamiltonian separable by axis: {why}");
            }
            Alpha::Godunov
        }
    };
    let (clamp, target_op) = match (settings.mode, settings.tube) {
        (Mode::Brs, _) => (Clamp::None, TargetOp::None),
        (Mode::Brt, Tube::Hamiltonian) => (Clamp::NonPositive, TargetOp::None),
        (Mode::Brt, Tube::Value) | (Mode::ReachAvoid, _) => (Clamp::None, TargetOp::Min),
        (Mode::MaxOverTime, _) => (Clamp::None, TargetOp::Max),
    };
    let kernel = Kernel {
        coef: &coef,
        shape,
        periodic,
        inv_dx,
        scheme: settings.scheme,
        alpha,
        roles: job.roles,
        clamp,
        simd: match control.simd {
            None => simd_level(),
            Some(want) => simd_levels().into_iter().filter(|l| *l <= want).max().unwrap_or(Simd::Baseline),
        },
        group_nodes: kernel::GROUP_NODES,
    };

    // Buffers: the value and RK stages, and only what the mode reads.
    let periods = grid.periods();
    let target = (target_op != TargetOp::None).then(|| job.initial_value());
    let obstacle = job.obstacle.map(|o| grid.tabulate(|x| -o.signed_distance(x, &periods)));
    let stages = match settings.integrator {
        Integrator::Rk1 => 2,
        Integrator::Rk2 => 2,
        Integrator::Rk3 => 3,
    };
    let mut a_buf = vec![0.0f32; grid.len()];
    let mut b_buf = if stages == 3 { vec![0.0f32; grid.len()] } else { Vec::new() };
    let full = |v: bool| usize::from(v);
    let grids = stages
        + full(target.is_some())
        + full(obstacle.is_some())
        + full(state.time_to_reach.is_some())
        + full(state.window_value.is_some())
        + state.slices.len()
        + settings.save_times.len();
    let info = RunInfo {
        horizon: settings.horizon,
        dt: dt_cfl,
        nodes: grid.len(),
        memory_bytes: grids * 4 * grid.len(),
        threads,
        tabulated: coef.tabulated(),
        simd: kernel.simd,
    };

    let rows_per_task = (4096 / row_len).max(1);
    let chunk = rows_per_task * row_len;
    let stage = |src: &[f32],
                 old: Option<&[f32]>,
                 out: &mut [f32],
                 ttr: Option<&mut [f32]>,
                 (a, b, dt): (f32, f32, f32),
                 finish: Option<&Finish<'_>>|
     -> f32 {
        let task = |(t, (out, ttr)): (usize, (&mut [f32], Option<&mut [f32]>)), scratch: &mut Scratch| {
            let stage = Stage { src, old, first_row: t * rows_per_task, a, b, dt, finish };
            kernel.stage_rows(&stage, out, ttr, scratch)
        };
        let init = || Scratch::new(N, entries, row_len, kernel.group_rows());
        match ttr {
            Some(ttr) => out
                .par_chunks_mut(chunk)
                .zip(ttr.par_chunks_mut(chunk))
                .map(|(o, t)| (o, Some(t)))
                .enumerate()
                .map_init(init, |s, x| task(x, s))
                .reduce(|| 0.0, nan_max),
            None => out
                .par_chunks_mut(chunk)
                .map(|o| (o, None))
                .enumerate()
                .map_init(init, |s, x| task(x, s))
                .reduce(|| 0.0, nan_max),
        }
    };

    let mut step = |value: &mut Vec<f32>, ttr: Option<&mut [f32]>, dt: f64, tau_new: f64| -> f32 {
        let finish = Finish {
            target: target.as_deref().map(|l| (l, target_op)),
            obstacle: obstacle.as_deref(),
            tau: tau_new as f32,
        };
        let dtf = dt as f32;
        let u = value;
        match settings.integrator {
            Integrator::Rk1 => {
                let c = stage(u, Some(u), &mut a_buf, ttr, (0.0, 1.0, dtf), Some(&finish));
                std::mem::swap(u, &mut a_buf);
                c
            }
            Integrator::Rk2 => {
                stage(u, Some(u), &mut a_buf, None, (0.0, 1.0, dtf), None);
                stage(&a_buf, None, u, ttr, (0.5, 0.5, dtf), Some(&finish))
            }
            Integrator::Rk3 => {
                stage(u, Some(u), &mut a_buf, None, (0.0, 1.0, dtf), None);
                stage(&a_buf, Some(u), &mut b_buf, None, (0.75, 0.25, dtf), None);
                stage(&b_buf, None, u, ttr, (1.0 / 3.0, 2.0 / 3.0, dtf), Some(&finish))
            }
        }
    };
    drive(job, state, control, info, &mut step)
}

/// One step of a scheme: the value (updated in place), the time-to-reach record, the step and
/// τ after it; returns max |ΔV| (NaN if the value diverged).
type StepFn<'s> = dyn FnMut(&mut Vec<f32>, Option<&mut [f32]>, f64, f64) -> f32 + 's;

/// The time loop every scheme shares: steps of `dt_cfl` that land on stored times and the
/// horizon, progress, the convergence test, checkpoints and interrupts.
fn drive(
    job: &Job<'_>,
    mut state: SolveState,
    control: &mut Control<'_>,
    info: RunInfo,
    step: &mut StepFn<'_>,
) -> Outcome {
    let settings = job.settings;
    let grid = job.grid;
    let dt_cfl = info.dt;
    let chunk = 4096;
    control.observer.started(&info);
    let started = Instant::now();
    let mut last_checkpoint = Instant::now();
    let horizon = settings.horizon;
    let mut save_times: Vec<f64> = settings.save_times.clone();
    save_times.sort_by(f64::total_cmp);
    save_times.dedup();
    let mut converged = None;
    let mut ending = Ending::Horizon;
    while state.tau < horizon {
        if control.interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
            ending = Ending::Interrupted;
            break;
        }
        // Land exactly on the next stored time or the horizon.
        let next = save_times.iter().copied().find(|&t| t > state.tau).unwrap_or(horizon).min(horizon);
        let remaining = next - state.tau;
        let (dt, lands) = if dt_cfl >= remaining * (1.0 - 1e-9) { (remaining, true) } else { (dt_cfl, false) };
        let tau_new = if lands { next } else { state.tau + dt };
        let change = step(&mut state.value, state.time_to_reach.as_deref_mut(), dt, tau_new);
        state.tau = tau_new;
        state.steps += 1;
        state.last_change = f64::from(change);
        if !change.is_finite() {
            ending = Ending::Diverged;
            break;
        }
        if lands && save_times.contains(&next) && !state.slices.iter().any(|(t, _)| *t == next) {
            state.slices.push((next, state.value.clone()));
        }
        control.observer.stepped(&Progress {
            tau: state.tau,
            horizon,
            steps: state.steps,
            dt,
            max_change: f64::from(change),
            elapsed: started.elapsed().as_secs_f64(),
        });
        if let Some(tol) = settings.converge_tol
            && state.tau - state.window_start >= settings.converge_window * (1.0 - 1e-12)
        {
            // max |V(τ) - V(window start)| over the grid: the change over the whole window
            // (not the sum of per-step maxima, which oscillations inflate several-fold).
            let Some(window) = state.window_value.as_mut() else {
                // No start of this window on record (cannot happen for states made here):
                // start one now rather than compare V with itself.
                state.window_value = Some(state.value.clone());
                state.window_start = state.tau;
                continue;
            };
            // A tracking solve measures only the region its bound reads (see
            // `Tracking::converge_cap`); NaN is always counted.
            let region = job.region.and_then(|r| r.cap(grid, &state.value).map(|c| (r, c)));
            let moved = state
                .value
                .par_chunks(chunk)
                .zip(window.par_chunks(chunk))
                .enumerate()
                .map(|(c, (v, w))| {
                    v.iter().zip(w).enumerate().fold(0.0f32, |m, (j, (a, b))| {
                        let counted = region.is_none_or(|(t, cap)| {
                            a.is_nan() || b.is_nan() || (*b <= cap && t.counts(grid, c * chunk + j))
                        });
                        if counted { nan_max(m, (a - b).abs()) } else { m }
                    })
                })
                .reduce(|| 0.0, nan_max);
            if f64::from(moved) < tol {
                converged = Some((state.tau, f64::from(moved)));
                ending = Ending::Converged;
                break;
            }
            window.copy_from_slice(&state.value);
            state.window_start = state.tau;
        }
        if let Some((every, save)) = control.checkpoint.as_mut()
            && last_checkpoint.elapsed().as_secs_f64() >= *every
        {
            save(&state);
            last_checkpoint = Instant::now();
        }
    }
    if ending == Ending::Interrupted
        && let Some((_, save)) = control.checkpoint.as_mut()
    {
        save(&state);
    }
    Outcome { state, ending, info, converged }
}

/// A max-over-time solve by semi-Lagrangian steps (`semi_lagrangian.rs`): steps of `cfl`
/// times the CFL step (`cfl_rate` = max over nodes of Σ_i max|∂H/∂p_i| / dx_i), feet by RK4 in
/// sub-steps of at most one CFL step each.
fn run_semi_lagrangian<S, const N: usize, const M: usize, const K: usize>(
    job: &Job<'_>,
    model: &S,
    state: SolveState,
    threads: usize,
    control: &mut Control<'_>,
    cfl_rate: f64,
) -> Outcome
where
    S: ControlAffine<f32, N, M, K> + Sync,
{
    let settings = job.settings;
    let grid = job.grid;
    let roles = job.roles;
    let dt = if cfl_rate > 0.0 { settings.cfl / cfl_rate } else { settings.horizon.max(1.0) };
    let substeps = settings.cfl.ceil().max(1.0) as usize;
    let split = &settings.split;
    // Which rows each input moves: one pass over the grid, for the check and every feet build.
    let masks = semi_lagrangian::input_rows(model, grid, roles);
    if !split.is_empty()
        && let Some(why) = semi_lagrangian::split_refusal::<N, M, K>(&masks, split)
    {
        // Registered models are checked by `check`; this catches an explicit
        // model passed here.
        panic!("solve.split cannot split this model's steps: {why}");
    }
    let sl = semi_lagrangian::Steps::new::<S, N, M, K>(model, grid, roles, &masks, split, dt, substeps);
    // Max over time (the only mode it takes, without obstacles): V = max(V, l) every step.
    let target = job.initial_value();
    let mut next = vec![0.0f32; grid.len()];
    // The scratch grids between sub-steps: one for two groups, two for more.
    let scratch = split.len().saturating_sub(1).min(2);
    let grids =
        3 + scratch + usize::from(state.window_value.is_some()) + state.slices.len() + settings.save_times.len();
    let info = RunInfo {
        horizon: settings.horizon,
        dt,
        nodes: grid.len(),
        memory_bytes: grids * 4 * grid.len()
            + usize::try_from(semi_lagrangian::feet_bytes::<S, N, M, K>(model, grid, roles, &masks, split))
                .unwrap_or(usize::MAX),
        threads,
        tabulated: false,
        simd: Simd::Baseline,
    };
    // A step that lands on a stored time or the horizon is shorter than `dt`, and its feet
    // differ: they are rebuilt for it (and back after it), the old ones dropped first so the
    // feet are held once, as `memory_bytes` says.
    let mut stepper = Some((dt, sl));
    let mut step = |value: &mut Vec<f32>, _ttr: Option<&mut [f32]>, h: f64, _tau: f64| -> f32 {
        // A landing step within 1e-9 of `dt` keeps the feet (they move by that fraction).
        if stepper.as_ref().is_none_or(|(hs, _)| (hs - h).abs() > 1e-9 * hs) {
            stepper = None;
            stepper =
                Some((h, semi_lagrangian::Steps::new::<S, N, M, K>(model, grid, roles, &masks, split, h, substeps)));
        }
        let (_, sl) = stepper.as_mut().expect("set just above");
        let c = sl.step(value, &mut next, &target);
        std::mem::swap(value, &mut next);
        c
    };
    drive(job, state, control, info, &mut step)
}
