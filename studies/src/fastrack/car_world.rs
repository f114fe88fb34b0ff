//! Planning with the bound for the 5D car: a Dubins planner (constant speed v̂, turn rate
//! within ω̂max) plans through a 2D world of box obstacles with hybrid A* over motion
//! primitives (arcs of one second at turn rates 0, ±ω1, ±2ω1, ω1 one heading bin per
//! primitive), keeping its path clear of the obstacles it has sensed inflated by the level the
//! car keeps; it replans every `replan_every` seconds and whenever a newly sensed obstacle
//! blocks its path, and circles at its goal (it cannot stop). The car follows it with the
//! runtime [`DynamicCarTracker`]; the disturbances on the car are the table's worst case or
//! random. Both are integrated in world coordinates by RK4 (as [`super::car`]), and a
//! collision is the car's position inside an obstacle or beyond a wall at any substep.
//!
//! The car starts at the planner's pose at the planner's speed, so its relative state is the
//! table's origin with zero relative heading: the level kept, and the inflation, is `V` there
//! plus a margin (the bound from a start is `V(r0)`, not the smallest invariant level `teb`;
//! `value_at_origin` is the largest `V` over relative headings).

use super::car::{SUBSTEPS, advance_pair, random_disturbance, worst_case};
use crate::world::{Disturbance, Rect, RunTrace, World, WorldError, WorldReport, summary};
use reachtab_precompute::rng::SplitMix64;
use reachtab_runtime::models::{DynamicCarRelative, Model, dubins_arc};
use reachtab_runtime::tracker::{DynamicCarTracker, Tracker};
use reachtab_runtime::{QueryError, Table};
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};
use std::f64::consts::TAU;
use std::time::Instant;

/// Heading bins of the planner's search.
pub const HEADINGS: usize = 16;

/// Settings of a car planning study.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarWorldConfig {
    /// Runs (one random world each).
    pub runs: usize,
    /// Seed.
    pub seed: u64,
    /// The disturbances on the car.
    pub disturbance: Disturbance,
    /// Obstacles per world.
    pub obstacles: usize,
    /// World size (m).
    pub size: [f64; 2],
    /// The planner senses obstacles within this distance (m).
    pub sensing: f64,
    /// Replanning period (s).
    pub replan_every: f64,
    /// Control period (s).
    pub period: f64,
    /// Longest run (s).
    pub max_time: f64,
    /// Level kept (and obstacle inflation) = V(start) + margin (m).
    pub margin: f64,
    /// Position cell of the search's closed set (m).
    pub cell: f64,
}

impl Default for CarWorldConfig {
    fn default() -> Self {
        Self {
            runs: 100,
            seed: 1,
            disturbance: Disturbance::Optimal,
            obstacles: 8,
            size: [8.0, 5.0],
            sensing: 2.0,
            replan_every: 2.0,
            period: 0.01,
            max_time: 400.0,
            margin: 0.05,
            cell: 0.05,
        }
    }
}

/// One motion primitive: turn rate (rad/s) held for `duration` (s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Primitive {
    /// Turn rate.
    pub omega: f64,
    /// Duration.
    pub duration: f64,
}

/// The planner's pose after `t` seconds at speed `v` and turn rate `w` from `p` (exact).
pub fn arc(p: [f64; 3], v: f64, w: f64, t: f64) -> [f64; 3] {
    dubins_arc(p, v, w, [0.0, 0.0], t)
}

/// Whether `q` keeps `m` (Euclidean) from the walls and every box in `known`.
fn clear(size: [f64; 2], known: &[Rect], q: [f64; 2], m: f64) -> bool {
    q[0] >= m && q[0] <= size[0] - m && q[1] >= m && q[1] <= size[1] - m && known.iter().all(|o| o.distance(q) >= m)
}

/// Whether the primitive from `p` keeps `m` clear, checked every 1 cm of path.
fn primitive_clear(size: [f64; 2], known: &[Rect], p: [f64; 3], v: f64, prim: Primitive, m: f64) -> bool {
    let n = ((v * prim.duration) / 0.01).ceil().max(1.0) as usize;
    (0..=n).all(|k| {
        let q = arc(p, v, prim.omega, prim.duration * k as f64 / n as f64);
        clear(size, known, [q[0], q[1]], m)
    })
}

#[derive(Clone, Copy)]
struct Open {
    f: f64,
    node: usize,
}
impl PartialEq for Open {
    fn eq(&self, o: &Self) -> bool {
        self.f == o.f && self.node == o.node
    }
}
impl Eq for Open {}
impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Open {
    fn cmp(&self, o: &Self) -> Ordering {
        // A min-heap on f; ties by node for determinism.
        o.f.total_cmp(&self.f).then_with(|| o.node.cmp(&self.node))
    }
}

/// The planner's primitives: one second at 0, ±ω1, ±2ω1 with ω1 = one heading bin per second
/// (those within `max_turn`).
pub fn primitives(max_turn: f64) -> Vec<Primitive> {
    let w1 = TAU / HEADINGS as f64;
    [0.0, w1, -w1, 2.0 * w1, -2.0 * w1]
        .into_iter()
        .filter(|w| w.abs() <= max_turn + 1e-12)
        .map(|omega| Primitive { omega, duration: 1.0 })
        .collect()
}

/// Hybrid A* from pose `from` to within `tol` of `goal`, over `primitives` at speed `v`,
/// keeping every point of the path `m` clear of `known` and the walls; the closed set is
/// `cell`-sized in position and [`HEADINGS`] bins in heading. `None` when no path is found
/// within 400 000 expansions.
#[allow(clippy::too_many_arguments)]
pub fn plan_dubins(
    size: [f64; 2],
    known: &[Rect],
    m: f64,
    v: f64,
    prims: &[Primitive],
    cell: f64,
    from: [f64; 3],
    goal: [f64; 2],
    tol: f64,
) -> Option<Vec<Primitive>> {
    struct Node {
        pose: [f64; 3],
        g: f64,
        parent: usize,
        prim: Option<Primitive>,
    }
    let key = |p: [f64; 3]| {
        let b = ((p[2].rem_euclid(TAU) / TAU * HEADINGS as f64).round() as i64).rem_euclid(HEADINGS as i64);
        ((p[0] / cell).floor() as i64, (p[1] / cell).floor() as i64, b)
    };
    let h = |p: [f64; 3]| ((p[0] - goal[0]).hypot(p[1] - goal[1]) - tol).max(0.0) / v;
    let mut nodes = vec![Node { pose: from, g: 0.0, parent: usize::MAX, prim: None }];
    let mut best: HashMap<(i64, i64, i64), f64> = HashMap::new();
    let mut open = BinaryHeap::new();
    open.push(Open { f: h(from), node: 0 });
    let mut expansions = 0usize;
    while let Some(Open { node, .. }) = open.pop() {
        let (pose, g) = (nodes[node].pose, nodes[node].g);
        if (pose[0] - goal[0]).hypot(pose[1] - goal[1]) <= tol {
            let mut out = Vec::new();
            let mut i = node;
            while let Some(p) = nodes[i].prim {
                out.push(p);
                i = nodes[i].parent;
            }
            out.reverse();
            return Some(out);
        }
        expansions += 1;
        if expansions > 400_000 {
            return None;
        }
        for &prim in prims {
            let next = arc(pose, v, prim.omega, prim.duration);
            let g2 = g + prim.duration;
            let k = key(next);
            if best.get(&k).is_some_and(|&b| b <= g2) {
                continue;
            }
            if !primitive_clear(size, known, pose, v, prim, m) {
                continue;
            }
            best.insert(k, g2);
            nodes.push(Node { pose: next, g: g2, parent: node, prim: Some(prim) });
            open.push(Open { f: g2 + h(next), node: nodes.len() - 1 });
        }
    }
    None
}

/// A planner executing a plan of primitives, replanning as it senses obstacles.
struct DubinsPlanner<'w> {
    world: &'w World,
    known: Vec<Rect>,
    plan: Vec<Primitive>,
    /// Index of the current primitive and the time spent in it.
    at: usize,
    into: f64,
    since_replan: f64,
    m: f64,
    v: f64,
    max_turn: f64,
    prims: Vec<Primitive>,
    cfg: CarWorldConfig,
}

impl<'w> DubinsPlanner<'w> {
    fn sense(&mut self, p: [f64; 3]) -> bool {
        let mut new = false;
        for o in &self.world.obstacles {
            if o.distance([p[0], p[1]]) <= self.cfg.sensing && !self.known.contains(o) {
                self.known.push(*o);
                new = true;
            }
        }
        new
    }

    /// Whether the rest of the plan from `p` stays clear of the known obstacles.
    fn plan_clear(&self, p: [f64; 3]) -> bool {
        let mut q = p;
        for (i, prim) in self.plan.iter().enumerate().skip(self.at) {
            let left =
                Primitive { omega: prim.omega, duration: prim.duration - if i == self.at { self.into } else { 0.0 } };
            if !primitive_clear(self.world.size, &self.known, q, self.v, left, self.m) {
                return false;
            }
            q = arc(q, self.v, left.omega, left.duration);
        }
        true
    }

    /// Replans from `p` (keeps the old plan if none is found); returns whether it replanned.
    fn replan(&mut self, p: [f64; 3], replan_ms: &mut Vec<f64>) -> bool {
        let t0 = Instant::now();
        let found = plan_dubins(
            self.world.size,
            &self.known,
            self.m,
            self.v,
            &self.prims,
            self.cfg.cell,
            p,
            self.world.goal,
            0.1,
        );
        replan_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        self.since_replan = 0.0;
        match found {
            Some(plan) => {
                self.plan = plan;
                self.at = 0;
                self.into = 0.0;
                true
            }
            None => {
                // Keep the old plan and try again in 0.25 s (not only at the next schedule).
                self.since_replan = (self.cfg.replan_every - 0.25).max(0.0);
                false
            }
        }
    }

    /// The turn rate for the next `dt` (the plan's, or circling at the goal), and whether the
    /// plan is done.
    fn turn(&self) -> (f64, bool) {
        match self.plan.get(self.at) {
            Some(p) => (p.omega, false),
            None => (self.max_turn, true),
        }
    }

    fn advance(&mut self, dt: f64) {
        self.since_replan += dt;
        if let Some(p) = self.plan.get(self.at) {
            self.into += dt;
            if self.into >= p.duration - 1e-9 {
                self.at += 1;
                self.into = 0.0;
            }
        }
    }
}

/// Runs the car planning study; `trace` receives run `trace_run` if given.
pub fn run_car_worlds(
    table: &Table<'_>,
    cfg: &CarWorldConfig,
    mut trace: Option<(usize, &mut RunTrace)>,
) -> Result<WorldReport, WorldError> {
    let tracker = DynamicCarTracker::new(Tracker::<5>::new(table).map_err(|e| WorldError::Table(e.to_string()))?)
        .map_err(|e| WorldError::Table(e.to_string()))?;
    let Some(Model::DynamicCarRelative(m32)) = tracker.tracker().table().model().copied() else {
        return Err(WorldError::Table("the table's model is not dynamic_car_relative".into()));
    };
    let m = DynamicCarRelative::<f64>::from_params(&m32.to_params())
        .map_err(|e| WorldError::Table(format!("model parameters: {e}")))?;
    let view = *tracker.tracker().table();
    let v = m.planner_speed;
    // The car at the planner's pose and speed: the table's origin.
    let origin_car = [0.0f32, 0.0, 0.0, v as f32, 0.0];
    let v0 = view.value(&DynamicCarTracker::relative(&origin_car, &[0.0, 0.0, 0.0]))?;
    let level = f64::from(v0) + cfg.margin;
    let teb = f64::from(tracker.tracker().teb());
    let mut report = WorldReport { teb, level, ..WorldReport::default() };
    let mut replan_ms = Vec::new();
    let mut goal_times = Vec::new();
    let h = cfg.period / SUBSTEPS as f64;
    // Worlds of the point-planner study's kind drawn at 3x `size` (boxes 0.8-3 m there), then
    // scaled to `size`.
    let base = [3.0 * cfg.size[0], 3.0 * cfg.size[1]];
    let scale = 1.0 / 3.0;
    let prims = primitives(m.planner_max_turn_rate);
    for run in 0..cfg.runs {
        let mut rng = SplitMix64::for_stream(cfg.seed, run as u64);
        // Room to circle at the goal and start: the level plus the circle's diameter, plus
        // 0.1 m.
        let circle = 2.0 * v / m.planner_max_turn_rate;
        let clearance = level + circle + 0.1;
        let Some(w) = World::random(
            cfg.seed.wrapping_mul(1_000_003).wrapping_add(run as u64),
            cfg.obstacles,
            base,
            [clearance / scale + 0.5; 2],
        ) else {
            return Err(WorldError::NoWorld { size: cfg.size.to_vec(), obstacles: cfg.obstacles, clearance });
        };
        let sc = |p: [f64; 2]| [p[0] * scale, p[1] * scale];
        let world = World {
            size: cfg.size,
            obstacles: w.obstacles.iter().map(|o| Rect { lo: sc(o.lo), hi: sc(o.hi) }).collect(),
            start: sc(w.start),
            goal: sc(w.goal),
        };
        // Heading toward the goal.
        let th0 = (world.goal[1] - world.start[1]).atan2(world.goal[0] - world.start[0]);
        let mut p = [world.start[0], world.start[1], th0];
        let mut c = [p[0], p[1], p[2], v, 0.0];
        let mut planner = DubinsPlanner {
            world: &world,
            known: Vec::new(),
            plan: Vec::new(),
            at: 0,
            into: 0.0,
            since_replan: 0.0,
            m: level,
            v,
            max_turn: m.planner_max_turn_rate,
            prims: prims.clone(),
            cfg: *cfg,
        };
        planner.sense(p);
        report.replans += usize::from(planner.replan(p, &mut replan_ms));
        let (mut d, mut hold) = ([0.0f64; 4], 0.0f64);
        let mut worst = 0.0f64;
        let (mut collided, mut reached, mut left) = (None, None, false);
        let steps = (cfg.max_time / cfg.period).round() as usize;
        let record = trace.as_ref().is_some_and(|(k, _)| *k == run);
        let mut tr = RunTrace { world: record.then(|| world.clone()), ..RunTrace::default() };
        for step in 0..steps {
            let t = step as f64 * cfg.period;
            if record && step % 10 == 0 {
                tr.planner.push([p[0], p[1]]);
                tr.vehicle.push([c[0], c[1]]);
            }
            let new = planner.sense(p);
            let at_goal = (p[0] - world.goal[0]).hypot(p[1] - world.goal[1]) <= 0.15;
            let due = planner.since_replan >= cfg.replan_every && !(at_goal && planner.turn().1);
            if (new && !planner.plan_clear(p)) || due {
                report.replans += usize::from(planner.replan(p, &mut replan_ms));
            }
            let (w_turn, done) = planner.turn();
            if done && at_goal && reached.is_none() {
                reached = Some(t);
            }
            let c32 = c.map(|x| x as f32);
            let p32 = p.map(|x| x as f32);
            let s = match tracker.control(&c32, &p32) {
                Ok(s) => s,
                Err(QueryError::OutOfDomain { .. }) => {
                    left = true;
                    break;
                }
                Err(e) => return Err(e.into()),
            };
            let u = [f64::from(s.control.as_slice()[0]), f64::from(s.control.as_slice()[1])];
            match cfg.disturbance {
                // The planner's turn is its plan's, not the worst case's.
                Disturbance::Optimal => d = worst_case(&view, &c32, &p32)?.1,
                Disturbance::Random => {
                    hold -= cfg.period;
                    if hold <= 0.0 {
                        (d, hold) = random_disturbance(&m, &mut rng);
                    }
                }
            }
            advance_pair(&m, (&mut c, &mut p), (u, w_turn, d), h, |c, p| {
                worst = worst.max((c[0] - p[0]).hypot(c[1] - p[1]));
                if collided.is_none() && world.collides([c[0], c[1]]) {
                    collided = Some([c[0], c[1]]);
                }
            });
            planner.advance(cfg.period);
            if collided.is_some() {
                break;
            }
            // Once at the goal, let the car settle for 5 s more.
            if reached.is_some_and(|r| t > r + 5.0) {
                break;
            }
        }
        report.add_run(collided.is_some(), left, worst, reached, &mut goal_times);
        if record && let Some((_, out)) = trace.as_mut() {
            tr.collision = collided;
            **out = tr;
        }
    }
    (report.replan_ms_median, report.replan_ms_max, report.mean_time_to_goal) = summary(&mut replan_ms, &goal_times);
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planned_dubins_paths_are_feasible_and_keep_their_margin() {
        let prims = primitives(1.5);
        assert_eq!(prims.len(), 5);
        let (v, m) = (0.1, 0.35);
        let mut found = 0;
        for seed in 0..12u64 {
            let w = World::random(seed, 8, [24.0, 15.0], [(m + 0.25) * 3.0 + 0.5; 2]).unwrap();
            let s = 1.0 / 3.0;
            let obstacles: Vec<Rect> = w
                .obstacles
                .iter()
                .map(|o| Rect { lo: [o.lo[0] * s, o.lo[1] * s], hi: [o.hi[0] * s, o.hi[1] * s] })
                .collect();
            let size = [8.0, 5.0];
            let start = [w.start[0] * s, w.start[1] * s, 0.3];
            let goal = [w.goal[0] * s, w.goal[1] * s];
            let Some(plan) = plan_dubins(size, &obstacles, m, v, &prims, 0.05, start, goal, 0.1) else { continue };
            found += 1;
            // Walk the plan: turn rates within bounds, every point 1 cm apart keeps the margin
            // (less the 1 cm sampling) from every box and wall, and it ends at the goal.
            let mut q = start;
            for p in &plan {
                assert!(p.omega.abs() <= 1.5 && p.duration > 0.0);
                for k in 0..=100 {
                    let r = arc(q, v, p.omega, p.duration * k as f64 / 100.0);
                    assert!(clear(size, &obstacles, [r[0], r[1]], m - 0.011), "seed {seed}: {r:?}");
                }
                q = arc(q, v, p.omega, p.duration);
            }
            assert!((q[0] - goal[0]).hypot(q[1] - goal[1]) <= 0.1 + 1e-9, "seed {seed}: ends at {q:?}");
        }
        assert!(found >= 10, "{found} of 12 worlds planned");
    }

    #[test]
    fn arcs_match_the_dubins_equations() {
        // A full circle returns to the start; a straight segment moves v t.
        let p = [1.0, 2.0, 0.7];
        let q = arc(p, 0.1, 1.5, TAU / 1.5);
        assert!((q[0] - 1.0).abs() < 1e-12 && (q[1] - 2.0).abs() < 1e-12);
        let q = arc(p, 0.1, 0.0, 3.0);
        assert!((q[0] - (1.0 + 0.3 * 0.7f64.cos())).abs() < 1e-12);
    }
}
