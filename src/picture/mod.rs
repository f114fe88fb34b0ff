//! The drawing room: every figure the CLI writes is drawn once, by plotters, onto either
//! backend: PNG (the bitmap backend; text rasterized from the embedded font, so no system font
//! library is needed) or SVG (text as text, raster layers embedded as PNG images). A
//! [`Figure`] draws; [`save`] writes each requested file atomically.

use anyhow::{Context, bail};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

pub(crate) mod acc;
pub(crate) mod capture;
pub(crate) mod fastrack;
pub(crate) mod occupancy;
pub(crate) mod occupancy_states;
pub(crate) mod pursuit;
pub(crate) mod value;

/// DejaVu Sans, cut to the characters figures write (`tools/subset_font.sh`;
/// licence in `assets/fonts/LICENSE`).
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans-subset.ttf");
/// The family every figure's text uses.
pub(crate) const FAMILY: &str = "sans-serif";

fn register_font() -> anyhow::Result<()> {
    static DONE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *DONE.get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    anyhow::ensure!(ok, "the embedded font does not load");
    Ok(())
}

/// Where a figure goes: `--png FILE` and/or `--svg FILE`.
#[derive(Debug, Clone, Default)]
pub(crate) struct Outputs {
    pub(crate) png: Option<PathBuf>,
    pub(crate) svg: Option<PathBuf>,
}

impl Outputs {
    pub(crate) fn new(png: Option<&Path>, svg: Option<&Path>) -> Self {
        Self { png: png.map(Path::to_path_buf), svg: svg.map(Path::to_path_buf) }
    }
    /// Whether no file is asked for.
    pub(crate) fn is_empty(&self) -> bool {
        self.png.is_none() && self.svg.is_none()
    }
    /// The files, for messages.
    pub(crate) fn describe(&self) -> String {
        let files: Vec<String> = self.png.iter().chain(&self.svg).map(|p| p.display().to_string()).collect();
        files.join(" and ")
    }
}

/// Something to draw, at a fixed size, on any backend.
pub(crate) trait Figure {
    /// Width and height in pixels (SVG user units).
    fn size(&self) -> (u32, u32);
    /// Draws onto a white root area of [`Figure::size`].
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>;
}

/// A drawing error as an error of this program (the backends' errors are not all `'static`).
pub(crate) fn fail<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("drawing failed: {e}")
}

/// Draws `fig` into every file of `out`, each written atomically (a crash leaves the old file
/// or the new one).
pub(crate) fn save(fig: &impl Figure, out: &Outputs) -> anyhow::Result<()> {
    register_font()?;
    let (w, h) = fig.size();
    if let Some(path) = &out.png {
        let mut rgb = vec![255u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            root.fill(&WHITE).map_err(fail)?;
            fig.draw(&root)?;
            root.present().map_err(fail)?;
        }
        write_png(path, w as usize, h as usize, &rgb)?;
    }
    if let Some(path) = &out.svg {
        let text = svg(fig)?;
        reachtab_tables::write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// `fig` as PNG bytes.
pub(crate) fn png_bytes(fig: &impl Figure) -> anyhow::Result<Vec<u8>> {
    register_font()?;
    let (w, h) = fig.size();
    let mut rgb = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(fail)?;
        fig.draw(&root)?;
        root.present().map_err(fail)?;
    }
    encode_png(w as usize, h as usize, &rgb)
}

/// `fig` as SVG text.
pub(crate) fn svg(fig: &impl Figure) -> anyhow::Result<String> {
    register_font()?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, fig.size()).into_drawing_area();
        root.fill(&WHITE).map_err(fail)?;
        fig.draw(&root)?;
        root.present().map_err(fail)?;
    }
    Ok(text)
}

/// The text of every `<text>` element of an SVG, trimmed (for tests).
#[cfg(test)]
pub(crate) fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim().replace("&apos;", "'")))
        .collect()
}

/// Chart coordinates of every figure: two `f64` axes.
pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A figure's title line and the line under it.
pub(crate) fn heading<DB: DrawingBackend>(head: &DrawingArea<DB, Shift>, title: &str, sub: &str) -> anyhow::Result<()> {
    head.draw_text(title, &(FAMILY, 20).into_font().color(&BLACK), (16, 10)).map_err(fail)?;
    head.draw_text(sub, &(FAMILY, 14).into_font().color(&RGBColor(70, 70, 70)), (16, 38)).map_err(fail)?;
    Ok(())
}

/// Axes with ticks, numbers and the two axis labels; `grid` draws the major grid lines,
/// `ticks` sets how many numbers each axis gets at most.
pub(crate) fn axes<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    x: &str,
    y: &str,
    grid: bool,
    ticks: usize,
) -> anyhow::Result<()> {
    let mut mesh = chart.configure_mesh();
    if grid {
        mesh.light_line_style(WHITE);
    } else {
        mesh.disable_mesh();
    }
    mesh.x_desc(x)
        .y_desc(y)
        .x_labels(ticks)
        .y_labels(ticks)
        .x_label_formatter(&|v| num(*v))
        .y_label_formatter(&|v| num(*v))
        .label_style((FAMILY, 12))
        .axis_desc_style((FAMILY, 14))
        .draw()
        .map_err(fail)
}

/// The legend of every labelled series, boxed, at `at`.
pub(crate) fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    at: SeriesLabelPosition,
) -> anyhow::Result<()> {
    chart
        .configure_series_labels()
        .position(at)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FAMILY, 12))
        .draw()
        .map_err(fail)
}

/// A legend glyph: a line of colour `c` and width `w`.
pub(crate) fn line(c: RGBColor, w: u32) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(w))
}

/// A legend glyph: a filled box of colour `c`.
pub(crate) fn swatch(c: RGBColor) -> impl Fn((i32, i32)) -> Rectangle<(i32, i32)> {
    move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], c.filled())
}

/// Vertical bands, from `y0` to `y1`, over each run of set flags (flag `i` covers
/// `[i, i + 1) * step` in x).
pub(crate) fn bands(flags: &[bool], step: f64, (y0, y1): (f64, f64), colour: RGBColor) -> Vec<Rectangle<(f64, f64)>> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, &f) in flags.iter().chain(std::iter::once(&false)).enumerate() {
        match (f, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push(Rectangle::new([(s as f64 * step, y0), (i as f64 * step, y1)], colour.filled()));
                start = None;
            }
            _ => {}
        }
    }
    out
}

/// A number for a title or a tick: at most 4 significant digits, no trailing zeros.
pub(crate) fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (3 - v.abs().log10().floor() as i32).clamp(0, 8) as usize;
    let s = format!("{v:.digits$}");
    let s = if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s };
    if s == "-0" { "0".into() } else { s }
}

/// Which slice to draw: the two free axes and the value of every other axis.
pub struct Slice {
    /// Horizontal and vertical axis.
    pub axes: (usize, usize),
    /// `(axis, value)` for fixed axes; axes not listed sit at their middle.
    pub at: Vec<(usize, f64)>,
}

impl Slice {
    /// Parses `--axes I,J` and `--at K=V` options.
    pub fn parse(axes: Option<&str>, at: &[String], ndim: usize) -> anyhow::Result<Self> {
        let axes = match axes {
            None => (0, 1),
            Some(s) => {
                let v: Vec<usize> = s
                    .split(',')
                    .map(|t| t.trim().parse().with_context(|| format!("--axes: `{t}` is not an axis index")))
                    .collect::<Result<_, _>>()?;
                match v[..] {
                    [i, j] if i != j => (i, j),
                    _ => bail!("--axes takes two different axis indices, e.g. --axes 0,1"),
                }
            }
        };
        if ndim < 2 {
            bail!("a slice picture needs a table with at least two axes (this one has {ndim})");
        }
        if axes.0 >= ndim || axes.1 >= ndim {
            bail!("--axes {},{}: the table has axes 0..{}", axes.0, axes.1, ndim - 1);
        }
        let mut fixed = Vec::new();
        for a in at {
            let (k, v) = a.split_once('=').with_context(|| format!("--at `{a}`: use AXIS=VALUE, e.g. --at 2=1.57"))?;
            let k: usize = k.trim().parse().with_context(|| format!("--at `{a}`: `{k}` is not an axis index"))?;
            let v: f64 = v.trim().parse().with_context(|| format!("--at `{a}`: `{v}` is not a number"))?;
            if k >= ndim || k == axes.0 || k == axes.1 {
                bail!("--at {k}: not one of the fixed axes of this {ndim}-axis table");
            }
            fixed.push((k, v));
        }
        Ok(Self { axes, at: fixed })
    }
}

/// `w x h` RGB pixels (row by row, 3 bytes each) as an 8-bit PNG.
fn encode_png(w: usize, h: usize, rgb: &[u8]) -> anyhow::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().context("writing PNG header")?;
        writer.write_image_data(rgb).context("writing PNG data")?;
        writer.finish().context("finishing PNG")?;
    }
    Ok(bytes)
}

/// Writes `w x h` RGB pixels as an 8-bit PNG, atomically.
fn write_png(path: &Path, w: usize, h: usize, rgb: &[u8]) -> anyhow::Result<()> {
    let bytes = encode_png(w, h, rgb)?;
    reachtab_tables::write_atomic(path, &bytes).with_context(|| format!("cannot write {}", path.display()))
}
