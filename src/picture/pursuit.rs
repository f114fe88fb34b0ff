//! One pursuit–evasion trial (`simulate pursuit-evasion --png/--svg`): the two cars' paths
//! around the reference oval, and the table's V along the trial against the supervisor's
//! thresholds α1 and α2, with the avoidance intervals shaded.

use super::{FAMILY, Figure, axes, bands, fail, heading, legend, line, num, swatch};
use plotters::coord::Shift;
use plotters::prelude::*;
use reachtab_studies::pursuit_evasion::{StudyConfig, TrialTrace};

const W: u32 = 1280;
const H: u32 = 600;
const HEAD: u32 = 64;
const OVAL: RGBColor = RGBColor(170, 170, 170);
const EVADER: RGBColor = RGBColor(33, 102, 172);
const AVOID: RGBColor = RGBColor(215, 48, 39);
const PURSUER: RGBColor = RGBColor(30, 30, 30);
const SHADE: RGBColor = RGBColor(250, 215, 205);

/// A trial ready to draw.
pub(crate) struct PursuitTrial<'a> {
    pub(crate) title: String,
    pub(crate) trace: &'a TrialTrace,
    pub(crate) cfg: &'a StudyConfig,
}

impl Figure for PursuitTrial<'_> {
    fn size(&self) -> (u32, u32) {
        (W, H)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let t = self.trace;
        let (head, body) = root.split_vertically(HEAD);
        let sub = format!(
            "{} s, {} ticks of {} ms; {}",
            num(t.period * t.avoid.len() as f64),
            t.avoid.len(),
            num(1000.0 * t.period),
            if t.collided { "ended in a collision" } else { "no collision" }
        );
        heading(&head, &self.title, &sub)?;
        let (map, plot) = body.split_horizontally(W / 2);
        self.draw_map(&map)?;
        self.draw_value(&plot)
    }
}

impl PursuitTrial<'_> {
    fn draw_map<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let (t, cfg) = (self.trace, self.cfg);
        let o = &cfg.oval;
        let mut lo = [o.center[0] - o.semi_axes[0], o.center[1] - o.semi_axes[1]];
        let mut hi = [o.center[0] + o.semi_axes[0], o.center[1] + o.semi_axes[1]];
        for p in t.evader.iter().chain(&t.pursuer) {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        // Equal scales on both axes, with a margin.
        let (cx, cy) = (0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]));
        let half = 0.5 * (hi[0] - lo[0]).max(hi[1] - lo[1]) + 0.1;
        let mut chart = ChartBuilder::on(area)
            .caption("paths (x, y)", (FAMILY, 16))
            .margin(10)
            .x_label_area_size(44)
            .y_label_area_size(60)
            .build_cartesian_2d(cx - half..cx + half, cy - half..cy + half)
            .map_err(fail)?;
        axes(&mut chart, "x [m]", "y [m]", true, 10)?;
        let oval: Vec<(f64, f64)> =
            (0..=400).map(|i| o.point(i as f64 / 400.0 * std::f64::consts::TAU)).map(|p| (p[0], p[1])).collect();
        chart
            .draw_series(std::iter::once(PathElement::new(oval, OVAL.stroke_width(3))))
            .map_err(fail)?
            .label("reference oval")
            .legend(line(OVAL, 3));
        let pursuer: Vec<(f64, f64)> = t.pursuer.iter().map(|p| (p[0], p[1])).collect();
        chart
            .draw_series(std::iter::once(PathElement::new(pursuer, PURSUER.stroke_width(2))))
            .map_err(fail)?
            .label("pursuer")
            .legend(line(PURSUER, 2));
        let segments = |avoid: bool| {
            t.evader
                .windows(2)
                .enumerate()
                .filter(move |(i, _)| t.avoid.get(*i).copied().unwrap_or(false) == avoid)
                .map(move |(_, w)| {
                    let (c, width) = if avoid { (AVOID, 4) } else { (EVADER, 2) };
                    PathElement::new(vec![(w[0][0], w[0][1]), (w[1][0], w[1][1])], c.stroke_width(width))
                })
        };
        chart.draw_series(segments(false)).map_err(fail)?.label("evader, tracking (MPC)").legend(line(EVADER, 2));
        chart.draw_series(segments(true)).map_err(fail)?.label("evader, avoiding").legend(line(AVOID, 4));
        if let (Some(e), Some(p)) = (t.evader.first(), t.pursuer.first()) {
            chart
                .draw_series([
                    Circle::new((e[0], e[1]), 7, EVADER.stroke_width(2)),
                    Circle::new((p[0], p[1]), 7, PURSUER.stroke_width(2)),
                ])
                .map_err(fail)?
                .label("starts")
                .legend(|(x, y)| Circle::new((x + 10, y), 6, BLACK.stroke_width(2)));
        }
        if t.collided
            && let Some(e) = t.evader.last()
        {
            chart
                .draw_series(std::iter::once(Circle::new((e[0], e[1]), 8, AVOID.filled())))
                .map_err(fail)?
                .label("collision")
                .legend(|(x, y)| Circle::new((x + 10, y), 6, AVOID.filled()));
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    }

    fn draw_value<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let (t, cfg) = (self.trace, self.cfg);
        let times: Vec<f64> = (0..t.value.len()).map(|i| i as f64 * t.period).collect();
        let end = times.last().copied().unwrap_or(0.0) + t.period;
        let finite = t.value.iter().copied().filter(|v| v.is_finite());
        let (vmin, vmax) = finite.fold((cfg.alpha1.min(0.0), cfg.alpha2), |(a, b), v| (a.min(v), b.max(v)));
        let pad = 0.05 * (vmax - vmin).max(1e-6);
        let (y0, y1) = (vmin - pad, vmax + pad);
        let mut chart = ChartBuilder::on(area)
            .caption("V along the trial", (FAMILY, 16))
            .margin(10)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..end, y0..y1)
            .map_err(fail)?;
        axes(&mut chart, "time t [s]", "V at the relative state [m]", true, 10)?;
        // Avoidance intervals: one band per run of ticks in avoidance.
        chart
            .draw_series(bands(&t.avoid, t.period, (y0, y1), SHADE))
            .map_err(fail)?
            .label("evader avoiding")
            .legend(swatch(SHADE));
        for (alpha, name, colour) in
            [(cfg.alpha1, "α1 (enter avoidance)", AVOID), (cfg.alpha2, "α2 (leave avoidance)", EVADER)]
        {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(0.0, alpha), (end, alpha)],
                    colour.stroke_width(1),
                )))
                .map_err(fail)?
                .label(format!("{name} = {} m", num(alpha)))
                .legend(line(colour, 1));
        }
        chart
            .draw_series(std::iter::once(PathElement::new(vec![(0.0, 0.0), (end, 0.0)], BLACK.stroke_width(1))))
            .map_err(fail)?
            .label("V = 0: capture unavoidable")
            .legend(line(BLACK, 1));
        // V, broken where the state leaves the grid (NaN: the pursuer is far).
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for (x, v) in times.iter().zip(&t.value) {
            if v.is_finite() {
                if let Some(r) = runs.last_mut() {
                    r.push((*x, *v));
                }
            } else if runs.last().is_some_and(|r| !r.is_empty()) {
                runs.push(Vec::new());
            }
        }
        chart
            .draw_series(
                runs.into_iter().filter(|r| !r.is_empty()).map(|r| PathElement::new(r, PURSUER.stroke_width(2))),
            )
            .map_err(fail)?
            .label("V (gaps: beyond the grid, far)")
            .legend(line(PURSUER, 2));
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    }
}
