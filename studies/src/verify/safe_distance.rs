//! Falsifying a safe-distance table: a host that starts its emergency profile at a gap the
//! table gives (read as the controller reads it, [`SafeDistanceTable::upper`], at speeds off
//! the nodes) must keep at least the table's margin to a leader that brakes no harder than
//! the table's bound, whatever it does.
//!
//! The host's profile is the parameters' (`SafeDistance::profile_accel`: reaction at
//! `host_max_accel`, then full or mixed braking, rest); the gap it starts at is the table's. Run `i` plays leader `i mod
//! 3`: full braking from the start (the derivation's worst case), accelerations uniform in
//! `[lead_min_accel, 0]` held for random times, or bang-bang between coasting and full
//! braking. Both move with constant acceleration within each step of `h`, stops landed
//! exactly, and the gap's minimum within each step is taken exactly (it is quadratic there).

use super::Adversary;
use rayon::prelude::*;
use reachtab_precompute::rng::SplitMix64;
use reachtab_runtime::acc::SafeDistanceTable;
use serde::Serialize;

/// Settings.
#[derive(Clone, Copy, Debug)]
pub struct Config {
    /// Runs.
    pub runs: usize,
    /// Seed; run `i` draws from stream `i`.
    pub seed: u64,
    /// Step (s).
    pub h: f64,
}

impl Default for Config {
    fn default() -> Self {
        Self { runs: 10_000, seed: 1, h: 1e-3 }
    }
}

/// One run.
#[derive(Clone, Debug, Serialize)]
pub struct Run {
    /// Index.
    pub run: usize,
    /// The leader's behaviour.
    pub adversary: Adversary,
    /// Host and leader speeds at the start (m/s).
    pub v_host: f64,
    /// The leader's.
    pub v_lead: f64,
    /// The table's gap at those speeds (m).
    pub gap: f64,
    /// Smallest gap less the table's margin (m; negative: a violation).
    pub clearance: f64,
    /// When (s).
    pub at: f64,
}

/// The result.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// Runs.
    pub runs: usize,
    /// Seed.
    pub seed: u64,
    /// Step (s).
    pub h: f64,
    /// The margin the table promises (m).
    pub margin: f64,
    /// Runs whose gap went below the margin.
    pub violations: usize,
    /// The smallest clearance over the runs (m).
    pub min_clearance: f64,
    /// That run.
    pub worst: Run,
    /// Per leader behaviour: runs, violations, smallest clearance.
    pub by_adversary: Vec<super::ByAdversary>,
}

/// Constant acceleration `a` for `h` from `(s, v)`, stopping at rest (never backwards); also
/// the time within the step it came to rest, if it did.
fn advance(s: f64, v: f64, a: f64, h: f64) -> (f64, f64, Option<f64>) {
    if v <= 0.0 && a <= 0.0 {
        return (s, 0.0, Some(0.0));
    }
    if v + a * h < 0.0 {
        let t = -v / a;
        (s + v * t + 0.5 * a * t * t, 0.0, Some(t))
    } else {
        (s + v * h + 0.5 * a * h * h, v + a * h, None)
    }
}

/// Verifies a safe-distance table.
pub fn verify(table: &SafeDistanceTable<'_>, cfg: &Config) -> Result<Report, super::VerifyError> {
    use super::VerifyError::Setting;
    if cfg.runs == 0 {
        return Err(Setting("--runs: at least 1".into()));
    }
    if !(cfg.h.is_finite() && (1e-5..=0.1).contains(&cfg.h)) {
        return Err(Setting(format!("--dt {}: the step must lie in [1e-5, 0.1] s", cfg.h)));
    }
    let sd = table.model();
    let p = *sd.params();
    let (b_l, b_h) = (-p.lead_min_accel, -p.host_min_accel);
    // The profile's definition (reaction, then full or mixed braking); the gaps under test
    // come from the table, not from the closed form's distances.
    let host_accel = |t: f64| sd.profile_accel(t);
    let (ha, la) = (table.host_axis(), table.lead_axis());
    let (h_lo, h_hi) = (ha.lo, ha.node(ha.n - 1));
    let (l_lo, l_hi) = (la.lo, la.node(la.n - 1));
    let h = cfg.h;
    let runs: Vec<Result<Run, super::VerifyError>> = (0..cfg.runs)
        .into_par_iter()
        .map(|i| {
            let mut rng = SplitMix64::for_stream(cfg.seed, i as u64);
            let adversary = Adversary::ALL[i % 3];
            let v_host = h_lo + (h_hi - h_lo) * rng.next_f64();
            let v_lead = l_lo + (l_hi - l_lo) * rng.next_f64();
            let gap = f64::from(
                table
                    .upper(v_host, v_lead)
                    .map_err(|e| Setting(format!("the table refused ({v_host}, {v_lead}) m/s: {e:?}")))?,
            );
            let (mut sh, mut vh, mut sl, mut vl, mut t) = (0.0f64, v_host, 0.0f64, v_lead, 0.0f64);
            let (mut lead_a, mut hold) = (-b_l, 0.0f64);
            let (mut clearance, mut at) = (gap - p.margin, 0.0);
            let limit = p.reaction_time + (v_host + p.host_max_accel * p.reaction_time) / b_h + 100.0;
            while (vh > 0.0 || t < p.reaction_time) && t < limit {
                if adversary != Adversary::Optimal && hold <= 0.0 {
                    lead_a = match adversary {
                        Adversary::Random => -b_l * rng.next_f64(),
                        _ => {
                            if rng.next_u64() & 1 == 0 {
                                0.0
                            } else {
                                -b_l
                            }
                        }
                    };
                    hold = h + 2.0 * rng.next_f64();
                }
                hold -= h;
                // The host's acceleration at the step's midpoint (exact for the full profile;
                // the mixed profile's exponential varies by at most ln(c)(1 + b_H) h per step).
                let ah = host_accel(t + 0.5 * h);
                let (nsh, nvh, _) = advance(sh, vh, ah, h);
                let (nsl, nvl, _) = advance(sl, vl, lead_a, h);
                // Within the step the gap's rate is (v_l - v_h), linear while neither stops;
                // its minimum is at an end or where the rates cross.
                let rel_v = vl - vh;
                let rel_a = (if vl > 0.0 || lead_a > 0.0 { lead_a } else { 0.0 })
                    - (if vh > 0.0 || ah > 0.0 { ah } else { 0.0 });
                let mut candidates = [(h, gap + nsl - nsh), (0.0, gap + sl - sh)];
                if rel_a != 0.0 {
                    let tau = -rel_v / rel_a;
                    if tau > 0.0 && tau < h {
                        let (s1, _, _) = advance(sh, vh, ah, tau);
                        let (s2, _, _) = advance(sl, vl, lead_a, tau);
                        candidates[1] = (tau, gap + s2 - s1);
                    }
                }
                for (dt, g) in candidates {
                    if g - p.margin < clearance {
                        (clearance, at) = (g - p.margin, t + dt);
                    }
                }
                (sh, vh, sl, vl) = (nsh, nvh, nsl, nvl);
                t += h;
            }
            Ok(Run { run: i, adversary, v_host, v_lead, gap, clearance, at })
        })
        .collect();
    let runs: Vec<Run> = runs.into_iter().collect::<Result<_, _>>()?;
    let violated = |r: &Run| r.clearance < -1e-6;
    let worst = runs.iter().min_by(|a, b| a.clearance.total_cmp(&b.clearance)).cloned().expect("runs >= 1");
    let by_adversary = Adversary::ALL
        .iter()
        .map(|&a| {
            let of: Vec<&Run> = runs.iter().filter(|r| r.adversary == a).collect();
            super::ByAdversary {
                adversary: a,
                runs: of.len(),
                violations: of.iter().filter(|r| violated(r)).count(),
                min_margin: of.iter().map(|r| r.clearance).fold(f64::INFINITY, f64::min),
            }
        })
        .collect();
    Ok(Report {
        runs: runs.len(),
        seed: cfg.seed,
        h,
        margin: p.margin,
        violations: runs.iter().filter(|r| violated(r)).count(),
        min_clearance: worst.clearance,
        worst,
        by_adversary,
    })
}
