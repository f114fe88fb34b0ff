//! An occupancy table's state sets (`inspect --png-states`, `simulate occupancy
//! --png-states`), the paper's Fig. 6: every interval's stored zonotope projected onto
//! (β, ψ), (ψ', v) and (s_x, s_y), the initial set and, from a simulation, sampled runs.

use super::{Figure, axes, fail, heading, legend, line, swatch};
use plotters::coord::Shift;
use plotters::prelude::*;
use reachtab_precompute::reach::Zonotope;
use reachtab_runtime::occupancy::OccupancyTable;

const SET: RGBColor = RGBColor(31, 119, 180);
const MARK: RGBColor = RGBColor(8, 48, 107);
const INITIAL: RGBColor = RGBColor(230, 120, 20);

/// The three projections: state indices and axis labels.
const PANELS: [(usize, usize, &str, &str); 3] = [
    (0, 1, "slip angle β [rad]", "heading ψ [rad]"),
    (2, 3, "yaw rate ψ' [rad/s]", "speed v [m/s]"),
    (4, 5, "along the road s_x [m]", "lateral s_y [m]"),
];

/// One panel: the projected sets, their marks, the initial box and the runs.
struct Panel {
    sets: Vec<Vec<(f64, f64)>>,
    initial: [(f64, f64); 2],
    runs: Vec<Vec<(f64, f64)>>,
}

/// The figure.
pub(crate) struct StatesFigure {
    title: String,
    subtitle: String,
    panels: Vec<Panel>,
    /// Intervals ending at a whole second.
    marks: Vec<usize>,
}

impl StatesFigure {
    /// From a table; `runs` are sampled runs' states, one per interval end, to draw over it.
    pub(crate) fn from_table(name: &str, t: &OccupancyTable<'_>, runs: &[Vec<[f64; 6]>]) -> anyhow::Result<Self> {
        let params = t.params();
        let step = params.r;
        let mut panels = Vec::with_capacity(PANELS.len());
        for &(i, j, _, _) in &PANELS {
            let mut sets = Vec::with_capacity(t.intervals());
            for k in 0..t.intervals() {
                let (c, g) = t.zonotope(k).ok_or_else(|| anyhow::anyhow!("interval {k} has no zonotope"))?;
                let centre = nalgebra::DVector::from_row_slice(&[c[i], c[j]]);
                let gens = nalgebra::DMatrix::from_fn(2, g.len(), |r, col| g[col][if r == 0 { i } else { j }]);
                let z = Zonotope::new(centre, gens).map_err(|e| anyhow::anyhow!("interval {k}: {e}"))?;
                let poly = z.polygon().map_err(|e| anyhow::anyhow!("interval {k}: {e}"))?;
                sets.push(poly.iter().map(|p| (p[0], p[1])).collect());
            }
            let initial = [(params.initial_lo[i], params.initial_lo[j]), (params.initial_hi[i], params.initial_hi[j])];
            let runs = runs.iter().map(|r| r.iter().map(|x| (x[i], x[j])).collect()).collect();
            panels.push(Panel { sets, initial, runs });
        }
        let marks = (0..t.intervals())
            .filter(|&k| {
                let e = (k + 1) as f64 * step;
                (e - e.round()).abs() < 1e-9
            })
            .collect();
        Ok(Self {
            title: format!("{name}: reachable states of the controlled vehicle"),
            subtitle: format!(
                "{} intervals of {step} s; shaded: every interval's stored zonotope, outlined at whole seconds{}",
                t.intervals(),
                if runs.is_empty() { String::new() } else { format!("; {} simulated runs", runs.len()) }
            ),
            panels,
            marks,
        })
    }
}

impl Figure for StatesFigure {
    fn size(&self) -> (u32, u32) {
        (1500, 560)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let (head, body) = root.split_vertically(64);
        heading(&head, &self.title, &self.subtitle)?;
        let areas = body.split_evenly((1, self.panels.len()));
        for (n, (p, (area, &(_, _, xl, yl)))) in self.panels.iter().zip(areas.iter().zip(&PANELS)).enumerate() {
            let last = self.panels.len() - 1 - n;
            let pts = p.sets.iter().flatten().chain(p.runs.iter().flatten()).chain(p.initial.iter());
            let (mut x0, mut x1, mut y0, mut y1) = pts
                .fold((f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY), |(a, b, c, d), &(x, y)| {
                    (a.min(x), b.max(x), c.min(y), d.max(y))
                });
            if !(x0.is_finite() && x1 > x0 && y1 > y0) {
                (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
            }
            let (px, py) = (0.04 * (x1 - x0), 0.06 * (y1 - y0));
            let mut chart = ChartBuilder::on(area)
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(x0 - px..x1 + px, y0 - py..y1 + py)
                .map_err(fail)?;
            axes(&mut chart, xl, yl, false, 8)?;
            chart
                .draw_series(p.sets.iter().map(|s| Polygon::new(s.clone(), SET.mix(0.06).filled())))
                .map_err(fail)?
                .label("reachable set (every interval)")
                .legend(swatch(RGBColor(190, 214, 235)));
            chart
                .draw_series(self.marks.iter().filter_map(|&k| p.sets.get(k)).map(|s| {
                    let mut q = s.clone();
                    q.extend(s.first());
                    PathElement::new(q, MARK.stroke_width(1))
                }))
                .map_err(fail)?
                .label("at t = 1, 2, ... s")
                .legend(line(MARK, 1));
            for r in &p.runs {
                chart
                    .draw_series(std::iter::once(PathElement::new(r.clone(), BLACK.mix(0.6).stroke_width(1))))
                    .map_err(fail)?;
            }
            if !p.runs.is_empty() {
                chart
                    .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                    .map_err(fail)?
                    .label("simulated runs")
                    .legend(line(BLACK, 1));
            }
            let [(a, b), (c, d)] = p.initial;
            chart
                .draw_series(std::iter::once(Rectangle::new([(a, b), (c, d)], INITIAL.stroke_width(3))))
                .map_err(fail)?
                .label("initial set")
                .legend(line(INITIAL, 3));
            // The (s_x, s_y) panel's upper right is empty once the swerve is back in its lane.
            if last == 0 {
                legend(&mut chart, SeriesLabelPosition::UpperRight)?;
            }
        }
        Ok(())
    }
}
