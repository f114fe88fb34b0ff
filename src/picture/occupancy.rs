//! An occupancy table over time (`inspect --png`, `simulate occupancy --png`): every
//! interval's polygon on the road, the reference path, the road's edges and lanes, the
//! oncoming car's occupancy at whole seconds and, from a simulation, sampled paths.

use super::{Figure, axes, fail, heading, legend, line, swatch};
use plotters::coord::Shift;
use plotters::prelude::*;
use reachtab_runtime::Table;
use reachtab_runtime::occupancy::{OccupancyTable, Oncoming};

const OCC: RGBColor = RGBColor(31, 119, 180);
const MARK: RGBColor = RGBColor(8, 48, 107);
const OTHER: RGBColor = RGBColor(214, 39, 40);
const RUN: RGBColor = RGBColor(90, 90, 90);

/// The figure.
pub(crate) struct OccupancyFigure {
    title: String,
    subtitle: String,
    polygons: Vec<Vec<(f64, f64)>>,
    /// Intervals ending at a whole second.
    marks: Vec<usize>,
    reference: Vec<(f64, f64)>,
    road: Option<(f64, f64)>,
    lane: Option<(f64, f64)>,
    other: Option<Oncoming>,
    step: f64,
    runs: Vec<Vec<(f64, f64)>>,
}

/// The scene's oncoming car from the table's scalars (`None` when they are absent).
pub(crate) fn oncoming(table: &Table<'_>) -> Option<Oncoming> {
    let s = |n: &str| table.scalar(n);
    let accel = s("oncoming_accel")?;
    Some(Oncoming {
        lane_y: (s("oncoming_lane_lo")?, s("oncoming_lane_hi")?),
        direction: -1.0,
        position: (s("oncoming_pos_lo")?, s("oncoming_pos_hi")?),
        speed: (s("oncoming_speed_lo")?, s("oncoming_speed_hi")?),
        accel: (-accel, accel),
        speed_max: s("oncoming_speed_max")?,
        length: s("oncoming_length")?,
    })
}

impl OccupancyFigure {
    /// From a table; `runs` are sampled paths `(s_x, s_y)` to draw over it.
    pub(crate) fn from_table(
        name: &str,
        table: &Table<'_>,
        t: &OccupancyTable<'_>,
        runs: Vec<Vec<(f64, f64)>>,
    ) -> Self {
        let polygons: Vec<Vec<(f64, f64)>> = (0..t.intervals())
            .filter_map(|k| t.polygon(k))
            .map(|p| p.vertices().iter().map(|v| (f64::from(v[0]), f64::from(v[1]))).collect())
            .collect();
        let step = t.params().r;
        let marks = (0..t.intervals())
            .filter(|&k| {
                let e = (k + 1) as f64 * step;
                (e - e.round()).abs() < 1e-9
            })
            .collect();
        let road = table.scalar("road_lo").zip(table.scalar("road_hi"));
        let lane = table.scalar("oncoming_lane_lo").zip(table.scalar("oncoming_lane_hi"));
        let n = runs.len();
        Self {
            title: format!("{name}: occupancy of the controlled vehicle"),
            subtitle: format!(
                "{} intervals of {} s; shaded: every interval's polygon, outlined at whole seconds; initial set and noise of the table{}",
                t.intervals(),
                step,
                if n > 0 { format!("; {n} simulated runs") } else { String::new() }
            ),
            polygons,
            marks,
            reference: t.reference().iter().map(|r| (r[1], r[2])).collect(),
            road,
            lane,
            other: oncoming(table),
            step,
            runs,
        }
    }
}

impl Figure for OccupancyFigure {
    fn size(&self) -> (u32, u32) {
        (1400, 560)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let (head, body) = root.split_vertically(64);
        heading(&head, &self.title, &self.subtitle)?;
        let pts = self.polygons.iter().flatten().chain(self.reference.iter());
        let (mut x0, mut x1, mut y0, mut y1) = pts
            .fold((f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY), |(a, b, c, d), &(x, y)| {
                (a.min(x), b.max(x), c.min(y), d.max(y))
            });
        if let Some((lo, hi)) = self.road {
            y0 = y0.min(lo);
            y1 = y1.max(hi);
        }
        if !(x0.is_finite() && x1 > x0 && y1 > y0) {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        let end = self.polygons.len() as f64 * self.step;
        let other_boxes: Vec<(f64, [f64; 4])> = match self.other {
            Some(o) => (1..=end.floor() as usize)
                .filter_map(|s| {
                    let t = s as f64;
                    o.occupancy(t - self.step, t).ok().map(|r| (t, [r.x_lo, r.x_hi, r.y_lo, r.y_hi]))
                })
                .filter(|(_, r)| r[0] < x1 + 20.0)
                .collect(),
            None => Vec::new(),
        };
        for (_, r) in &other_boxes {
            x1 = x1.max(r[1].min(x1 + 20.0));
        }
        let pad = 0.03 * (x1 - x0);
        let mut chart = ChartBuilder::on(&body)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(x0 - pad..x1 + pad, y0 - 0.5..y1 + 0.5)
            .map_err(fail)?;
        axes(&mut chart, "along the road s_x [m]", "lateral s_y [m]", false, 12)?;
        if let Some((lo, hi)) = self.road {
            for y in [lo, hi] {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(x0 - pad, y), (x1 + pad, y)],
                        BLACK.stroke_width(2),
                    )))
                    .map_err(fail)?;
            }
        }
        if let Some((lo, _)) = self.lane {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(x0 - pad, lo), (x1 + pad, lo)],
                    10,
                    8,
                    RGBColor(150, 150, 150).into(),
                ))
                .map_err(fail)?;
        }
        chart
            .draw_series(self.polygons.iter().map(|p| Polygon::new(p.clone(), OCC.mix(0.06).filled())))
            .map_err(fail)?
            .label("occupancy (every interval)")
            .legend(swatch(RGBColor(190, 214, 235)));
        chart
            .draw_series(self.marks.iter().filter_map(|&k| self.polygons.get(k)).map(|p| {
                let mut q = p.clone();
                q.extend(p.first());
                PathElement::new(q, MARK.stroke_width(2))
            }))
            .map_err(fail)?
            .label("occupancy at t = 1, 2, ... s")
            .legend(line(MARK, 2));
        for r in &self.runs {
            chart
                .draw_series(std::iter::once(PathElement::new(r.clone(), RUN.mix(0.5).stroke_width(1))))
                .map_err(fail)?;
        }
        if !self.runs.is_empty() {
            chart
                .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                .map_err(fail)?
                .label("simulated centre paths")
                .legend(line(RUN, 1));
        }
        chart
            .draw_series(std::iter::once(PathElement::new(self.reference.clone(), BLACK.stroke_width(2))))
            .map_err(fail)?
            .label("reference path")
            .legend(line(BLACK, 2));
        if !other_boxes.is_empty() {
            chart
                .draw_series(
                    other_boxes
                        .iter()
                        .map(|(_, r)| Rectangle::new([(r[0], r[2]), (r[1], r[3])], OTHER.stroke_width(2))),
                )
                .map_err(fail)?
                .label("oncoming car's occupancy at t = 1, 2, ... s")
                .legend(line(OTHER, 2));
        }
        legend(&mut chart, SeriesLabelPosition::LowerLeft)?;
        Ok(())
    }
}
