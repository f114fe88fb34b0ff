//! A 2D slice of a value table (`inspect --png/--svg`). Each pixel is the runtime's own
//! interpolated value (the controller's view of the table), coloured on a diverging scale
//! about the drawn level: blue below it (darker deeper), white at it, red above; the level's
//! contour in black (marching squares on the sampled values). A colour bar maps colours to
//! values with the level marked.

use super::{FAMILY, Figure, Slice, axes, fail, heading, legend, num};
use crate::labels::Label;
use anyhow::{Context, bail};
use plotters::coord::Shift;
use plotters::prelude::*;
use reachtab_runtime::{Table, ValueTable};

/// Figure size (pixels).
const W: u32 = 900;
const H: u32 = 680;
/// Samples of the slice along each axis for the raster and the contour.
const RASTER: usize = 480;
/// Colour of V far below the level, and far above.
const BELOW: [u8; 3] = [33, 102, 172];
const ABOVE: [u8; 3] = [178, 24, 43];

/// A slice, sampled and ready to draw.
pub(crate) struct ValueSlice {
    title: String,
    subtitle: String,
    x: Label,
    y: Label,
    range: [(f64, f64); 2],
    /// `RASTER x RASTER` values, row 0 at the top (high y).
    values: Vec<f32>,
    level: f32,
    vmin: f32,
    vmax: f32,
}

impl ValueSlice {
    /// Samples `slice` of `table` (named `name`) for a picture of `level`.
    pub(crate) fn new(table: &Table<'_>, name: &str, slice: &Slice, level: f32) -> anyhow::Result<Self> {
        macro_rules! by_dim {
            ($($d:literal)*) => {
                match table.axes().len() {
                    $($d => Self::sample::<$d>(table, name, slice, level),)*
                    d => bail!("pictures support tables of 2 to 8 axes, not {d}"),
                }
            };
        }
        by_dim!(2 3 4 5 6 7 8)
    }

    fn sample<const D: usize>(table: &Table<'_>, name: &str, slice: &Slice, level: f32) -> anyhow::Result<Self> {
        let view = ValueTable::<D>::new(table).context("cannot draw this table")?;
        let labels = crate::labels::axis_labels(table);
        let axes = table.axes();
        let (ax, ay) = slice.axes;
        // Non-periodic axes include hi; periodic ones stop a cell short of it.
        let extent = |k: usize| {
            let a = &axes[k];
            (a.lo, if a.periodic { a.hi - a.spacing() } else { a.hi })
        };
        let mut state = [0.0f32; D];
        let mut fixed = Vec::new();
        for (k, s) in state.iter_mut().enumerate() {
            if k == ax || k == ay {
                continue;
            }
            let (lo, hi) = extent(k);
            let v = slice.at.iter().find(|(a, _)| *a == k).map_or(0.5 * (lo + hi), |(_, v)| *v);
            *s = v as f32;
            fixed.push(format!("{} = {}", labels[k].name, num(v)));
        }
        let ((x0, x1), (y0, y1)) = (extent(ax), extent(ay));
        let mut values = vec![f32::NAN; RASTER * RASTER];
        for (r, row) in values.chunks_mut(RASTER).enumerate() {
            let y = y1 - (y1 - y0) * r as f64 / (RASTER - 1) as f64;
            for (c, v) in row.iter_mut().enumerate() {
                let x = x0 + (x1 - x0) * c as f64 / (RASTER - 1) as f64;
                let mut s = state;
                s[ax] = x as f32;
                s[ay] = y as f32;
                *v = view.value(&s).with_context(|| format!("value at {s:?}"))?;
            }
        }
        let (vmin, vmax) = values.iter().fold((level, level), |(a, b), &v| (a.min(v), b.max(v)));
        let kind = match table.kind() {
            reachtab_runtime::TableKind::TrackingErrorBound => "tracking-error bound",
            _ => "value function",
        };
        let at = if fixed.is_empty() { String::new() } else { format!(" at {}", fixed.join(", ")) };
        Ok(Self {
            title: format!("{name}: {kind}, slice{at}"),
            subtitle: format!("V from the runtime's interpolation; black: the level V = {}", num(f64::from(level))),
            x: labels[ax].clone(),
            y: labels[ay].clone(),
            range: [(x0, x1), (y0, y1)],
            values,
            level,
            vmin,
            vmax,
        })
    }

    /// The colour of `v`: diverging about the level, scaled to the slice's range each side.
    fn colour(&self, v: f32) -> [u8; 3] {
        let d = v - self.level;
        if d <= 0.0 {
            let t = if self.vmin < self.level { (d / (self.vmin - self.level)).clamp(0.0, 1.0) } else { 0.0 };
            mix([255, 255, 255], BELOW, t)
        } else {
            let t = if self.vmax > self.level { (d / (self.vmax - self.level)).clamp(0.0, 1.0) } else { 0.0 };
            mix([255, 255, 255], ABOVE, t.sqrt())
        }
    }

    /// The level's contour: segments in data coordinates, by marching squares on the samples.
    fn contour(&self) -> Vec<[(f64, f64); 2]> {
        let [(x0, x1), (y0, y1)] = self.range;
        let n = RASTER;
        let at = |c: f64, r: f64| (x0 + (x1 - x0) * c / (n - 1) as f64, y1 - (y1 - y0) * r / (n - 1) as f64);
        let mut out = Vec::new();
        for r in 0..n - 1 {
            for c in 0..n - 1 {
                // Corners clockwise from the top left, and the edges between them.
                let v = [(c, r), (c + 1, r), (c + 1, r + 1), (c, r + 1)]
                    .map(|(cc, rr)| f64::from(self.values[rr * n + cc] - self.level));
                let p = [(c, r), (c + 1, r), (c + 1, r + 1), (c, r + 1)].map(|(cc, rr)| (cc as f64, rr as f64));
                let mut cuts = Vec::with_capacity(4);
                for e in 0..4 {
                    let (a, b) = (v[e], v[(e + 1) % 4]);
                    if (a <= 0.0) != (b <= 0.0) {
                        let t = a / (a - b);
                        let (pa, pb) = (p[e], p[(e + 1) % 4]);
                        cuts.push(at(pa.0 + t * (pb.0 - pa.0), pa.1 + t * (pb.1 - pa.1)));
                    }
                }
                for pair in cuts.chunks_exact(2) {
                    out.push([pair[0], pair[1]]);
                }
            }
        }
        out
    }
}

fn mix(a: [u8; 3], b: [u8; 3], t: f32) -> [u8; 3] {
    std::array::from_fn(|i| (f32::from(a[i]) + (f32::from(b[i]) - f32::from(a[i])) * t).round() as u8)
}

impl Figure for ValueSlice {
    fn size(&self) -> (u32, u32) {
        (W, H)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let (head, body) = root.split_vertically(64);
        heading(&head, &self.title, &self.subtitle)?;
        let (main, bar) = body.split_horizontally(W - 150);
        let [(x0, x1), (y0, y1)] = self.range;
        let mut chart = ChartBuilder::on(&main)
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(fail)?;
        axes(&mut chart, &self.x.text(), &self.y.text(), false, 10)?;
        // The raster at the plotting area's pixel size (nearest sample).
        let (pw, ph) = chart.plotting_area().dim_in_pixel();
        let mut rgb = Vec::with_capacity(pw as usize * ph as usize * 3);
        for py in 0..ph as usize {
            let r = (py * (RASTER - 1) + (ph as usize - 1) / 2) / (ph as usize - 1).max(1);
            for px in 0..pw as usize {
                let c = (px * (RASTER - 1) + (pw as usize - 1) / 2) / (pw as usize - 1).max(1);
                rgb.extend_from_slice(&self.colour(self.values[r.min(RASTER - 1) * RASTER + c.min(RASTER - 1)]));
            }
        }
        let image = BitMapElement::with_owned_buffer((x0, y1), (pw, ph), rgb).context("raster size")?;
        chart.draw_series(std::iter::once(image)).map_err(fail)?;
        let level = format!("V = {} (the level)", num(f64::from(self.level)));
        chart
            .draw_series(self.contour().into_iter().map(|s| PathElement::new(s.to_vec(), BLACK.stroke_width(2))))
            .map_err(fail)?
            .label(level)
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], BLACK.stroke_width(2)));
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        self.draw_bar(&bar)
    }
}

impl ValueSlice {
    /// The colour bar: the scale from the slice's minimum to its maximum, the level marked.
    fn draw_bar<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let (lo, hi) = (f64::from(self.vmin), f64::from(self.vmax));
        let hi = if hi > lo { hi } else { lo + 1.0 };
        let mut bar = ChartBuilder::on(area)
            .margin_top(12)
            .margin_bottom(60)
            .margin_right(8)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..1.0, lo..hi)
            .map_err(fail)?;
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc("value V")
            .y_label_formatter(&|v| num(*v))
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 15))
            .draw()
            .map_err(fail)?;
        let steps = 200;
        bar.draw_series((0..steps).map(|i| {
            let a = lo + (hi - lo) * i as f64 / steps as f64;
            let b = lo + (hi - lo) * (i + 1) as f64 / steps as f64;
            let [r, g, bl] = self.colour((0.5 * (a + b)) as f32);
            Rectangle::new([(0.0, a), (1.0, b)], RGBColor(r, g, bl).filled())
        }))
        .map_err(fail)?;
        let l = f64::from(self.level);
        bar.draw_series(std::iter::once(PathElement::new(vec![(0.0, l), (1.0, l)], BLACK.stroke_width(3))))
            .map_err(fail)?;
        bar.draw_series(std::iter::once(Text::new(
            format!("level {}", num(l)),
            (0.05, l),
            (FAMILY, 13).into_font().color(&BLACK).pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Left,
                plotters::style::text_anchor::VPos::Bottom,
            )),
        )))
        .map_err(fail)?;
        Ok(())
    }
}
