//! One FaSTrack planning run (`simulate fastrack --png/--svg`): the world with its obstacles,
//! their inflation by the level kept, the planner's path and the vehicle's; and the tracking
//! error over time against the bound. The quadrotor's room is drawn from above and from the
//! side, its error per axis against each chain's bound.

use super::{Chart, FAMILY, Figure, axes, fail, heading, legend, line, num, swatch};
use plotters::coord::Shift;
use plotters::prelude::*;
use reachtab_studies::world::RunTrace;

const OBSTACLE: RGBColor = RGBColor(90, 90, 90);
const INFLATED: RGBColor = RGBColor(215, 215, 215);
const TUBE: RGBColor = RGBColor(222, 235, 247);
const PLANNER: RGBColor = RGBColor(30, 30, 30);
const VEHICLE: RGBColor = RGBColor(33, 102, 172);
const GOAL: RGBColor = RGBColor(0, 140, 0);
const COLLISION: RGBColor = RGBColor(215, 48, 39);
const AXES: [RGBColor; 3] = [RGBColor(33, 102, 172), RGBColor(230, 120, 0), RGBColor(0, 140, 0)];
/// Seconds between the trace's samples.
const SAMPLE: f64 = 0.1;

/// A map panel of `size` (two axes picked from the world's), equal scales.
fn map<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    size: [f64; 2],
    names: [&str; 2],
) -> anyhow::Result<Chart<'a, DB>> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FAMILY, 15))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(48)
        .build_cartesian_2d(0.0..size[0], 0.0..size[1])
        .map_err(fail)?;
    axes(&mut chart, names[0], names[1], false, 10)?;
    Ok(chart)
}

/// A circle of radius `r` about `c` in data coordinates (exact whatever the axes' scales).
fn disc(c: [f64; 2], r: f64) -> Vec<(f64, f64)> {
    (0..=48)
        .map(|i| i as f64 / 48.0 * std::f64::consts::TAU)
        .map(|a| (c[0] + r * a.cos(), c[1] + r * a.sin()))
        .collect()
}

/// The error-over-time panel: one series per `(name, colour, values)` and one bound line per
/// `(name, colour, value)`.
fn time_plot<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &[(String, RGBColor, Vec<f64>)],
    bounds: &[(String, RGBColor, f64)],
) -> anyhow::Result<()> {
    let n = series.iter().map(|s| s.2.len()).max().unwrap_or(0);
    let end = (n.max(2) - 1) as f64 * SAMPLE;
    let top = series.iter().flat_map(|s| s.2.iter().copied()).chain(bounds.iter().map(|b| b.2)).fold(0.0f64, f64::max);
    let mut chart = ChartBuilder::on(area)
        .caption("tracking error over time", (FAMILY, 15))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..end, 0.0..1.1 * top.max(1e-6))
        .map_err(fail)?;
    axes(&mut chart, "time t [s]", "vehicle - planner distance [m]", true, 10)?;
    for (name, c, v) in bounds {
        chart
            .draw_series(std::iter::once(PathElement::new(vec![(0.0, *v), (end, *v)], c.stroke_width(1))))
            .map_err(fail)?
            .label(format!("{name} = {} m", num(*v)))
            .legend(line(*c, 1));
    }
    for (name, c, v) in series {
        let pts: Vec<(f64, f64)> = v.iter().enumerate().map(|(i, e)| (i as f64 * SAMPLE, *e)).collect();
        chart
            .draw_series(std::iter::once(PathElement::new(pts, c.stroke_width(2))))
            .map_err(fail)?
            .label(name.clone())
            .legend(line(*c, 2));
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight)
}

/// A Dubins car's or the 5D car's run through a planar world.
pub(crate) struct WorldRun<'a> {
    pub(crate) title: String,
    pub(crate) trace: &'a RunTrace,
    /// The level kept: the obstacles' inflation and the tube's radius (m).
    pub(crate) level: f64,
    /// The table's bound (m).
    pub(crate) teb: f64,
}

impl Figure for WorldRun<'_> {
    fn size(&self) -> (u32, u32) {
        (1400, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let t = self.trace;
        let Some(world) = &t.world else { anyhow::bail!("no run traced") };
        let (head, body) = root.split_vertically(64);
        let outcome = if t.collision.is_some() { "collided" } else { "no collision" };
        heading(
            &head,
            &self.title,
            &format!(
                "{} x {} m world, {} boxes; {outcome}",
                num(world.size[0]),
                num(world.size[1]),
                world.obstacles.len()
            ),
        )?;
        let (left, right) = body.split_horizontally(860);
        let mut chart = map(&left, "the world from above", world.size, ["x [m]", "y [m]"])?;
        chart
            .draw_series(t.planner.iter().step_by(2).map(|p| Polygon::new(disc(*p, self.level), TUBE.filled())))
            .map_err(fail)?
            .label(format!("tube: planner ± level {} m", num(self.level)))
            .legend(swatch(TUBE));
        let inflated = world.obstacles.iter().map(|o| {
            let g = o.inflated([self.level, self.level]);
            Rectangle::new([(g.lo[0], g.lo[1]), (g.hi[0], g.hi[1])], INFLATED.filled())
        });
        chart.draw_series(inflated).map_err(fail)?.label("obstacle inflated by the level").legend(swatch(INFLATED));
        let boxes =
            world.obstacles.iter().map(|o| Rectangle::new([(o.lo[0], o.lo[1]), (o.hi[0], o.hi[1])], OBSTACLE.filled()));
        chart.draw_series(boxes).map_err(fail)?.label("obstacle").legend(swatch(OBSTACLE));
        let path = |v: &[[f64; 2]]| v.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>();
        chart
            .draw_series(std::iter::once(PathElement::new(path(&t.planner), PLANNER.stroke_width(2))))
            .map_err(fail)?
            .label("planner")
            .legend(line(PLANNER, 2));
        chart
            .draw_series(std::iter::once(PathElement::new(path(&t.vehicle), VEHICLE.stroke_width(2))))
            .map_err(fail)?
            .label("vehicle")
            .legend(line(VEHICLE, 2));
        if let Some(p) = t.planner.last() {
            chart
                .draw_series(std::iter::once(PathElement::new(disc(*p, self.teb), VEHICLE.stroke_width(1))))
                .map_err(fail)?
                .label(format!("bound teb = {} m around the planner's end", num(self.teb)))
                .legend(|(x, y)| Circle::new((x + 10, y), 6, VEHICLE.stroke_width(1)));
        }
        let pt = |p: [f64; 2]| (p[0], p[1]);
        mark(&mut chart, pt(world.start), pt(world.goal), t.collision.map(pt))?;
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        let err: Vec<f64> = t.planner.iter().zip(&t.vehicle).map(|(p, v)| (v[0] - p[0]).hypot(v[1] - p[1])).collect();
        time_plot(
            &right,
            &[("|vehicle - planner|".into(), VEHICLE, err)],
            &[("level kept".into(), COLLISION, self.level), ("bound teb".into(), PLANNER, self.teb)],
        )
    }
}

/// Start and goal rings, and the collision, if any.
fn mark<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    start: (f64, f64),
    goal: (f64, f64),
    collision: Option<(f64, f64)>,
) -> anyhow::Result<()> {
    chart
        .draw_series(std::iter::once(Circle::new(start, 6, PLANNER.stroke_width(2))))
        .map_err(fail)?
        .label("start")
        .legend(|(x, y)| Circle::new((x + 10, y), 5, PLANNER.stroke_width(2)));
    chart
        .draw_series(std::iter::once(Circle::new(goal, 6, GOAL.stroke_width(2))))
        .map_err(fail)?
        .label("goal")
        .legend(|(x, y)| Circle::new((x + 10, y), 5, GOAL.stroke_width(2)));
    if let Some(q) = collision {
        chart
            .draw_series(std::iter::once(Circle::new(q, 7, COLLISION.filled())))
            .map_err(fail)?
            .label("collision")
            .legend(|(x, y)| Circle::new((x + 10, y), 6, COLLISION.filled()));
    }
    Ok(())
}

/// A quadrotor's run through a 3D room.
pub(crate) struct RoomRun<'a> {
    pub(crate) title: String,
    pub(crate) trace: &'a RunTrace<3>,
    /// The obstacles' inflation per axis: each chain's level plus the margin (m).
    pub(crate) inflate: [f64; 3],
}

impl Figure for RoomRun<'_> {
    fn size(&self) -> (u32, u32) {
        (1400, 720)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let t = self.trace;
        let Some(world) = &t.world else { anyhow::bail!("no run traced") };
        let (head, body) = root.split_vertically(64);
        let outcome = if t.collision.is_some() { "collided" } else { "no collision" };
        let s = world.size;
        heading(
            &head,
            &self.title,
            &format!(
                "{} x {} x {} m room, {} boxes; {outcome}",
                num(s[0]),
                num(s[1]),
                num(s[2]),
                world.obstacles.len()
            ),
        )?;
        let (left, right) = body.split_horizontally(860);
        let top_h = (f64::from(left.dim_in_pixel().1) * s[1] / (s[1] + s[2])).round() as u32;
        let (top, side) = left.split_vertically(top_h.max(120));
        for (area, k, caption) in [(&top, 1usize, "from above (x, y)"), (&side, 2usize, "from the side (x, z)")] {
            let names = ["x [m]", if k == 1 { "y [m]" } else { "z [m]" }];
            let mut chart = map(area, caption, [s[0], s[k]], names)?;
            let pick = |p: [f64; 3]| (p[0], p[k]);
            let depth = if k == 1 { 2 } else { 1 };
            let mut order: Vec<_> = world.obstacles.iter().collect();
            order.sort_by(|a, b| a.hi[depth].total_cmp(&b.hi[depth]));
            let inflated = order.iter().map(|o| {
                let g = o.inflated(self.inflate);
                Rectangle::new([pick(g.lo), pick(g.hi)], INFLATED.filled())
            });
            chart.draw_series(inflated).map_err(fail)?.label("box inflated by the bounds").legend(swatch(INFLATED));
            // Nearer boxes darker, drawn last.
            let boxes = order.iter().map(|o| {
                let g = (150.0 - 90.0 * o.hi[depth] / s[depth]).round() as u8;
                Rectangle::new([pick(o.lo), pick(o.hi)], RGBColor(g, g, g).filled())
            });
            chart.draw_series(boxes).map_err(fail)?.label("box (darker: nearer)").legend(swatch(OBSTACLE));
            let path = |v: &[[f64; 3]]| v.iter().map(|p| pick(*p)).collect::<Vec<_>>();
            chart
                .draw_series(std::iter::once(PathElement::new(path(&t.planner), PLANNER.stroke_width(2))))
                .map_err(fail)?
                .label("planner")
                .legend(line(PLANNER, 2));
            chart
                .draw_series(std::iter::once(PathElement::new(path(&t.vehicle), VEHICLE.stroke_width(2))))
                .map_err(fail)?
                .label("quadrotor")
                .legend(line(VEHICLE, 2));
            mark(&mut chart, pick(world.start), pick(world.goal), t.collision.map(pick))?;
            if k == 1 {
                legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
            }
        }
        let per_axis =
            |k: usize| t.planner.iter().zip(&t.vehicle).map(|(p, v)| (v[k] - p[k]).abs()).collect::<Vec<f64>>();
        let names = ["x", "y", "z"];
        let series: Vec<(String, RGBColor, Vec<f64>)> =
            (0..3).map(|k| (format!("|error| along {}", names[k]), AXES[k], per_axis(k))).collect();
        let bounds: Vec<(String, RGBColor, f64)> =
            (0..3).map(|k| (format!("{} inflation", names[k]), AXES[k], self.inflate[k])).collect();
        time_plot(&right, &series, &bounds)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use reachtab_studies::world::{Aabb, World};

    fn has_all(svg: &str, wants: &[&str]) {
        let texts = crate::picture::svg_texts(svg);
        for want in wants {
            assert!(texts.iter().any(|t| t.contains(want)), "{want:?} in {texts:?}");
        }
    }

    #[test]
    fn a_room_run_has_its_title_both_views_axes_with_units_and_every_series() {
        let world = World::<3> {
            size: [12.0, 8.0, 4.0],
            obstacles: vec![Aabb { lo: [4.0, 2.0, 0.0], hi: [6.0, 4.0, 2.5] }],
            start: [1.0, 1.0, 1.0],
            goal: [11.0, 7.0, 3.0],
        };
        let planner: Vec<[f64; 3]> =
            (0..50).map(|i| [1.0 + 0.2 * i as f64, 1.0 + 0.12 * i as f64, 1.0 + 0.04 * i as f64]).collect();
        let vehicle: Vec<[f64; 3]> = planner.iter().map(|p| [p[0] + 0.05, p[1] - 0.03, p[2] + 0.02]).collect();
        let trace = RunTrace { world: Some(world), planner, vehicle, collision: Some([5.0, 3.0, 1.0]) };
        let fig =
            RoomRun { title: "simulate fastrack: 10D quadrotor".into(), trace: &trace, inflate: [0.3, 0.3, 0.15] };
        let svg = crate::picture::svg(&fig).unwrap();
        has_all(
            &svg,
            &[
                "simulate fastrack: 10D quadrotor",
                "12 x 8 x 4 m room, 1 boxes; collided",
                "from above (x, y)",
                "from the side (x, z)",
                "x [m]",
                "y [m]",
                "z [m]",
                "time t [s]",
                "vehicle - planner distance [m]",
                "box inflated by the bounds",
                "planner",
                "quadrotor",
                "start",
                "goal",
                "collision",
                "|error| along x",
                "|error| along z",
                "z inflation = 0.15 m",
            ],
        );
    }

    #[test]
    fn a_world_run_without_a_trace_is_an_error_not_an_empty_picture() {
        let trace = RunTrace::default();
        let fig = WorldRun { title: "t".into(), trace: &trace, level: 0.5, teb: 0.4 };
        assert!(crate::picture::svg(&fig).unwrap_err().to_string().contains("no run traced"));
    }
}
