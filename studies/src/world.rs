//! The worlds of the planning studies: random boxes in a 2D or 3D room, the A* lattice planner
//! of a point that senses the boxes as it goes, and the pieces every planning study shares
//! (its disturbance choice, its trace, its summary and its errors).

use reachtab_precompute::rng::SplitMix64;
use reachtab_runtime::QueryError;
use std::collections::BinaryHeap;
use std::time::Instant;

/// An axis-aligned box in `D` dimensions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb<const D: usize> {
    /// Lower corner.
    pub lo: [f64; D],
    /// Upper corner.
    pub hi: [f64; D],
}

/// A box in the plane.
pub type Rect = Aabb<2>;

/// Euclidean length of `v` (by repeated `hypot`, exact for one axis).
fn norm<const D: usize>(v: [f64; D]) -> f64 {
    v.iter().fold(0.0f64, |a, b| a.hypot(*b))
}

impl<const D: usize> Aabb<D> {
    /// Whether `p` is inside (closed).
    pub fn contains(&self, p: [f64; D]) -> bool {
        (0..D).all(|k| p[k] >= self.lo[k] && p[k] <= self.hi[k])
    }
    /// Grown by `m[k]` along each axis.
    pub fn inflated(&self, m: [f64; D]) -> Self {
        Self { lo: std::array::from_fn(|k| self.lo[k] - m[k]), hi: std::array::from_fn(|k| self.hi[k] + m[k]) }
    }
    /// Euclidean distance from `p` (0 inside).
    pub fn distance(&self, p: [f64; D]) -> f64 {
        norm::<D>(std::array::from_fn(|k| (self.lo[k] - p[k]).max(p[k] - self.hi[k]).max(0.0)))
    }
    /// Whether the segment `a`-`b` meets the box (slab test).
    pub fn hits_segment(&self, a: [f64; D], b: [f64; D]) -> bool {
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for k in 0..D {
            let d = b[k] - a[k];
            if d.abs() < 1e-12 {
                if a[k] < self.lo[k] || a[k] > self.hi[k] {
                    return false;
                }
            } else {
                let (mut s, mut e) = ((self.lo[k] - a[k]) / d, (self.hi[k] - a[k]) / d);
                if s > e {
                    std::mem::swap(&mut s, &mut e);
                }
                t0 = t0.max(s);
                t1 = t1.min(e);
                if t0 > t1 {
                    return false;
                }
            }
        }
        true
    }
}

/// The world: a walled box `[0, size]` with box obstacles, a start and a goal.
#[derive(Clone, Debug, PartialEq)]
pub struct World<const D: usize = 2> {
    /// Extent (m).
    pub size: [f64; D],
    /// The obstacles.
    pub obstacles: Vec<Aabb<D>>,
    /// The planner's start.
    pub start: [f64; D],
    /// The planner's goal.
    pub goal: [f64; D],
}

impl<const D: usize> World<D> {
    /// A seeded random world: `count` boxes of 0.8-3 m sides (at most the world's extent)
    /// between 15% and 85% of the first axis, a start near the `lo` end of the first axis and
    /// a goal near its `hi` end, both clear of every box and wall by `clearance`
    /// ([`World::is_clear`]), and a path between them for a planner that knew every box
    /// (inflated by `clearance - 0.5`, on one 0.2 m lattice, no finer fallback). `None` if 1000
    /// draws found none
    /// (the world is too small or crowded).
    pub fn random(seed: u64, count: usize, size: [f64; D], clearance: [f64; D]) -> Option<Self> {
        let mut rng = SplitMix64::new(seed);
        let mut u = |a: f64, b: f64| a + (b - a) * rng.next_f64();
        if size[0] < 4.0 * clearance[0] || (1..D).any(|k| size[k] < 2.0 * clearance[k]) {
            return None;
        }
        for _ in 0..1000 {
            let obstacles: Vec<Aabb<D>> = (0..count)
                .map(|_| {
                    let w: [f64; D] = std::array::from_fn(|k| u(0.8, 3.0f64.min(size[k])));
                    let lo: [f64; D] = std::array::from_fn(|k| {
                        if k == 0 { u(0.15 * size[0], 0.85 * size[0] - w[0]) } else { u(0.0, size[k] - w[k]) }
                    });
                    Aabb { lo, hi: std::array::from_fn(|k| lo[k] + w[k]) }
                })
                .collect();
            let start: [f64; D] = std::array::from_fn(|k| {
                if k == 0 { clearance[0] + u(0.0, 0.05) * size[0] } else { u(clearance[k], size[k] - clearance[k]) }
            });
            let goal: [f64; D] = std::array::from_fn(|k| {
                if k == 0 {
                    size[0] - clearance[0] - u(0.0, 0.05) * size[0]
                } else {
                    u(clearance[k], size[k] - clearance[k])
                }
            });
            let w = World { size, obstacles, start, goal };
            let inflate: [f64; D] = std::array::from_fn(|k| (clearance[k] - 0.5).max(0.0));
            if w.is_clear(start, clearance)
                && w.is_clear(goal, clearance)
                && plan_on_lattice(&w, &w.obstacles, inflate, 0.2, start).is_some()
            {
                return Some(w);
            }
        }
        None
    }

    /// Whether `p` keeps `m[k] > 0` from every wall along axis `k` and from every box in the
    /// metric scaled by `m` (the gaps `g_k` to it have `|g / m| >= 1`: for equal `m` the
    /// Euclidean distance). The path check of [`World::random`] adds the box metric: its
    /// planner finds no start node inside a box inflated by `m - 0.5`.
    pub fn is_clear(&self, p: [f64; D], m: [f64; D]) -> bool {
        (0..D).all(|k| p[k] >= m[k] && p[k] <= self.size[k] - m[k])
            && self.obstacles.iter().all(|o| {
                let gap = |k: usize| (o.lo[k] - p[k]).max(p[k] - o.hi[k]).max(0.0) / m[k];
                norm::<D>(std::array::from_fn(gap)) >= 1.0
            })
    }

    /// Distance from `p` to the nearest obstacle or wall.
    pub fn clearance(&self, p: [f64; D]) -> f64 {
        let walls = (0..D).map(|k| p[k].min(self.size[k] - p[k])).fold(f64::INFINITY, f64::min);
        self.obstacles.iter().map(|o| o.distance(p)).fold(walls, f64::min)
    }

    /// Whether `p` collides (inside an obstacle or beyond a wall).
    pub fn collides(&self, p: [f64; D]) -> bool {
        (0..D).any(|k| p[k] < 0.0 || p[k] > self.size[k]) || self.obstacles.iter().any(|o| o.contains(p))
    }
}

/// A* on a cubic lattice of spacing `h` over `world`, avoiding `known` obstacles inflated by
/// `inflate` and the walls moved in by it; then shortcut by line of sight. A lattice node is
/// usable when its distance to every inflated box is above half the longest lattice step
/// (`h sqrt(D) / 2`), so the straight segment to any usable neighbour stays outside them (a
/// segment that met a convex set would have an end within half its length of it). `None`
/// when no path exists.
///
/// Where the lattice finds no way (a shortcut path may pass closer to a box corner, or through
/// a narrower gap, than the lattice's margin lets a node sit), the search is repeated on
/// lattices of spacing `h / 2` and `h / 4` before giving up: in the quadrotor's rooms 5 of
/// the first 24 planners stopped for good on a 0.25 m lattice, each with a path on 0.125 m.
pub fn plan<const D: usize>(
    world: &World<D>,
    known: &[Aabb<D>],
    inflate: [f64; D],
    h: f64,
    from: [f64; D],
) -> Option<Vec<[f64; D]>> {
    [h, h / 2.0, h / 4.0].into_iter().find_map(|s| plan_on_lattice(world, known, inflate, s, from))
}

fn plan_on_lattice<const D: usize>(
    world: &World<D>,
    known: &[Aabb<D>],
    inflate: [f64; D],
    h: f64,
    from: [f64; D],
) -> Option<Vec<[f64; D]>> {
    let boxes: Vec<Aabb<D>> = known.iter().map(|o| o.inflated(inflate)).collect();
    let inner = Aabb { lo: inflate, hi: std::array::from_fn(|k| world.size[k] - inflate[k]) };
    let n: [usize; D] = std::array::from_fn(|k| (world.size[k] / h).floor() as usize + 1);
    let total: usize = n.iter().product();
    let index = |i: [isize; D]| -> Option<usize> {
        let mut f = 0usize;
        for k in 0..D {
            if i[k] < 0 || i[k] >= n[k] as isize {
                return None;
            }
            f = f * n[k] + i[k] as usize;
        }
        Some(f)
    };
    let cell = |mut f: usize| -> [isize; D] {
        let mut i = [0isize; D];
        for k in (0..D).rev() {
            i[k] = (f % n[k]) as isize;
            f /= n[k];
        }
        i
    };
    let pos = |f: usize| -> [f64; D] {
        let i = cell(f);
        std::array::from_fn(|k| i[k] as f64 * h)
    };
    let margin = h * (D as f64).sqrt() / 2.0;
    let free: Vec<bool> = (0..total)
        .map(|f| {
            let p = pos(f);
            let wall = (0..D).map(|k| (p[k] - inner.lo[k]).min(inner.hi[k] - p[k])).fold(f64::INFINITY, f64::min);
            wall > margin && boxes.iter().all(|b| b.distance(p) > margin)
        })
        .collect();
    // Offsets in {-r..r}^D, first axis outermost.
    let offsets = |r: isize| -> Vec<[isize; D]> {
        let side = (2 * r + 1) as usize;
        (0..side.pow(D as u32))
            .map(|mut m| {
                let mut o = [0isize; D];
                for k in (0..D).rev() {
                    o[k] = (m % side) as isize - r;
                    m /= side;
                }
                o
            })
            .collect()
    };
    let nearest = |p: [f64; D]| {
        let c: [isize; D] = std::array::from_fn(|k| (p[k] / h).round() as isize);
        // The closest usable node within two cells, reachable in a straight line.
        let mut best: Option<(f64, usize)> = None;
        for o in offsets(2) {
            let Some(f) = index(std::array::from_fn(|k| c[k] + o[k])) else { continue };
            let q = pos(f);
            let d = norm::<D>(std::array::from_fn(|k| q[k] - p[k]));
            if free[f] && !boxes.iter().any(|x| x.hits_segment(p, q)) && best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, f));
            }
        }
        best.map(|(_, f)| f)
    };
    let (s, g) = (nearest(from)?, nearest(world.goal)?);
    let goal_pos = pos(g);
    let heur = |f: usize| {
        let p = pos(f);
        norm::<D>(std::array::from_fn(|k| p[k] - goal_pos[k]))
    };
    #[derive(PartialEq)]
    struct Item(f64, usize);
    impl Eq for Item {}
    impl PartialOrd for Item {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for Item {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
        }
    }
    let steps: Vec<([isize; D], f64)> = offsets(1)
        .into_iter()
        .filter(|o| o.iter().any(|v| *v != 0))
        .map(|o| (o, h * (o.iter().filter(|v| **v != 0).count() as f64).sqrt()))
        .collect();
    let mut cost = vec![f64::INFINITY; total];
    let mut prev = vec![usize::MAX; total];
    let mut open = BinaryHeap::new();
    cost[s] = 0.0;
    open.push(Item(heur(s), s));
    while let Some(Item(_, f)) = open.pop() {
        if f == g {
            break;
        }
        let i = cell(f);
        for (o, len) in &steps {
            let Some(m) = index(std::array::from_fn(|k| i[k] + o[k])) else { continue };
            if !free[m] {
                continue;
            }
            let c = cost[f] + len;
            if c < cost[m] {
                cost[m] = c;
                prev[m] = f;
                open.push(Item(c + heur(m), m));
            }
        }
    }
    if !cost[g].is_finite() {
        return None;
    }
    let mut cells = vec![g];
    while *cells.last()? != s {
        cells.push(prev[*cells.last()?]);
    }
    cells.reverse();
    let mut raw: Vec<[f64; D]> = vec![from];
    raw.extend(cells.iter().map(|&f| pos(f)));
    raw.push(world.goal);
    // Shortcut: from each kept point, jump to the farthest later point in line of sight.
    let clear = |a: [f64; D], b: [f64; D]| {
        !boxes.iter().any(|x| x.hits_segment(a, b))
            && [a, b].iter().all(|p| inner.contains(*p) || (*p == from) || (*p == world.goal))
    };
    let mut path = vec![raw[0]];
    let mut k = 0;
    while k + 1 < raw.len() {
        let mut far = k + 1;
        for m in (k + 2..raw.len()).rev() {
            if clear(raw[k], raw[m]) {
                far = m;
                break;
            }
        }
        path.push(raw[far]);
        k = far;
    }
    Some(path)
}

/// The point planner of the planning studies: it senses the boxes within `sensing` of
/// itself, plans with [`plan`] around the sensed ones inflated by `inflate`, replans every
/// `replan_every` seconds and whenever a newly sensed box blocks its path, and follows the
/// path at its speed bound per axis.
pub(crate) struct PointPlanner<'w, const D: usize> {
    world: &'w World<D>,
    inflate: [f64; D],
    lattice: f64,
    sensing: f64,
    replan_every: f64,
    known: Vec<Aabb<D>>,
    path: Option<Vec<[f64; D]>>,
    since_plan: f64,
}

impl<'w, const D: usize> PointPlanner<'w, D> {
    /// Senses and plans from `at`; the planning time goes to `ms`.
    pub(crate) fn new(
        world: &'w World<D>,
        inflate: [f64; D],
        (lattice, sensing, replan_every): (f64, f64, f64),
        at: [f64; D],
        ms: &mut Vec<f64>,
    ) -> Self {
        let mut me =
            Self { world, inflate, lattice, sensing, replan_every, known: Vec::new(), path: None, since_plan: 0.0 };
        me.sense(at);
        me.replan(at, ms);
        me
    }

    /// Adds the boxes now in range; whether there were any.
    fn sense(&mut self, p: [f64; D]) -> bool {
        let mut new = false;
        for o in &self.world.obstacles {
            if o.distance(p) <= self.sensing && !self.known.contains(o) {
                self.known.push(*o);
                new = true;
            }
        }
        new
    }

    fn replan(&mut self, p: [f64; D], ms: &mut Vec<f64>) {
        let t = Instant::now();
        self.path = plan(self.world, &self.known, self.inflate, self.lattice, p);
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }

    /// One period at `p`: sense, and replan on the schedule or when a new box blocks the
    /// path. Whether it replanned.
    pub(crate) fn tick(&mut self, p: [f64; D], period: f64, ms: &mut Vec<f64>) -> bool {
        self.since_plan += period;
        let inflate = self.inflate;
        let blocked = self.sense(p)
            && self.path.as_ref().is_none_or(|w| {
                w.windows(2).any(|s| self.known.iter().any(|o| o.inflated(inflate).hits_segment(s[0], s[1])))
            });
        if blocked || self.since_plan >= self.replan_every {
            self.replan(p, ms);
            self.since_plan = 0.0;
            return true;
        }
        false
    }

    /// The velocity over the next `period` from `p`: along the path at the box speed bound
    /// `speed`, stopping at its end (zero without a path).
    pub(crate) fn velocity(&mut self, p: [f64; D], speed: [f64; D], period: f64) -> [f64; D] {
        let mut vp = [0.0; D];
        if let Some(w) = &mut self.path {
            let gap = |a: [f64; D], b: [f64; D]| norm::<D>(std::array::from_fn(|k| b[k] - a[k]));
            while w.len() > 1 && gap(p, w[1]) < 1e-6 {
                w.remove(0);
            }
            if w.len() > 1 {
                let len = gap(p, w[1]);
                let dir: [f64; D] = std::array::from_fn(|k| (w[1][k] - p[k]) / len);
                let s = (0..D).map(|k| speed[k] / dir[k].abs().max(1e-12)).fold(f64::INFINITY, f64::min);
                let step_len = (s * period).min(len);
                vp = dir.map(|c| c * step_len / period);
            }
        }
        vp
    }
}

/// Median and largest replanning time and mean time to goal of a study (0 where empty).
pub(crate) fn summary(replan_ms: &mut [f64], goal_times: &[f64]) -> (f64, f64, f64) {
    replan_ms.sort_by(f64::total_cmp);
    let median = replan_ms.get(replan_ms.len() / 2).copied().unwrap_or(0.0);
    let max = replan_ms.last().copied().unwrap_or(0.0);
    let mean = if goal_times.is_empty() { 0.0 } else { goal_times.iter().sum::<f64>() / goal_times.len() as f64 };
    (median, max, mean)
}

/// What the car's disturbance does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Disturbance {
    /// The table's worst-case direction, at the disturbance bound.
    Optimal,
    /// Random in the box, redrawn at random times (mean hold 0.5 s).
    Random,
}

/// Settings of a planning study in `D` dimensions (a Dubins car in 2D, a quadrotor in 3D).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldConfig<const D: usize = 2> {
    /// Runs (one random world each).
    pub runs: usize,
    /// Seed.
    pub seed: u64,
    /// The disturbance.
    pub disturbance: Disturbance,
    /// Obstacles per world.
    pub obstacles: usize,
    /// World size (m).
    pub size: [f64; D],
    /// The planner senses obstacles within this distance (m).
    pub sensing: f64,
    /// Lattice spacing of A* (m).
    pub lattice: f64,
    /// Replanning period (s).
    pub replan_every: f64,
    /// Control period (s).
    pub period: f64,
    /// Longest run (s).
    pub max_time: f64,
    /// Added to the level the tracker keeps: obstacles are inflated by `level + margin`
    /// (the Dubins car keeps `teb + margin` and starts with `V(r0) <= teb + margin`).
    pub margin: f64,
}

/// One run of a planning study, for drawing.
#[derive(Clone, Debug, PartialEq)]
pub struct RunTrace<const D: usize = 2> {
    /// The world.
    pub world: Option<World<D>>,
    /// Planner positions every 0.1 s.
    pub planner: Vec<[f64; D]>,
    /// The vehicle's positions every 0.1 s.
    pub vehicle: Vec<[f64; D]>,
    /// Where the vehicle collided, if it did.
    pub collision: Option<[f64; D]>,
}

impl<const D: usize> Default for RunTrace<D> {
    fn default() -> Self {
        Self { world: None, planner: Vec::new(), vehicle: Vec::new(), collision: None }
    }
}

/// What a planning study of a Dubins car or a 5D car measured.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WorldReport {
    /// Runs.
    pub runs: usize,
    /// Runs in which the car hit an obstacle or a wall.
    pub collisions: usize,
    /// Runs whose planner reached its goal.
    pub goals_reached: usize,
    /// Largest car-planner distance over all runs (m).
    pub max_tracking_error: f64,
    /// The table's bound (m).
    pub teb: f64,
    /// The level kept and the obstacles' inflation (m).
    pub level: f64,
    /// Replans done.
    pub replans: usize,
    /// Median and largest replanning time (ms).
    pub replan_ms_median: f64,
    /// See `replan_ms_median`.
    pub replan_ms_max: f64,
    /// Runs whose relative state left the table's grid.
    pub left_table: usize,
    /// Mean time to the goal of the runs that reached it (s).
    pub mean_time_to_goal: f64,
}

impl WorldReport {
    /// Counts one finished run: whether it collided or left the table, its largest tracking
    /// error, and when its planner reached the goal.
    pub(crate) fn add_run(
        &mut self,
        collided: bool,
        left: bool,
        worst: f64,
        reached: Option<f64>,
        goal_times: &mut Vec<f64>,
    ) {
        self.runs += 1;
        self.collisions += usize::from(collided);
        self.left_table += usize::from(left);
        self.max_tracking_error = self.max_tracking_error.max(worst);
        if let Some(t) = reached {
            self.goals_reached += 1;
            goal_times.push(t);
        }
    }
}

/// Why a planning study cannot run.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The table does not fit.
    #[error("{0}")]
    Table(String),
    /// A query failed on a state inside the grid.
    #[error("table query failed: {0}")]
    Query(#[from] QueryError),
    /// No world with a feasible start, goal and path was found.
    #[error(
        "no {size:?} m world with {obstacles} boxes found in 1000 draws whose start and goal keep {clearance:.2} m \
         clear and are connected: use a larger world or fewer boxes"
    )]
    NoWorld {
        /// World size.
        size: Vec<f64>,
        /// Boxes asked for.
        obstacles: usize,
        /// Clearance needed around the start and goal (m).
        clearance: f64,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_and_boxes() {
        let b = Rect { lo: [1.0, 1.0], hi: [2.0, 2.0] };
        assert!(b.hits_segment([0.0, 0.0], [3.0, 3.0]));
        assert!(b.hits_segment([1.5, 0.0], [1.5, 1.0]), "touching the face counts");
        assert!(!b.hits_segment([0.0, 0.0], [3.0, 0.5]));
        assert!(!b.hits_segment([0.0, 2.5], [2.5, 2.5]));
        assert!((b.distance([0.0, 0.0]) - 2f64.sqrt()).abs() < 1e-12 && b.distance([1.5, 1.5]) == 0.0);
    }

    #[test]
    fn worlds_too_small_for_the_clearance_are_refused() {
        assert!(World::random(1, 0, [6.0, 6.0], [2.0; 2]).is_none());
        let w = World::random(1, 3, [24.0, 16.0], [2.0; 2]).unwrap();
        assert!(w.clearance(w.start) >= 2.0 && w.clearance(w.goal) >= 2.0);
    }

    #[test]
    fn planned_paths_keep_the_inflation_clear_of_every_box() {
        for seed in 0..20 {
            let w = World::random(seed, 8, [24.0, 16.0], [2.0; 2]).unwrap();
            let inflate = [1.5, 1.5];
            let Some(path) = plan(&w, &w.obstacles, inflate, 0.2, w.start) else { continue };
            assert_eq!((path[0], *path.last().unwrap()), (w.start, w.goal));
            // Sample every segment finely: each point is at least the inflation (box metric)
            // away from every obstacle.
            for s in path.windows(2) {
                for k in 0..=200 {
                    let t = k as f64 / 200.0;
                    let q = [s[0][0] + t * (s[1][0] - s[0][0]), s[0][1] + t * (s[1][1] - s[0][1])];
                    for o in &w.obstacles {
                        assert!(!o.inflated([1.5 - 1e-9, 1.5 - 1e-9]).contains(q), "seed {seed}: {q:?} in {o:?}");
                    }
                }
            }
        }
    }
}
