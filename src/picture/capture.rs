//! The `(p1, p2)` slices of the capture sets C{A,B}, C{A} and C{B} at given speeds and inputs
//! in flight, one titled panel each, with the bad set and, for a closed-loop trial, its
//! trajectory (`inspect --png/--svg` on a capture-set table, `simulate intersection --png/--svg`).

use super::{FAMILY, Figure, fail, num};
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
}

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
        }
    }
}

impl Figure for CaptureSlices<'_> {
    fn size(&self) -> (u32, u32) {
        (3 * PANEL + 20, PANEL + HEAD + 40)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let (head, body) = root.split_vertically(HEAD);
        head.draw_text(&self.title, &(FAMILY, 20).into_font().color(&BLACK), (16, 10)).map_err(fail)?;
        head.draw_text(&self.subtitle, &(FAMILY, 14).into_font().color(&RGBColor(70, 70, 70)), (16, 40))
            .map_err(fail)?;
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
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("p1 [mm]")
                .y_desc("p2 [mm]")
                .x_labels(5)
                .y_labels(5)
                .x_label_formatter(&|v| num(*v))
                .y_label_formatter(&|v| num(*v))
                .label_style((FAMILY, 12))
                .axis_desc_style((FAMILY, 14))
                .draw()
                .map_err(fail)?;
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
            let swatch =
                |c: RGBColor| move |(x, y): (i32, i32)| Rectangle::new([(x, y - 6), (x + 18, y + 6)], c.filled());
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
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FAMILY, 12))
                .draw()
                .map_err(fail)?;
        }
        Ok(())
    }
}

type Chart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

impl CaptureSlices<'_> {
    fn draw_trace<DB: DrawingBackend>(&self, chart: &mut Chart<'_, DB>, t: &Trace) -> anyhow::Result<()> {
        let line =
            |c: RGBColor| move |(x, y): (i32, i32)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2));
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
        chart.draw_series(segments(false)).map_err(fail)?.label("trial, nominal input").legend(line(BLACK));
        chart.draw_series(segments(true)).map_err(fail)?.label("trial, override").legend(line(OVERRIDE));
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
