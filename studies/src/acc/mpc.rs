//! The nominal controller of the safe ACC: the paper's MPC on jerk (its eq. (2)–(4) and Table
//! 2), a quadratic program solved by clarabel.
//!
//! State `x = (Δs, Δv, a_host)` with `Δs = gap - d_safe`, `Δv = v_lead - v_host`; input the
//! host's jerk `u`. The prediction assumes the leader at constant speed (as the paper) and
//! `d_safe` constant over the horizon, so `Δs' = Δv`, `Δv' = -a_host`, `a_host' = u`; held
//! over each step `dt` exactly:
//!
//! ```text
//! Δs+ = Δs + dt Δv - dt²/2 a - dt³/6 u,   Δv+ = Δv - dt a - dt²/2 u,   a+ = a + dt u
//! ```
//!
//! Cost `Σ_{i=1..N} x_iᵀ Q x_i` (the last with weight `terminal`) `+ Σ_i R u_i²`. Hard
//! constraints: `u` in `[j_min, j_max]`, `a_host` in `[a_min, a_max]` at every predicted step
//! (always feasible: a zero jerk keeps a feasible acceleration). Soft (slack with a heavy
//! penalty, so the program is always feasible): `Δs` in `[0, Δs_max]`, the host's speed in
//! `[v_min, v_max]`, and the paper's string-stability bound `a_host <= max |a_lead|` over the
//! last `H` samples (Kianfar et al.). The program is condensed (states eliminated): `N`
//! jerks and `4 N` slacks.

use crate::pursuit_evasion::StudyError;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// The MPC's settings (defaults: the paper's Table 2 and weights chosen here).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MpcSettings {
    /// Horizon N (steps).
    pub horizon: usize,
    /// Step (s).
    pub dt: f64,
    /// Weights on `(Δs, Δv, a_host)`.
    pub q: [f64; 3],
    /// Weight on the jerk.
    pub r: f64,
    /// Factor on the last step's state weight.
    pub terminal: f64,
    /// Jerk bounds (m/s³).
    pub jerk: [f64; 2],
    /// Acceleration bounds (m/s²).
    pub accel: [f64; 2],
    /// Speed bounds (m/s).
    pub speed: [f64; 2],
    /// Upper bound of `Δs` (m).
    pub ds_max: f64,
    /// Slack penalty (quadratic; the linear one is a tenth of it).
    pub slack: f64,
}

impl Default for MpcSettings {
    fn default() -> Self {
        Self {
            horizon: 3,
            dt: 0.1,
            q: [1.0, 4.0, 1.0],
            r: 1.0,
            terminal: 10.0,
            jerk: [-2.0, 2.0],
            accel: [-10.0, 10.0],
            speed: [0.0, 60.0],
            ds_max: 10.0,
            slack: 1e4,
        }
    }
}

/// The MPC.
#[derive(Clone, Copy, Debug)]
pub struct Mpc {
    s: MpcSettings,
}

impl Mpc {
    /// An MPC with checked settings.
    pub fn new(s: MpcSettings) -> Result<Self, StudyError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let ok = (1..=20).contains(&s.horizon)
            && pos(s.dt)
            && s.q.iter().all(|w| w.is_finite() && *w >= 0.0)
            && pos(s.r)
            && pos(s.terminal)
            && s.jerk[0] < 0.0
            && s.jerk[1] > 0.0
            && s.accel[0] < 0.0
            && s.accel[1] > 0.0
            && s.speed[0] < s.speed[1]
            && pos(s.ds_max)
            && pos(s.slack);
        if !ok {
            return Err(StudyError::Settings(format!("MPC settings out of range: {s:?}")));
        }
        Ok(Self { s })
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.s
    }

    /// The first jerk of the optimal plan from `x = (Δs, Δv, a_host)`, the leader's speed and
    /// the string-stability bound `a_str` (>= 0) on the host's acceleration.
    #[allow(clippy::needless_range_loop)] // the QP assembly reads clearer with indices
    pub fn control(&self, x: [f64; 3], v_lead: f64, a_str: f64) -> Result<f64, StudyError> {
        let s = &self.s;
        let (n, dt) = (s.horizon, s.dt);
        if !(x.iter().all(|v| v.is_finite()) && v_lead.is_finite() && a_str.is_finite()) {
            return Err(StudyError::Settings(format!("MPC state not finite: {x:?}, {v_lead}, {a_str}")));
        }
        let a = [[1.0, dt, -0.5 * dt * dt], [0.0, 1.0, -dt], [0.0, 0.0, 1.0]];
        let b = [-dt * dt * dt / 6.0, -0.5 * dt * dt, dt];
        // Free response F_i and input responses G[i][k] (effect of u_k on x_{i+1}).
        let (free, g) = crate::condensed::responses(&a, b, [0.0; 3], x, n);
        let nz = 5 * n; // jerks, then slacks: Δs low, Δs high, speed, string
        let slack = |group: usize, i: usize| n + group * n + i;
        // Cost ½ zᵀ P z + cᵀ z.
        let mut p = vec![vec![0.0; nz]; nz];
        let mut c = vec![0.0; nz];
        for i in 0..n {
            let w = if i + 1 == n { s.terminal } else { 1.0 };
            for d in 0..3 {
                let q = 2.0 * w * s.q[d];
                for k in 0..n {
                    c[k] += q * g[i][k][d] * free[i][d];
                    for l in 0..n {
                        p[k][l] += q * g[i][k][d] * g[i][l][d];
                    }
                }
            }
            p[i][i] += 2.0 * s.r;
            for group in 0..4 {
                let j = slack(group, i);
                p[j][j] += 2.0 * s.slack;
                c[j] += 0.1 * s.slack;
            }
        }
        // Constraints G z <= h, one row at a time.
        let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
        let lin =
            |i: usize, d: usize, sign: f64| -> Vec<(usize, f64)> { (0..=i).map(|k| (k, sign * g[i][k][d])).collect() };
        for i in 0..n {
            rows.push((vec![(i, 1.0)], s.jerk[1]));
            rows.push((vec![(i, -1.0)], -s.jerk[0]));
            rows.push((lin(i, 2, 1.0), s.accel[1] - free[i][2]));
            rows.push((lin(i, 2, -1.0), free[i][2] - s.accel[0]));
            // Δs_i >= -σ and Δs_i <= ds_max + σ'.
            let mut r = lin(i, 0, -1.0);
            r.push((slack(0, i), -1.0));
            rows.push((r, free[i][0]));
            let mut r = lin(i, 0, 1.0);
            r.push((slack(1, i), -1.0));
            rows.push((r, s.ds_max - free[i][0]));
            // v_host = v_lead - Δv in [v_min, v_max].
            let mut r = lin(i, 1, 1.0);
            r.push((slack(2, i), -1.0));
            rows.push((r, v_lead - s.speed[0] - free[i][1]));
            let mut r = lin(i, 1, -1.0);
            r.push((slack(2, i), -1.0));
            rows.push((r, s.speed[1] - v_lead + free[i][1]));
            // a_host <= a_str + σ'''.
            let mut r = lin(i, 2, 1.0);
            r.push((slack(3, i), -1.0));
            rows.push((r, a_str - free[i][2]));
        }
        for j in n..nz {
            rows.push((vec![(j, -1.0)], 0.0));
        }
        // To CSC: P's upper triangle; G by columns.
        let (mut colptr, mut ri, mut vals) = (vec![0], Vec::new(), Vec::new());
        for j in 0..nz {
            for i in 0..=j {
                if p[i][j] != 0.0 {
                    ri.push(i);
                    vals.push(p[i][j]);
                }
            }
            colptr.push(ri.len());
        }
        let pm = CscMatrix::new(nz, nz, colptr, ri, vals);
        let m = rows.len();
        let (mut colptr, mut ri, mut vals) = (vec![0], Vec::new(), Vec::new());
        for j in 0..nz {
            for (r, (entries, _)) in rows.iter().enumerate() {
                if let Some(&(_, v)) = entries.iter().find(|(k, _)| *k == j)
                    && v != 0.0
                {
                    ri.push(r);
                    vals.push(v);
                }
            }
            colptr.push(ri.len());
        }
        let am = CscMatrix::new(m, nz, colptr, ri, vals);
        let h: Vec<f64> = rows.iter().map(|(_, h)| *h).collect();
        let cones = [SupportedConeT::NonnegativeConeT(m)];
        let settings =
            DefaultSettingsBuilder::default().verbose(false).build().map_err(|e| StudyError::Mpc(e.to_string()))?;
        let mut solver =
            DefaultSolver::new(&pm, &c, &am, &h, &cones, settings).map_err(|e| StudyError::Mpc(e.to_string()))?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(solver.solution.x[0].clamp(s.jerk[0], s.jerk[1])),
            other => Err(StudyError::Mpc(format!("{other:?}"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mpc_closes_a_gap_and_opens_one_within_its_bounds() {
        let mpc = Mpc::new(MpcSettings::default()).unwrap();
        // Far behind (Δs = 8 m), same speed: speed up (positive jerk, at most 2).
        let u = mpc.control([8.0, 0.0, 0.0], 20.0, 3.0).unwrap();
        assert!(u > 0.0 && u <= 2.0, "{u}");
        // Too close (Δs < 0) and closing: brake.
        let u = mpc.control([-1.0, -2.0, 0.0], 20.0, 3.0).unwrap();
        assert!((-2.0..0.0).contains(&u), "{u}");
        // At the reference (on the soft bound Δs >= 0): nothing to do, to the interior-point
        // solver's tolerance.
        let u = mpc.control([0.0, 0.0, 0.0], 20.0, 3.0).unwrap();
        assert!(u.abs() < 1e-3, "{u}");
        // The string-stability bound: a host accelerating above it brakes harder than without.
        let free = mpc.control([8.0, 0.0, 1.0], 20.0, 10.0).unwrap();
        let bound = mpc.control([8.0, 0.0, 1.0], 20.0, 0.5).unwrap();
        assert!(bound < free, "{bound} {free}");
        assert!(mpc.control([f64::NAN, 0.0, 0.0], 20.0, 3.0).is_err());
    }

    /// The condensed prediction is the step map applied N times (checked by comparing the
    /// QP's first move against a brute-force search over jerk sequences on a grid).
    #[test]
    fn the_first_move_matches_a_brute_force_search() {
        let s = MpcSettings { horizon: 2, ..MpcSettings::default() };
        let mpc = Mpc::new(s).unwrap();
        let x0 = [3.0, -1.0, 0.5];
        let cost = |u: [f64; 2]| {
            let mut x = x0;
            let mut j = 0.0;
            for (i, &ui) in u.iter().enumerate() {
                let dt = s.dt;
                x = [
                    x[0] + dt * x[1] - 0.5 * dt * dt * x[2] - dt * dt * dt / 6.0 * ui,
                    x[1] - dt * x[2] - 0.5 * dt * dt * ui,
                    x[2] + dt * ui,
                ];
                let w = if i == 1 { s.terminal } else { 1.0 };
                j += w * (s.q[0] * x[0] * x[0] + s.q[1] * x[1] * x[1] + s.q[2] * x[2] * x[2]) + s.r * ui * ui;
            }
            j
        };
        let mut best = (f64::INFINITY, 0.0);
        for a in 0..=400 {
            for b in 0..=400 {
                let u = [-2.0 + 0.01 * a as f64, -2.0 + 0.01 * b as f64];
                let c = cost(u);
                if c < best.0 {
                    best = (c, u[0]);
                }
            }
        }
        let u = mpc.control(x0, 20.0, 10.0).unwrap();
        assert!((u - best.1).abs() < 0.011, "QP {u}, search {}", best.1);
    }
}
