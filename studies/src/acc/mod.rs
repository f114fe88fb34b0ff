//! Safe adaptive cruise control on real leaders (Magdici & Althoff): NGSIM US-101 vehicles
//! drive their recorded (smoothed) trajectories; a host follows each with the MPC under the
//! runtime's emergency switch, or with a PI controller on a constant-time-headway spacing, or
//! with IDM (both without a switch, for comparison); optionally a platoon of followers.
//!
//! **Motion.** Each 0.1 s step the leader holds one acceleration (its smoothed sample, or an
//! injected full brake), never reversing. The host moves exactly as the switch's check assumes:
//! holding the commanded jerk (acceleration within `[-10, 10]`, no reversing;
//! `runtime::acc::switch::hold_jerk`), or along the emergency trajectory from its engagement
//! (`SafeDistance::host_motion`). PI and IDM command an acceleration, reached through a jerk of
//! at most [`ACTUATOR_JERK`]. A host that ends a step at rest has zero acceleration (a brake
//! held at standstill does not decelerate); the jerk statistics count that release.
//!
//! **Collisions between samples.** The gap is evaluated at [`SUBSTEPS`] instants of every step
//! (1 ms). Both speeds are continuous and the relative acceleration is at most 20 m/s² in
//! magnitude, so where the gap's minimum falls between two instants its slope is zero there
//! and the sampled minimum exceeds the true one by at most `20 · (0.5 ms)² / 2` = 2.5e-6 m;
//! a run collides when the sampled gap falls below that.

pub mod mpc;
pub mod ngsim;

use crate::pursuit_evasion::StudyError;
use ngsim::Leader;
use reachtab_precompute::rng::SplitMix64;
use reachtab_runtime::acc::switch::{
    Command, Observation, Rule, SafeDistanceSource, StepLimits, Switch, check_step, check_step_paper, hold_jerk,
    hold_jerk_path,
};
use std::collections::VecDeque;
use std::time::Instant;

/// Instants per step at which the gap is evaluated.
pub const SUBSTEPS: usize = 100;
/// The largest jerk (m/s³) with which the host reaches a PI or IDM acceleration command.
pub const ACTUATOR_JERK: f64 = 50.0;
/// How far below the sampled gap the true one can lie (m; module docs).
pub const GAP_RESOLUTION: f64 = 2.5e-6;
/// Step (s).
pub const DT: f64 = ngsim::DT;

/// The host's controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Controller {
    /// The MPC on jerk under the emergency switch.
    Mpc,
    /// PI on a constant-time-headway spacing (no switch).
    Pi,
    /// The intelligent driver model (no switch).
    Idm,
}

impl Controller {
    /// `mpc`, `pi` or `idm`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Mpc => "mpc",
            Self::Pi => "pi",
            Self::Idm => "idm",
        }
    }
}

/// PI on a constant time headway: `a = kp e + kv Δv + ki ∫e`, `e = gap - (d0 + h v_host)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PiGains {
    /// Standstill spacing (m).
    pub d0: f64,
    /// Time headway (s).
    pub headway: f64,
    /// Gain on the spacing error (1/s²).
    pub kp: f64,
    /// Gain on the speed difference (1/s).
    pub kv: f64,
    /// Integral gain (1/s³).
    pub ki: f64,
}

impl Default for PiGains {
    fn default() -> Self {
        Self { d0: 2.0, headway: 1.5, kp: 0.2, kv: 0.8, ki: 0.01 }
    }
}

/// IDM (Treiber, Hennecke & Helbing): `a = a_max (1 - (v/v0)^4 - (s*/gap)²)`, `s* = s0 + v T +
/// v (v - v_lead) / (2 sqrt(a_max b))`; the result clamped to the host's `[-10, a_max]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IdmParams {
    /// Desired speed (m/s).
    pub v0: f64,
    /// Time headway (s).
    pub headway: f64,
    /// Jam distance (m).
    pub s0: f64,
    /// Maximum acceleration (m/s²).
    pub a_max: f64,
    /// Comfortable deceleration (m/s²).
    pub b: f64,
}

impl Default for IdmParams {
    fn default() -> Self {
        Self { v0: 33.0, headway: 1.5, s0: 2.0, a_max: 1.0, b: 1.5 }
    }
}

/// One study's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AccConfig {
    /// The host's controller.
    pub controller: Controller,
    /// Sudden full brakes to standstill added per leader.
    pub brakes: usize,
    /// Followers behind the leader (1: one host).
    pub followers: usize,
    /// Seed.
    pub seed: u64,
    /// The MPC.
    pub mpc: mpc::MpcSettings,
    /// The PI baseline.
    pub pi: PiGains,
    /// The IDM baseline.
    pub idm: IdmParams,
    /// The string-stability window H (samples).
    pub string_window: usize,
    /// The switch's check (and the one that counts violations).
    pub rule: Rule,
}

impl Default for AccConfig {
    fn default() -> Self {
        Self {
            controller: Controller::Mpc,
            brakes: 0,
            followers: 1,
            seed: 1,
            mpc: mpc::MpcSettings::default(),
            pi: PiGains::default(),
            idm: IdmParams::default(),
            string_window: 10,
            rule: Rule::Exact,
        }
    }
}

/// Running sums of one quantity.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Moments {
    /// Samples.
    pub n: u64,
    /// Sum.
    pub sum: f64,
    /// Sum of squares.
    pub sum_sq: f64,
}

impl Moments {
    fn push(&mut self, v: f64) {
        self.n += 1;
        self.sum += v;
        self.sum_sq += v * v;
    }
    /// Adds another's samples.
    pub fn merge(&mut self, o: &Moments) {
        self.n += o.n;
        self.sum += o.sum;
        self.sum_sq += o.sum_sq;
    }
    /// Mean (0 without samples).
    pub fn mean(&self) -> f64 {
        if self.n == 0 { 0.0 } else { self.sum / self.n as f64 }
    }
    /// Standard deviation (population).
    pub fn std(&self) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let m = self.mean();
        (self.sum_sq / self.n as f64 - m * m).max(0.0).sqrt()
    }
}

/// One follower's figures over one run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FollowerStats {
    /// Ticks.
    pub ticks: u64,
    /// Whether it collided (the run stops there).
    pub collided: bool,
    /// Smallest gap (m) at any instant.
    pub min_gap: f64,
    /// Ticks with the nominal input applied although the check failed.
    pub violations: u64,
    /// Ticks in emergency.
    pub emergency_ticks: u64,
    /// Host jerk per tick (m/s³).
    pub jerk: Moments,
    /// `gap - d_safe` (m) per tick.
    pub ds: Moments,
    /// Gap (m) per tick.
    pub gap: Moments,
    /// Largest `|gap - d_safe|` (m).
    pub max_abs_ds: f64,
}

/// One leader's run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunStats {
    /// The leader's `Vehicle_ID`.
    pub leader: u32,
    /// Seconds simulated.
    pub duration_s: f64,
    /// Leader samples whose acceleration is outside `[lead_min_accel, 10]`.
    pub lead_accel_out_of_bounds: u64,
    /// Leader samples.
    pub lead_samples: u64,
    /// Per follower, nearest the leader first.
    pub followers: Vec<FollowerStats>,
    /// Nanoseconds of each switch check.
    pub check_ns: Vec<u32>,
    /// Nanoseconds of each MPC solve.
    pub mpc_ns: Vec<u32>,
}

/// What a run's first follower did at each tick (for a figure).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    /// Time (s).
    pub t: Vec<f64>,
    /// Leader speed (m/s).
    pub v_lead: Vec<f64>,
    /// Host speed (m/s).
    pub v_host: Vec<f64>,
    /// Gap (m).
    pub gap: Vec<f64>,
    /// `d_safe` (m).
    pub d_safe: Vec<f64>,
    /// Host acceleration (m/s²).
    pub a_host: Vec<f64>,
    /// Host jerk over the step (m/s³).
    pub jerk: Vec<f64>,
    /// Whether the emergency ran over the step.
    pub emergency: Vec<bool>,
}

/// A vehicle's state at a tick and its positions at the step's instants.
#[derive(Clone, Debug)]
struct Vehicle {
    s: f64,
    v: f64,
    a: f64,
    path: [f64; SUBSTEPS + 1],
}

/// The leader's modes, for injected brakes.
#[derive(Clone, Copy, Debug, PartialEq)]
enum LeadMode {
    Follow,
    Brake,
    Hold(f64),
    Recover,
}

/// Moves a vehicle holding acceleration `a` for the step, never reversing: its positions at the
/// step's instants and its end speed.
fn hold_accel(s0: f64, v0: f64, a: f64, path: &mut [f64; SUBSTEPS + 1]) -> f64 {
    let t_stop = if a < 0.0 { v0 / -a } else { f64::INFINITY };
    for (k, p) in path.iter_mut().enumerate() {
        let t = (DT * k as f64 / SUBSTEPS as f64).min(t_stop);
        *p = s0 + v0 * t + 0.5 * a * t * t;
    }
    if DT >= t_stop { 0.0 } else { v0 + a * DT }
}

/// One leader's closed-loop run. `trace` receives the first follower's ticks.
pub fn run<S: SafeDistanceSource + ?Sized>(
    src: &S,
    leader: &Leader,
    cfg: &AccConfig,
    index: u64,
    mut trace: Option<&mut Trace>,
) -> Result<RunStats, StudyError> {
    let sd = *src.model();
    let b_l = -sd.params().lead_min_accel;
    let lim = StepLimits { a_min: cfg.mpc.accel[0], a_max: cfg.mpc.accel[1], dt: DT };
    let mpc = mpc::Mpc::new(cfg.mpc)?;
    let mut rng = SplitMix64::for_stream(cfg.seed, index);
    let ticks = leader.a.len().saturating_sub(1);
    let mut stats = RunStats { leader: leader.id, ..RunStats::default() };
    stats.lead_samples = leader.a.len() as u64;
    stats.lead_accel_out_of_bounds = leader.a.iter().filter(|&&a| a < -b_l || a > 10.0).count() as u64;
    // Injected brakes: distinct ticks, at least 2 s in and 5 s before the end.
    let mut brake_at: Vec<usize> = Vec::new();
    if ticks > 80 {
        for _ in 0..cfg.brakes {
            brake_at.push(20 + (rng.next_f64() * (ticks - 70) as f64) as usize);
        }
    }
    let mut lead = Vehicle { s: leader.s[0], v: leader.v[0], a: 0.0, path: [0.0; SUBSTEPS + 1] };
    let mut mode = LeadMode::Follow;
    // Followers: each behind the previous, random speed offset, acceleration and gap beyond
    // d_safe (so the switch's premise holds at the start).
    let mut cars: Vec<Vehicle> = Vec::new();
    let mut switches: Vec<Switch> = Vec::new();
    let mut engaged = vec![(0.0f64, 0.0f64); cfg.followers];
    let mut integral = vec![0.0f64; cfg.followers];
    let mut history: Vec<VecDeque<f64>> = vec![VecDeque::new(); cfg.followers];
    let mut ahead = (lead.s, lead.v);
    for _ in 0..cfg.followers {
        let v = (ahead.1 + 6.0 * rng.next_f64() - 3.0).clamp(0.0, 58.0);
        let a = 2.0 * rng.next_f64() - 1.0;
        let d = src.d_safe_upper(v, ahead.1).map_err(|e| StudyError::Settings(format!("start: {e}")))?;
        let s = ahead.0 - d - 0.5 - 9.5 * rng.next_f64();
        cars.push(Vehicle { s, v, a, path: [0.0; SUBSTEPS + 1] });
        switches.push(Switch::with_rule(lim, cfg.rule).map_err(|e| StudyError::Settings(e.to_string()))?);
        ahead = (s, v);
    }
    stats.followers = vec![FollowerStats { min_gap: f64::INFINITY, ..FollowerStats::default() }; cfg.followers];
    'ticks: for k in 0..ticks {
        // The leader's acceleration this step.
        if brake_at.contains(&k) {
            mode = LeadMode::Brake;
        }
        let recorded = leader.a[k];
        let a_lead = match mode {
            LeadMode::Follow => recorded,
            LeadMode::Brake if lead.v <= 0.0 => {
                mode = LeadMode::Hold(1.0);
                0.0
            }
            LeadMode::Brake => -b_l,
            LeadMode::Hold(t) => {
                mode = if t <= DT { LeadMode::Recover } else { LeadMode::Hold(t - DT) };
                0.0
            }
            LeadMode::Recover if lead.v >= leader.v[k] => {
                mode = LeadMode::Follow;
                recorded
            }
            LeadMode::Recover => 2.0,
        };
        let mut path = [0.0; SUBSTEPS + 1];
        let v_end = hold_accel(lead.s, lead.v, a_lead, &mut path);
        lead.path = path;
        let mut pred_a = a_lead;
        let mut pred = lead.clone();
        for f in 0..cfg.followers {
            let st = &mut stats.followers[f];
            if st.collided {
                break 'ticks;
            }
            let car = &cars[f];
            let gap = pred.s - car.s;
            let obs = Observation { gap, v_host: car.v, a_host: car.a, v_lead: pred.v };
            let d_now = src.d_safe_upper(car.v, pred.v).unwrap_or(f64::INFINITY);
            let hist = &mut history[f];
            hist.push_back(pred_a);
            while hist.len() > cfg.string_window + 1 {
                hist.pop_front();
            }
            let a_str = hist.iter().fold(0.0f64, |m, a| m.max(a.abs()));
            let (cmd, emergency) = match cfg.controller {
                Controller::Mpc => {
                    let ds = if d_now.is_finite() { gap - d_now } else { -cfg.mpc.ds_max };
                    let t0 = Instant::now();
                    let u = mpc.control([ds, pred.v - car.v, car.a], pred.v, a_str)?;
                    stats.mpc_ns.push(t0.elapsed().as_nanos().min(u32::MAX as u128) as u32);
                    let t0 = Instant::now();
                    let (cmd, _) = switches[f].decide(src, &obs, u);
                    stats.check_ns.push(t0.elapsed().as_nanos().min(u32::MAX as u128) as u32);
                    (cmd, matches!(cmd, Command::Emergency { .. }))
                }
                Controller::Pi | Controller::Idm => {
                    let a_cmd = if cfg.controller == Controller::Pi {
                        let p = &cfg.pi;
                        let e = gap - (p.d0 + p.headway * car.v);
                        integral[f] = (integral[f] + e * DT).clamp(-50.0, 50.0);
                        p.kp * e + p.kv * (pred.v - car.v) + p.ki * integral[f]
                    } else {
                        let p = &cfg.idm;
                        let s_star = p.s0
                            + (car.v * p.headway + car.v * (car.v - pred.v) / (2.0 * (p.a_max * p.b).sqrt())).max(0.0);
                        p.a_max * (1.0 - (car.v / p.v0).powi(4) - (s_star / gap.max(0.01)).powi(2))
                    };
                    let a_cmd = a_cmd.clamp(lim.a_min, lim.a_max);
                    let j = ((a_cmd - car.a) / DT).clamp(-ACTUATOR_JERK, ACTUATOR_JERK);
                    let t0 = Instant::now();
                    let c = match cfg.rule {
                        Rule::Exact => check_step(src, &obs, j, &lim),
                        Rule::Paper => check_step_paper(src, &obs, j, &lim),
                    };
                    let pass = matches!(c, Ok(c) if c.pass);
                    stats.check_ns.push(t0.elapsed().as_nanos().min(u32::MAX as u128) as u32);
                    st.violations += u64::from(!pass);
                    (Command::Nominal(j), false)
                }
            };
            // Move the follower over the step.
            let car = &mut cars[f];
            let (a0, v0, s0) = (car.a, car.v, car.s);
            match cmd {
                Command::Nominal(j) => {
                    let (ds, v, a) = hold_jerk(v0, a0, j, &lim).ok_or_else(|| {
                        StudyError::Settings(format!("host motion not computable from v {v0}, a {a0}, jerk {j}"))
                    })?;
                    hold_jerk_path(v0, a0, j, &lim, &mut car.path)
                        .ok_or_else(|| StudyError::Settings("host motion not computable".into()))?;
                    for p in car.path.iter_mut() {
                        *p += s0;
                    }
                    (car.s, car.v, car.a) = (s0 + ds, v, a);
                }
                Command::Emergency { since } => {
                    if since == 0.0 {
                        engaged[f] = (s0, v0);
                    }
                    let (se, ve) = engaged[f];
                    for (i, p) in car.path.iter_mut().enumerate() {
                        *p = se + sd.host_motion(ve, since + DT * i as f64 / SUBSTEPS as f64).s;
                    }
                    let m = sd.host_motion(ve, since + DT);
                    (car.s, car.v, car.a) = (se + m.s, m.v, m.a);
                }
            }
            // A vehicle at rest does not decelerate: a brake held at standstill is released,
            // so the next nominal step starts from zero acceleration.
            if car.v <= 0.0 && car.a < 0.0 {
                car.a = 0.0;
            }
            let jerk = (car.a - a0) / DT;
            let step_min = (0..=SUBSTEPS).map(|i| pred.path[i] - car.path[i]).fold(f64::INFINITY, f64::min);
            st.ticks += 1;
            st.min_gap = st.min_gap.min(step_min);
            st.emergency_ticks += u64::from(emergency);
            st.jerk.push(jerk);
            st.gap.push(gap);
            if d_now.is_finite() {
                st.ds.push(gap - d_now);
                st.max_abs_ds = st.max_abs_ds.max((gap - d_now).abs());
            }
            if f == 0
                && let Some(tr) = trace.as_deref_mut()
            {
                tr.t.push(k as f64 * DT);
                tr.v_lead.push(pred.v);
                tr.v_host.push(v0);
                tr.gap.push(gap);
                tr.d_safe.push(d_now);
                tr.a_host.push(a0);
                tr.jerk.push(jerk);
                tr.emergency.push(emergency);
            }
            if step_min < GAP_RESOLUTION {
                st.collided = true;
            }
            // The next follower sees this one as it was at the tick's start.
            pred_a = a0;
            pred = Vehicle { s: s0, v: v0, a: a0, path: car.path };
        }
        (lead.s, lead.v, lead.a) = (lead.path[SUBSTEPS], v_end, a_lead);
        stats.duration_s = (k + 1) as f64 * DT;
    }
    Ok(stats)
}
