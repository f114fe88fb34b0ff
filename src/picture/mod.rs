//! The drawing room: every figure the CLI writes is drawn once, by plotters, onto either
//! backend: PNG (the bitmap backend; text rasterized from the embedded font, so no system font
//! library is needed) or SVG (text as text, raster layers embedded as PNG images). A
//! [`Figure`] draws; [`save`] writes each requested file atomically.

use anyhow::{Context, bail};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

pub(crate) mod capture;
pub(crate) mod fastrack;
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

/// Writes `w x h` RGB pixels (row by row, 3 bytes each) as an 8-bit PNG, atomically.
fn write_png(path: &Path, w: usize, h: usize, rgb: &[u8]) -> anyhow::Result<()> {
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().context("writing PNG header")?;
        writer.write_image_data(rgb).context("writing PNG data")?;
        writer.finish().context("finishing PNG")?;
    }
    reachtab_tables::write_atomic(path, &bytes).with_context(|| format!("cannot write {}", path.display()))
}
