//! Cross-check of the full-braking safe distance (`runtime::acc`, closed form) against the
//! project's grid HJ solver: the host (control) keeps the gap above the margin against a
//! leader (disturbance) that may brake or accelerate, in continuous time, as a 3D backward
//! reachable tube over (gap, v_host, v_lead). The smallest gap outside the tube at each
//! speed pair is the safe distance; the closed form must give it within one gap cell.
//!
//! The standstills: each braking input is scaled by `min(1, v / ε)`, so a speed decays to rest
//! instead of crossing zero off the grid. That lengthens each vehicle's stop by `ε² / (2 b)`
//! (below 1.6 cm here, against 25 cm cells).

use reachtab_precompute::Problem;
use reachtab_precompute::solver::{self, Control, Silent};
use reachtab_runtime::Role;
use reachtab_runtime::acc::{Profile, SafeDistance, SafeDistanceParams};
use reachtab_runtime::models::{Bounds, ControlAffine};

/// Gap, host speed and leader speed: `gap' = v_lead - v_host`, `v_host' = up + down`,
/// `v_lead' = up + down`, each push up in `[0, a_max]` (off at the grid's top speed), each push
/// down in `[a_min, 0]` (ramped off below `eps`).
struct Longitudinal {
    eps: f32,
    vmax: f32,
    host: [f32; 2],
    lead: [f32; 2],
}

impl Longitudinal {
    fn up(&self, v: f32) -> f32 {
        if v < self.vmax { 1.0 } else { 0.0 }
    }
    fn down(&self, v: f32) -> f32 {
        (v / self.eps).clamp(0.0, 1.0)
    }
}

impl ControlAffine<f32, 3, 2, 2> for Longitudinal {
    fn drift(&self, x: &[f32; 3]) -> [f32; 3] {
        [x[2] - x[1], 0.0, 0.0]
    }
    fn control_matrix(&self, x: &[f32; 3]) -> [[f32; 2]; 3] {
        [[0.0; 2], [self.up(x[1]), self.down(x[1])], [0.0; 2]]
    }
    fn disturbance_matrix(&self, x: &[f32; 3]) -> [[f32; 2]; 3] {
        [[0.0; 2], [0.0; 2], [self.up(x[2]), self.down(x[2])]]
    }
    fn control_bounds(&self) -> Bounds<f32, 2> {
        Bounds { lo: [0.0, self.host[0]], hi: [self.host[1], 0.0] }
    }
    fn disturbance_bounds(&self) -> Bounds<f32, 2> {
        Bounds { lo: [0.0, self.lead[0]], hi: [self.lead[1], 0.0] }
    }
}

/// The comparison over one parameter set.
#[derive(Debug)]
struct Agreement {
    /// Speed pairs compared.
    pairs: usize,
    /// Largest |HJ minimal gap - closed form| (m).
    max_error: f64,
    /// The same in gap cells.
    max_cells: f64,
    /// Largest |HJ - closed form| in gap cells away from the kink (pairs whose neighbourhood
    /// has `d_safe` all at the margin or all above it).
    max_cells_off_kink: f64,
    /// Largest distance (m) of the HJ minimal gap outside the closed form's range over the
    /// node's neighbourhood (one cell in each speed, one gap cell each side); 0 when inside.
    beyond_a_cell: f64,
    /// Mean signed HJ - closed form (m).
    mean_error: f64,
    /// Pairs whose HJ value falls with the gap somewhere (the tube is not a lower set).
    not_monotone: usize,
}

/// Solves the tube for leader braking `b_l`, host braking `b_h` and margin `margin` on a grid of
/// `n_v` speeds in `[0, vmax]` and gap cells of `h_gap`, and compares.
fn compare(b_l: f64, b_h: f64, margin: f64, vmax: f64, n_v: usize, h_gap: f64) -> Agreement {
    let sd = SafeDistance::new(SafeDistanceParams {
        lead_min_accel: -b_l,
        host_min_accel: -b_h,
        host_max_accel: 2.0,
        reaction_time: 0.0,
        margin,
        profile: Profile::Full,
    })
    .unwrap();
    // Room beyond the largest safe distance (host at top speed, leader at rest).
    let (lo, hi) = (margin - 3.0, sd.d_safe(vmax, 0.0).unwrap() + 4.0);
    let n_g = ((hi - lo) / h_gap).round() as usize + 1;
    let hi = lo + h_gap * (n_g - 1) as f64;
    let text = format!(
        r#"
[grid]
lo = [{lo}, 0.0, 0.0]
hi = [{hi}, {vmax}, {vmax}]
n = [{n_g}, {n_v}, {n_v}]
[target]
type = "half_space"
normal = [1.0, 0.0, 0.0]
offset = {margin}
[solve]
mode = "brt"
"#
    );
    let mut p = Problem::from_str(&text, None).unwrap();
    // The host stops within vmax / b_h; the ramps' tails are over well before the second more.
    p.settings.horizon = vmax / b_h + 1.5;
    p.control_role = Role::Maximize;
    p.disturbance_role = Role::Minimize;
    let h_v = vmax / (n_v - 1) as f64;
    let model = Longitudinal { eps: h_v as f32, vmax: vmax as f32, host: [-b_h as f32, 2.0], lead: [-b_l as f32, 2.0] };
    let mut silent = Silent;
    let mut control = Control { observer: &mut silent, interrupt: None, checkpoint: None, simd: None };
    let out = solver::run_with_model(&p.job(), &model, solver::initial_state(&p.job()), 2, &mut control);
    let value = &out.state.value;
    // Row-major, the gap axis slowest: node (k, i, j) at (k n_v + i) n_v + j.
    let at = |k: usize, i: usize, j: usize| value[(k * n_v + i) * n_v + j] as f64;
    let mut a = Agreement {
        pairs: 0,
        max_error: 0.0,
        max_cells: 0.0,
        max_cells_off_kink: 0.0,
        beyond_a_cell: 0.0,
        mean_error: 0.0,
        not_monotone: 0,
    };
    for i in 0..n_v {
        for j in 0..n_v {
            let (vh, vl) = (h_v * i as f64, h_v * j as f64);
            let exact = sd.d_safe(vh, vl).unwrap();
            if (1..n_g).any(|k| at(k, i, j) < at(k - 1, i, j) - 1e-4) {
                a.not_monotone += 1;
            }
            // The first crossing to a positive value, interpolated linearly.
            let Some(k) = (1..n_g).find(|&k| at(k - 1, i, j) <= 0.0 && at(k, i, j) > 0.0) else {
                a.max_error = f64::INFINITY;
                continue;
            };
            let (v0, v1) = (at(k - 1, i, j), at(k, i, j));
            let hj = lo + h_gap * ((k - 1) as f64 + v0 / (v0 - v1));
            let err = hj - exact;
            a.pairs += 1;
            a.mean_error += err;
            a.max_error = a.max_error.max(err.abs());
            // The closed form's range over the node's speed cells: at the kink where
            // `d_safe` leaves the margin, the scheme's dissipation rounds the tube off by up
            // to the slope times a speed cell.
            let (mut d_lo, mut d_hi) = (exact, exact);
            for dh in [-h_v, 0.0, h_v] {
                for dl in [-h_v, 0.0, h_v] {
                    let d = sd.d_safe((vh + dh).max(0.0), (vl + dl).max(0.0)).unwrap();
                    d_lo = d_lo.min(d);
                    d_hi = d_hi.max(d);
                }
            }
            let outside = (d_lo - h_gap - hj).max(hj - d_hi - h_gap).max(0.0);
            a.beyond_a_cell = a.beyond_a_cell.max(outside);
            // Away from the kink where the host's lead over the leader turns positive.
            if d_lo > margin || d_hi == margin {
                a.max_cells_off_kink = a.max_cells_off_kink.max(err.abs() / h_gap);
            }
        }
    }
    a.mean_error /= a.pairs as f64;
    a.max_cells = a.max_error / h_gap;
    a
}

#[test]
fn the_hj_tube_gives_the_full_braking_safe_distance_within_a_cell() {
    // Equal brakes (the paper's), a weaker host (the worst instant is the host's stop) and a
    // stronger host (the worst instant is when the speeds meet).
    for (b_l, b_h, margin) in [(10.0, 10.0, 1.0), (10.0, 6.0, 0.5), (8.0, 12.0, 1.0)] {
        let a = compare(b_l, b_h, margin, 20.0, 41, 0.25);
        println!("b_L {b_l}, b_H {b_h}, margin {margin}: {a:?}");
        assert_eq!(a.pairs, 41 * 41, "{a:?}");
        assert_eq!(a.not_monotone, 0, "{a:?}");
        assert_eq!(a.beyond_a_cell, 0.0, "b_L {b_l}, b_H {b_h}: {a:?}");
        assert!(a.max_cells_off_kink <= 1.0, "b_L {b_l}, b_H {b_h}: {a:?}");
    }
}
