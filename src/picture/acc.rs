//! One ACC run over time (`simulate acc --png`): speeds, the gap with `d_safe`, the host's
//! acceleration and jerk, the emergency's intervals shaded in every panel.

use super::{FAMILY, Figure, axes, bands, fail, heading, legend, line, swatch};
use plotters::coord::Shift;
use plotters::prelude::*;
use reachtab_studies::acc::{DT, Trace};

const LEAD: RGBColor = RGBColor(120, 120, 120);
const HOST: RGBColor = RGBColor(31, 119, 180);
const SAFE: RGBColor = RGBColor(214, 39, 40);
const EMERGENCY: RGBColor = RGBColor(250, 215, 180);

/// The figure of one run.
pub(crate) struct AccRun<'a> {
    pub(crate) title: String,
    pub(crate) subtitle: String,
    pub(crate) trace: &'a Trace,
}

impl Figure for AccRun<'_> {
    fn size(&self) -> (u32, u32) {
        (1100, 1200)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let (head, body) = root.split_vertically(64);
        heading(&head, &self.title, &self.subtitle)?;
        let panels = body.split_evenly((4, 1));
        let t = self.trace;
        let end = (t.t.len().max(2) - 1) as f64 * DT;
        let span = |vs: &[&[f64]]| {
            let (lo, hi) = vs
                .iter()
                .flat_map(|v| v.iter())
                .filter(|v| v.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
            if lo.is_finite() && hi > lo {
                let pad = 0.05 * (hi - lo);
                (lo - pad, hi + pad)
            } else {
                (lo.min(0.0) - 1.0, hi.max(0.0) + 1.0)
            }
        };
        let series = |v: &[f64]| -> Vec<(f64, f64)> {
            t.t.iter().zip(v).filter(|(_, y)| y.is_finite()).map(|(x, y)| (*x, *y)).collect()
        };
        type Panel<'b> = (&'b str, &'b str, Vec<(&'b [f64], RGBColor, &'b str)>);
        let spec: [Panel<'_>; 4] = [
            ("speeds", "speed [m/s]", vec![(&t.v_lead, LEAD, "leader (NGSIM)"), (&t.v_host, HOST, "host")]),
            ("gap and safe distance", "distance [m]", vec![(&t.gap, HOST, "gap"), (&t.d_safe, SAFE, "d_safe")]),
            ("host acceleration", "acceleration [m/s²]", vec![(&t.a_host, HOST, "host acceleration")]),
            ("host jerk", "jerk [m/s³]", vec![(&t.jerk, HOST, "host jerk, per step")]),
        ];
        for (area, (caption, ylab, lines)) in panels.iter().zip(spec) {
            let vs: Vec<&[f64]> = lines.iter().map(|(v, _, _)| *v).collect();
            let (lo, hi) = span(&vs);
            let mut chart = ChartBuilder::on(area)
                .caption(caption, (FAMILY, 16))
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(64)
                .build_cartesian_2d(0.0..end, lo..hi)
                .map_err(fail)?;
            axes(&mut chart, "time t [s]", ylab, true, 10)?;
            chart
                .draw_series(bands(&t.emergency, DT, (lo, hi), EMERGENCY))
                .map_err(fail)?
                .label("emergency braking engaged")
                .legend(swatch(EMERGENCY));
            for (v, colour, label) in lines {
                chart
                    .draw_series(std::iter::once(PathElement::new(series(v), colour.stroke_width(2))))
                    .map_err(fail)?
                    .label(label)
                    .legend(line(colour, 2));
            }
            legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    }
}
