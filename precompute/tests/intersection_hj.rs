//! Cross-check of the exact capture sets against the project's grid HJ solver: the same
//! intersection in continuous time, vehicle 1 (control) avoiding, vehicle 2 (disturbance)
//! reaching the bad set with its acceleration in the band of a fixed estimate, speeds held in
//! [vmin, vmax] by saturation, solved as a 4D backward reachable tube. The exact sets are
//! evaluated at a fine sample period (dT = 10 ms, so the sampled model's motion is within
//! vmax dT = 11 mm of the continuous one, a fifth of a cell) with swept timing.
//!
//! They answer slightly different games: the exact set holds the states from which every
//! fixed input sequence of vehicle 1 is met (vehicle 2 may know the sequence); the HJ tube
//! holds the states from which vehicle 2 meets every feedback strategy of vehicle 1. So the
//! exact set contains the HJ one up to grid error, and the nodes it has beyond measure how
//! conservative the paper's sets are against feedback.

use reachtab_precompute::Problem;
use reachtab_precompute::solver::{self, Control, Silent};
use reachtab_runtime::Role;
use reachtab_runtime::capture::{Estimate, Intersection, IntersectionParams, Timing};
use reachtab_runtime::models::{Bounds, ControlAffine};

/// The pair in continuous time: p1' = v1, v1' = u, p2' = v2, v2' = a2, speeds saturated. Each
/// acceleration is split into a push up (in [0, hi], switched off at vmax) and a push down (in
/// [lo, 0], off at vmin); the optimal inputs use at most one of each pair, so this is the
/// saturated double integrator in control-affine form.
struct Pair {
    vmin: f32,
    vmax: f32,
    u: [f32; 2],
    a: [f32; 2],
}

impl Pair {
    fn up(&self, v: f32) -> f32 {
        if v < self.vmax - 0.5 { 1.0 } else { 0.0 }
    }
    fn down(&self, v: f32) -> f32 {
        if v > self.vmin + 0.5 { 1.0 } else { 0.0 }
    }
}

impl ControlAffine<f32, 4, 2, 2> for Pair {
    fn drift(&self, x: &[f32; 4]) -> [f32; 4] {
        [x[1], 0.0, x[3], 0.0]
    }
    fn control_matrix(&self, x: &[f32; 4]) -> [[f32; 2]; 4] {
        [[0.0; 2], [self.up(x[1]), self.down(x[1])], [0.0; 2], [0.0; 2]]
    }
    fn disturbance_matrix(&self, x: &[f32; 4]) -> [[f32; 2]; 4] {
        [[0.0; 2], [0.0; 2], [0.0; 2], [self.up(x[3]), self.down(x[3])]]
    }
    fn control_bounds(&self) -> Bounds<f32, 2> {
        Bounds { lo: [0.0, self.u[0]], hi: [self.u[1], 0.0] }
    }
    fn disturbance_bounds(&self) -> Bounds<f32, 2> {
        Bounds { lo: [0.0, self.a[0]], hi: [self.a[1], 0.0] }
    }
}

/// Node counts of one comparison.
#[derive(Debug, Default)]
struct Counts {
    nodes: usize,
    both: usize,
    hj_only: usize,
    hj_only_far: usize,
    exact_only: usize,
    exact_only_far: usize,
    /// Nodes the HJ tube holds and the paper's own sets (dT = 0.1 s, sampled) do not.
    hj_not_paper: usize,
    paper_not_hj: usize,
}

#[test]
fn the_hj_tube_and_the_exact_sets_agree_within_a_cell() {
    // 60 mm and 75 mm/s cells.
    for (e, c) in compare(36, 11) {
        let what = format!("{e:?}: {c:?}");
        assert!(c.both > 10_000, "{what}");
        // Never optimistic against the continuous-time game beyond a cell, and no more than a
        // cell more conservative either.
        assert_eq!(c.hj_only_far, 0, "{what}");
        assert_eq!(c.exact_only_far, 0, "{what}");
        assert!((c.hj_only + c.exact_only) * 100 <= 6 * c.both, "{what}");
        // The paper's own sets (dT = 0.1 s, sampled) miss part of the continuous-time tube:
        // states from which vehicle 2 can force an overlap between samples.
        assert!(c.hj_not_paper * 100 >= 2 * c.both, "{what}");
    }
}

/// The same on a grid twice as fine (30 mm, 37.5 mm/s; about 2.5 minutes on 2 cores): the
/// two still agree within a cell at every node (measured: about 627 000 nodes inside both,
/// none beyond a cell either way), and the disagreeing nodes shrink with the cell.
#[test]
#[ignore]
fn the_hj_comparison_on_a_grid_twice_as_fine() {
    for (e, c) in compare(71, 21) {
        assert_eq!(c.hj_only_far, 0, "{e:?}: {c:?}");
        assert_eq!(c.exact_only_far, 0, "{e:?}: {c:?}");
        assert!((c.hj_only + c.exact_only) * 100 <= 3 * c.both, "{e:?}: {c:?}");
    }
}

fn compare(n_p: usize, n_v: usize) -> Vec<(Estimate, Counts)> {
    let text = format!(
        r#"
[grid]
lo = [-1500.0, 350.0, -1500.0, 350.0]
hi = [600.0, 1100.0, 600.0, 1100.0]
n = [{n_p}, {n_v}, {n_p}, {n_v}]
[target]
type = "box"
lo = [0.0, -1.0e6, 0.0, -1.0e6]
hi = [500.0, 1.0e6, 500.0, 1.0e6]
[solve]
mode = "brt"
"#
    );
    let mut p = Problem::from_str(&text, None).unwrap();
    p.settings.horizon = 6.5; // the slowest vehicle from -1.2 m is through the area by 5.1 s
    // Vehicle 1 keeps the value up (avoids), vehicle 2 drives it down (reaches the bad set).
    p.control_role = Role::Maximize;
    p.disturbance_role = Role::Minimize;
    let paper = Intersection::paper();
    let fine = Intersection::new(IntersectionParams { dt: 0.01, ..paper.params() }).unwrap();
    let mut all = Vec::new();
    for e in [Estimate::A, Estimate::B] {
        let band = paper.band(e);
        let model = Pair {
            vmin: paper.vmin() as f32,
            vmax: paper.vmax() as f32,
            u: [paper.u_low() as f32, paper.u_high() as f32],
            a: [band[0] as f32, band[1] as f32],
        };
        let mut silent = Silent;
        let mut control = Control { observer: &mut silent, interrupt: None, checkpoint: None, simd: None };
        let out = solver::run_with_model(&p.job(), &model, solver::initial_state(&p.job()), 2, &mut control);
        let axes = p.grid.axes();
        let h: [f64; 4] = std::array::from_fn(|k| axes[k].spacing());
        let mut x = [0.0; 4];
        let mut c = Counts::default();
        for (i, v) in out.state.value.iter().enumerate() {
            p.grid.coords(i, &mut x);
            // Away from the grid's entry edges, where the tube is cut off by the domain.
            if x[0] < -1200.0 || x[2] < -1200.0 {
                continue;
            }
            c.nodes += 1;
            let hj = *v <= 0.0;
            let exact = fine.in_capture_after(x, &[], e, Timing::Swept);
            let paper_says = paper.in_capture(x, e);
            c.hj_not_paper += usize::from(hj && !paper_says);
            c.paper_not_hj += usize::from(!hj && paper_says);
            match (hj, exact) {
                (true, true) => c.both += 1,
                (false, false) => {}
                (hj, _) => {
                    // Explained by resolution when the exact answer flips within one cell.
                    let mut flips = false;
                    for o in 0..81usize {
                        let mut y = x;
                        let mut code = o;
                        for k in 0..4 {
                            y[k] += h[k] * ((code % 3) as f64 - 1.0);
                            code /= 3;
                        }
                        y[1] = y[1].clamp(paper.vmin(), paper.vmax());
                        y[3] = y[3].clamp(paper.vmin(), paper.vmax());
                        if fine.in_capture_after(y, &[], e, Timing::Swept) != exact {
                            flips = true;
                            break;
                        }
                    }
                    if hj {
                        c.hj_only += 1;
                        c.hj_only_far += usize::from(!flips);
                    } else {
                        c.exact_only += 1;
                        c.exact_only_far += usize::from(!flips);
                    }
                }
            }
        }
        println!("{n_p}x{n_v}: {e:?}: {c:?}");
        all.push((e, c));
    }
    all
}
