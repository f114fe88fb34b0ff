//! The drawing room: every figure the CLI writes is drawn once, by plotters, onto either
//! backend: PNG (the bitmap backend; text rasterized from the embedded font, so no system font
//! library is needed) or SVG (text as text, raster layers embedded as PNG images). A
//! [`Figure`] draws; [`save`] writes each requested file atomically.

use anyhow::{Context, bail};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

pub(crate) mod capture;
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
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (w, h)).into_drawing_area();
            root.fill(&WHITE).map_err(fail)?;
            fig.draw(&root)?;
            root.present().map_err(fail)?;
        }
        reachtab_tables::write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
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

/// A small RGB canvas with world coordinates.
pub(crate) struct Canvas {
    pub(crate) w: usize,
    pub(crate) h: usize,
    pub(crate) rgb: Vec<u8>,
    pub(crate) lo: [f64; 2],
    pub(crate) scale: f64,
}

impl Canvas {
    pub(crate) fn px(&self, p: [f64; 2]) -> (f64, f64) {
        ((p[0] - self.lo[0]) * self.scale, self.h as f64 - 1.0 - (p[1] - self.lo[1]) * self.scale)
    }

    pub(crate) fn dot(&mut self, x: f64, y: f64, r: f64, c: [u8; 3]) {
        let ri = r.ceil() as i64 + 1;
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                let (px, py) = (x.round() as i64 + dx, y.round() as i64 + dy);
                let d = ((px as f64 - x).powi(2) + (py as f64 - y).powi(2)).sqrt();
                if d <= r && px >= 0 && py >= 0 && (px as usize) < self.w && (py as usize) < self.h {
                    let i = (py as usize * self.w + px as usize) * 3;
                    self.rgb[i..i + 3].copy_from_slice(&c);
                }
            }
        }
    }

    pub(crate) fn line(&mut self, a: [f64; 2], b: [f64; 2], width: f64, c: [u8; 3]) {
        let ((x0, y0), (x1, y1)) = (self.px(a), self.px(b));
        let n = ((x1 - x0).hypot(y1 - y0).ceil() as usize).max(1);
        for i in 0..=n {
            let t = i as f64 / n as f64;
            self.dot(x0 + t * (x1 - x0), y0 + t * (y1 - y0), width / 2.0, c);
        }
    }

    /// A box filled with `c`.
    pub(crate) fn rect(&mut self, lo: [f64; 2], hi: [f64; 2], c: [u8; 3]) {
        let ((x0, y1), (x1, y0)) = (self.px(lo), self.px(hi));
        let clamp = |v: f64, n: usize| v.round().clamp(0.0, n as f64) as usize;
        for y in clamp(y0, self.h)..clamp(y1, self.h) {
            for x in clamp(x0, self.w)..clamp(x1, self.w) {
                let i = (y * self.w + x) * 3;
                self.rgb[i..i + 3].copy_from_slice(&c);
            }
        }
    }

    pub(crate) fn save(&self, path: &Path) -> anyhow::Result<()> {
        write_png(path, self.w, self.h, &self.rgb)
    }

    pub(crate) fn ring(&mut self, p: [f64; 2], r: f64, c: [u8; 3]) {
        let (x, y) = self.px(p);
        for k in 0..64 {
            let t = k as f64 / 64.0 * std::f64::consts::TAU;
            self.dot(x + r * t.cos(), y + r * t.sin(), 1.2, c);
        }
    }
}
