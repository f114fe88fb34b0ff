//! The `(p1, p2)` slices of the capture sets C{A,B}, C{A} and C{B} at given speeds and inputs
//! in flight, one titled panel each, with the bad set and, for a closed-loop trial, its
//! trajectory (`inspect --png/--svg` on a capture-set table, `simulate intersection --png/--svg`).

use super::{Chart, FAMILY, Figure, axes, bands, fail, heading, legend, line, num, swatch};
use plotters::coord::Shift;
use plotters::prelude::*;
use reachtab_runtime::capture::{Estimate, Intersection, Timing};
use reachtab_studies::intersection::Trace;

/// Position range of each panel's axes (mm).
const LO: f64 = -3000.0;
const HI: f64 = 1000.0;
/// Cells per axis of each panel's raster.
const CELLS: usize = 400;
const PANEL: u32 = 440;
const HEAD: u32 = 70;
const CAPTURE: RGBColor = RGBColor(244, 180, 170);
const BAD: RGBColor = RGBColor(90, 90, 90);
const OVERRIDE: RGBColor = RGBColor(230, 120, 0);
const DECIDED: RGBColor = RGBColor(33, 102, 172);
const COLLISION: RGBColor = RGBColor(215, 48, 39);

/// Three panels, sampled and ready to draw.
pub(crate) struct CaptureSlices<'t> {
    title: String,
    subtitle: String,
    /// Per estimate: `CELLS x CELLS` membership, row 0 at the top (high p2).
    inside: [Vec<bool>; 3],
    bad: [[f64; 2]; 2],
    trace: Option<&'t Trace>,
    /// Sample time (s).
    dt: f64,
    /// Per sample of the trace: whether its state lies in the capture set of that sample's
    /// estimate (where the override must act).
    in_set: Vec<bool>,
}

/// Height of the time plot under the panels, when a trial is drawn.
const TIME: u32 = 300;

impl<'t> CaptureSlices<'t> {
    /// Samples the three sets at `speeds` `(v1, v2)` and `flight` (inputs in flight).
    pub(crate) fn new(
        name: &str,
        m: &Intersection,
        timing: Timing,
        speeds: [f64; 2],
        flight: &[f64],
        trace: Option<&'t Trace>,
    ) -> Self {
        let cell = (HI - LO) / CELLS as f64;
        let inside = Estimate::ALL.map(|e| {
            let mut v = Vec::with_capacity(CELLS * CELLS);
            for r in 0..CELLS {
                let p2 = HI - (r as f64 + 0.5) * cell;
                for c in 0..CELLS {
                    let p1 = LO + (c as f64 + 0.5) * cell;
                    v.push(m.in_capture_after([p1, speeds[0], p2, speeds[1]], flight, e, timing));
                }
            }
            v
        });
        let flight_text = if flight.is_empty() {
            String::new()
        } else {
            format!(", in flight {} mm/s²", flight.iter().map(|u| num(*u)).collect::<Vec<_>>().join(", "))
        };
        let what = if trace.is_some() { "capture sets and one trial" } else { "capture sets" };
        let delay = flight.len();
        let in_set = trace.map_or_else(Vec::new, |t| {
            t.states
                .iter()
                .zip(&t.estimates)
                .enumerate()
                .map(|(i, (x, e))| {
                    let f = t.in_flight.get(i).map_or(&[][..], |f| &f[..delay.min(f.len())]);
                    m.in_capture_after(*x, f, *e, timing)
                })
                .collect()
        });
        Self {
            title: format!("{name}: {what}, {} timing", timing.name()),
            subtitle: format!(
                "(p1, p2) slices at v1 = {} mm/s, v2 = {} mm/s{flight_text}",
                num(speeds[0]),
                num(speeds[1])
            ),
            inside,
            bad: m.bad(),
            trace,
            dt: m.dt(),
            in_set,
        }
    }
}

impl Figure for CaptureSlices<'_> {
    fn size(&self) -> (u32, u32) {
        (3 * PANEL + 20, PANEL + HEAD + 40 + if self.trace.is_some() { TIME } else { 0 })
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let (head, body) = root.split_vertically(HEAD);
        let (body, time) = body.split_vertically(PANEL + 40);
        if let Some(t) = self.trace {
            self.draw_time(&time, t)?;
        }
        heading(&head, &self.title, &self.subtitle)?;
        let panels = body.split_evenly((1, 3));
        let names = ["C{A,B}: mode not yet known", "C{A}: driver accelerating", "C{B}: driver braking"];
        for (k, area) in panels.iter().enumerate() {
            let mut chart = ChartBuilder::on(area)
                .caption(names[k], (FAMILY, 16))
                .margin(10)
                .x_label_area_size(44)
                .y_label_area_size(64)
                .build_cartesian_2d(LO..HI, LO..HI)
                .map_err(fail)?;
            axes(&mut chart, "p1 [mm]", "p2 [mm]", false, 5)?;
            let (pw, ph) = chart.plotting_area().dim_in_pixel();
            let mut rgb = Vec::with_capacity(pw as usize * ph as usize * 3);
            for py in 0..ph as usize {
                let r = (py * CELLS / ph as usize).min(CELLS - 1);
                for px in 0..pw as usize {
                    let c = (px * CELLS / pw as usize).min(CELLS - 1);
                    let RGBColor(a, b, cc) = if self.inside[k][r * CELLS + c] { CAPTURE } else { WHITE };
                    rgb.extend_from_slice(&[a, b, cc]);
                }
            }
            let image = BitMapElement::with_owned_buffer((LO, HI), (pw, ph), rgb)
                .ok_or_else(|| anyhow::anyhow!("raster size"))?;
            chart.draw_series(std::iter::once(image)).map_err(fail)?;
            // Legend entries for the raster's colour (the raster itself is one image).
            chart
                .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())
                .map_err(fail)?
                .label("capture set")
                .legend(swatch(CAPTURE));
            let [[a1, b1], [a2, b2]] = self.bad;
            chart
                .draw_series(std::iter::once(Rectangle::new([(a1, a2), (b1, b2)], BAD.filled())))
                .map_err(fail)?
                .label("bad set (both in the area)")
                .legend(swatch(BAD));
            if let Some(t) = self.trace {
                self.draw_trace(&mut chart, t)?;
            }
            legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        }
        Ok(())
    }
}

impl CaptureSlices<'_> {
    /// Both positions over time, the bad set's interval on each path, the samples whose state
    /// lies in the capture set of the current estimate, and the override intervals.
    fn draw_time<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, t: &Trace) -> anyhow::Result<()> {
        let n = t.states.len();
        let end = (n.max(2) - 1) as f64 * self.dt;
        let mut chart = ChartBuilder::on(area)
            .caption("positions over time", (FAMILY, 16))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..end, LO..HI)
            .map_err(fail)?;
        axes(&mut chart, "time t [s]", "position [mm]", true, 10)?;
        let over = RGBColor(250, 220, 190);
        chart
            .draw_series(bands(&t.overridden, self.dt, (LO, HI), over))
            .map_err(fail)?
            .label("override acting")
            .legend(swatch(over));
        let [[a1, b1], [a2, b2]] = self.bad;
        let area_band = RGBColor(200, 200, 200);
        chart
            .draw_series([
                Rectangle::new([(0.0, a1), (end, b1)], area_band.mix(0.6).filled()),
                Rectangle::new([(0.0, a2), (end, b2)], area_band.mix(0.6).filled()),
            ])
            .map_err(fail)?
            .label("the conflict area on each path")
            .legend(swatch(area_band));
        let path = |k: usize| t.states.iter().enumerate().map(|(i, x)| (i as f64 * self.dt, x[k])).collect::<Vec<_>>();
        chart
            .draw_series(std::iter::once(PathElement::new(path(0), BLACK.stroke_width(2))))
            .map_err(fail)?
            .label("p1, vehicle 1 (controlled)")
            .legend(line(BLACK, 2));
        chart
            .draw_series(std::iter::once(PathElement::new(path(2), DECIDED.stroke_width(2))))
            .map_err(fail)?
            .label("p2, vehicle 2 (human)")
            .legend(line(DECIDED, 2));
        // Present only where the override let the state in (the paper's rule; never the exact one).
        if self.in_set.iter().any(|&f| f) {
            let inside = t
                .states
                .iter()
                .zip(&self.in_set)
                .enumerate()
                .filter(|(_, (_, f))| **f)
                .map(|(i, (x, _))| Circle::new((i as f64 * self.dt, x[0]), 3, COLLISION.filled()));
            chart
                .draw_series(inside)
                .map_err(fail)?
                .label("p1 where the state is in the capture set of its estimate")
                .legend(|(x, y)| Circle::new((x + 9, y), 4, COLLISION.filled()));
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    }

    fn draw_trace<DB: DrawingBackend>(&self, chart: &mut Chart<'_, DB>, t: &Trace) -> anyhow::Result<()> {
        let segments = |over: bool| {
            t.states
                .windows(2)
                .enumerate()
                .filter(move |(s, _)| t.overridden.get(*s).copied().unwrap_or(false) == over)
                .map(move |(_, pair)| {
                    PathElement::new(
                        vec![(pair[0][0], pair[0][2]), (pair[1][0], pair[1][2])],
                        if over { OVERRIDE } else { BLACK }.stroke_width(2),
                    )
                })
        };
        chart.draw_series(segments(false)).map_err(fail)?.label("trial, nominal input").legend(line(BLACK, 2));
        chart.draw_series(segments(true)).map_err(fail)?.label("trial, override").legend(line(OVERRIDE, 2));
        if let Some(first) = t.states.first() {
            chart
                .draw_series(std::iter::once(Circle::new((first[0], first[2]), 6, BLACK.stroke_width(2))))
                .map_err(fail)?
                .label("start")
                .legend(|(x, y)| Circle::new((x + 9, y), 5, BLACK.stroke_width(2)));
        }
        if let Some(s) = t.estimates.iter().position(|&e| e != Estimate::AB) {
            let p = (t.states[s][0], t.states[s][2]);
            chart
                .draw_series(std::iter::once(Circle::new(p, 5, DECIDED.filled())))
                .map_err(fail)?
                .label("mode estimated")
                .legend(|(x, y)| Circle::new((x + 9, y), 5, DECIDED.filled()));
        }
        if let Some(q) = t.collision {
            chart
                .draw_series(std::iter::once(Circle::new((q[0], q[1]), 7, COLLISION.filled())))
                .map_err(fail)?
                .label("collision")
                .legend(|(x, y)| Circle::new((x + 9, y), 6, COLLISION.filled()));
        }
        Ok(())
    }
}
