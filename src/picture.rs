//! `inspect --png`: a 2D slice of a value table as a picture. Each pixel is the runtime's own
//! interpolated value (the controller's view of the table): blue inside (V < 0, darker deeper),
//! red outside (V > 0), white near zero, and the zero level drawn in black.

use anyhow::{Context, bail};
use reachtab_runtime::{Table, ValueTable};
use std::path::Path;

/// Longer side of the picture in pixels.
const SIZE: usize = 640;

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
            bail!("--png needs a table with at least two axes (this one has {ndim})");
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

/// Renders `slice` of `table` into a PNG at `path`.
pub fn render(table: &Table<'_>, slice: &Slice, level: f32, path: &Path) -> anyhow::Result<()> {
    macro_rules! by_dim {
        ($($d:literal)*) => {
            match table.axes().len() {
                $($d => render_d::<$d>(table, slice, level, path),)*
                d => bail!("--png supports tables of 2 to 8 axes, not {d}"),
            }
        };
    }
    by_dim!(2 3 4 5 6 7 8)
}

fn render_d<const D: usize>(table: &Table<'_>, slice: &Slice, level: f32, path: &Path) -> anyhow::Result<()> {
    let view = ValueTable::<D>::new(table).context("cannot draw this table")?;
    let axes = table.axes();
    let (ax, ay) = slice.axes;
    // Non-periodic axes include hi; periodic ones stop a cell short of it.
    let extent = |k: usize| {
        let a = &axes[k];
        (a.lo, if a.periodic { a.hi - a.spacing() } else { a.hi })
    };
    let ((x0, x1), (y0, y1)) = (extent(ax), extent(ay));
    let aspect = (x1 - x0) / (y1 - y0);
    let (w, h) = if aspect >= 1.0 {
        (SIZE, ((SIZE as f64 / aspect).round() as usize).max(16))
    } else {
        (((SIZE as f64 * aspect).round() as usize).max(16), SIZE)
    };
    let mut state = [0.0f32; D];
    for (k, s) in state.iter_mut().enumerate() {
        let (lo, hi) = extent(k);
        *s = (0.5 * (lo + hi)) as f32;
    }
    for &(k, v) in &slice.at {
        state[k] = v as f32;
    }
    let mut values = vec![f32::NAN; w * h];
    for (r, row) in values.chunks_mut(w).enumerate() {
        let y = y1 - (y1 - y0) * (r as f64 + 0.5) / h as f64; // top row = high y
        for (c, v) in row.iter_mut().enumerate() {
            let x = x0 + (x1 - x0) * (c as f64 + 0.5) / w as f64;
            let mut s = state;
            s[ax] = x as f32;
            s[ay] = y as f32;
            *v = view.value(&s).with_context(|| format!("value at {s:?}"))?;
        }
    }
    // Shaded relative to the level: the values are drawn as V - level.
    for v in &mut values {
        *v -= level;
    }
    let (lo, hi) = values.iter().fold((0.0f32, 0.0f32), |(a, b), &v| (a.min(v), b.max(v)));
    let mut rgb = vec![0u8; w * h * 3];
    for r in 0..h {
        for c in 0..w {
            let v = values[r * w + c];
            // The zero level: a sign change to the right or below.
            let edge = (c + 1 < w && (values[r * w + c + 1] <= 0.0) != (v <= 0.0))
                || (r + 1 < h && (values[(r + 1) * w + c] <= 0.0) != (v <= 0.0));
            let px = if edge {
                [0, 0, 0]
            } else if v <= 0.0 {
                let t = if lo < 0.0 { (v / lo).clamp(0.0, 1.0) } else { 0.0 };
                shade([255, 255, 255], [33, 102, 172], t)
            } else {
                let t = if hi > 0.0 { (v / hi).clamp(0.0, 1.0) } else { 0.0 };
                shade([255, 255, 255], [178, 24, 43], t.sqrt())
            };
            rgb[(r * w + c) * 3..(r * w + c) * 3 + 3].copy_from_slice(&px);
        }
    }
    write_png(path, w, h, &rgb)
}

/// Writes `w x h` RGB pixels (row by row, 3 bytes each) as an 8-bit PNG.
fn write_png(path: &Path, w: usize, h: usize, rgb: &[u8]) -> anyhow::Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w as u32, h as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().context("writing PNG header")?;
    writer.write_image_data(rgb).context("writing PNG data")?;
    writer.finish().context("finishing PNG")?;
    Ok(())
}

fn shade(a: [u8; 3], b: [u8; 3], t: f32) -> [u8; 3] {
    std::array::from_fn(|i| (f32::from(a[i]) + (f32::from(b[i]) - f32::from(a[i])) * t).round() as u8)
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
