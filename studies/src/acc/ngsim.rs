//! NGSIM US-101 trajectories as lead vehicles: a CSV reader with errors that name the file
//! and line, and Savitzky–Golay smoothing of `Local_Y` into position, speed and acceleration.
//!
//! The reader needs the columns `Vehicle_ID`, `Frame_ID` and `Local_Y` (feet, the position of
//! the vehicle's front along the road, NGSIM's units) and takes any others; rows are grouped
//! by vehicle, each vehicle's rows contiguous with consecutive frames (0.1 s), as both NGSIM
//! subsets are. Positions are converted to metres (0.3048 m/ft).
//!
//! **Smoothing.** NGSIM's `v_Vel` and `v_Acc` come from noisy video positions (accelerations
//! jump sign within a second and 7 % of rows sit at the ±11.2 ft/s² clip), so speeds and
//! accelerations are re-derived from `Local_Y`: at every sample a cubic is fitted by least
//! squares to the positions within ±[`SG_HALF_WINDOW`] samples (1 s each side; shifted to
//! stay inside the trajectory at its ends), and its value, slope and curvature at the sample
//! are the smoothed position, speed and acceleration. One local fit gives all three, so they
//! are consistent with each other (a Savitzky–Golay filter of order 3); a 2 s window removes
//! the frame-to-frame noise while keeping braking manoeuvres of a second or more. The first
//! [`DROP_START`] samples are dropped (NGSIM trajectory starts are often artificial: constant
//! speed, zero acceleration).

use std::fmt;
use std::path::{Path, PathBuf};

/// Metres per foot.
pub const FT: f64 = 0.3048;
/// NGSIM's sample time (s).
pub const DT: f64 = 0.1;
/// Half window of the smoothing fit (samples).
pub const SG_HALF_WINDOW: usize = 10;
/// Samples dropped at each trajectory's start.
pub const DROP_START: usize = 10;

/// A data file that cannot be used, with where.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DataError {
    /// The file (or `<embedded>`).
    pub file: PathBuf,
    /// 1-based line, when the problem is on one.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for DataError {}

/// One vehicle's raw positions.
#[derive(Debug, Clone, PartialEq)]
pub struct Raw {
    /// `Vehicle_ID`.
    pub id: u32,
    /// Its first `Frame_ID`.
    pub first_frame: u64,
    /// `Local_Y` (m) at consecutive frames.
    pub y: Vec<f64>,
    /// The file it came from.
    pub file: PathBuf,
    /// The line of its first row.
    pub line: usize,
}

/// A smoothed lead trajectory, sampled every [`DT`].
#[derive(Debug, Clone, PartialEq)]
pub struct Leader {
    /// `Vehicle_ID`.
    pub id: u32,
    /// The file it came from.
    pub file: PathBuf,
    /// Position (m), speed (m/s) and acceleration (m/s²) per sample (speed clamped at 0).
    pub s: Vec<f64>,
    /// Speed (m/s).
    pub v: Vec<f64>,
    /// Acceleration (m/s²).
    pub a: Vec<f64>,
}

/// Reads a CSV file of NGSIM trajectories.
pub fn read_file(path: &Path) -> Result<Vec<Raw>, DataError> {
    let text = std::fs::read_to_string(path).map_err(|e| DataError {
        file: path.to_path_buf(),
        line: None,
        message: format!("cannot read: {e}"),
    })?;
    parse(&text, path)
}

/// Parses NGSIM CSV text (see the module docs); `file` names it in errors.
pub fn parse(text: &str, file: &Path) -> Result<Vec<Raw>, DataError> {
    let err = |line: Option<usize>, message: String| DataError { file: file.to_path_buf(), line, message };
    let mut lines = text.lines().enumerate();
    let Some((_, header)) = lines.next() else {
        return Err(err(None, "empty file: expected a header line".into()));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |name: &str| {
        names.iter().position(|n| *n == name).ok_or_else(|| {
            err(
                Some(1),
                format!("missing column `{name}` (needs Vehicle_ID, Frame_ID, Local_Y; has {})", names.join(", ")),
            )
        })
    };
    let (c_id, c_frame, c_y) = (col("Vehicle_ID")?, col("Frame_ID")?, col("Local_Y")?);
    let mut out: Vec<Raw> = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    let mut last_frame = 0u64;
    for (i, line) in lines {
        let n = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(err(Some(n), format!("{} fields, the header has {}", fields.len(), names.len())));
        }
        let num = |c: usize, what: &str| -> Result<f64, DataError> {
            let f = fields[c];
            f.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(Some(n), format!("{what} `{f}` is not a finite number")))
        };
        let whole = |c: usize, what: &str| -> Result<u64, DataError> {
            let f = fields[c];
            f.parse::<u64>().map_err(|_| err(Some(n), format!("{what} `{f}` is not a whole number")))
        };
        let id = u32::try_from(whole(c_id, "Vehicle_ID")?).map_err(|_| err(Some(n), "Vehicle_ID too large".into()))?;
        let frame = whole(c_frame, "Frame_ID")?;
        let y = num(c_y, "Local_Y")? * FT;
        match out.last_mut() {
            Some(r) if r.id == id => {
                if frame != last_frame + 1 {
                    return Err(err(
                        Some(n),
                        format!(
                            "vehicle {id}: frame {frame} after frame {last_frame} (frames must rise one at a time)"
                        ),
                    ));
                }
                r.y.push(y);
            }
            _ => {
                if let Some(r) = out.last()
                    && r.y.len() < 2
                {
                    return Err(err(Some(r.line), format!("vehicle {} has one row: no speed can be derived", r.id)));
                }
                if !seen.insert(id) {
                    return Err(err(Some(n), format!("vehicle {id}: its rows are not contiguous")));
                }
                out.push(Raw { id, first_frame: frame, y: vec![y], file: file.to_path_buf(), line: n });
            }
        }
        last_frame = frame;
    }
    match out.last() {
        None => Err(err(None, "no data rows".into())),
        Some(r) if r.y.len() < 2 => {
            Err(err(Some(r.line), format!("vehicle {} has one row: no speed can be derived", r.id)))
        }
        Some(_) => Ok(out),
    }
}

/// Smooths a trajectory (module docs); `None` if fewer than `DROP_START + 2 SG_HALF_WINDOW
/// + 2` samples.
pub fn smooth(r: &Raw) -> Option<Leader> {
    let n = r.y.len();
    let w = SG_HALF_WINDOW;
    if n < DROP_START + 2 * w + 2 {
        return None;
    }
    let (mut s, mut v, mut a) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    for i in DROP_START..n {
        let lo = i.saturating_sub(w).min(n - 2 * w - 1);
        let c = cubic_fit(&r.y[lo..lo + 2 * w + 1], (i - lo) as f64 * DT);
        s.push(c[0]);
        v.push(c[1].max(0.0));
        a.push(2.0 * c[2]);
    }
    Some(Leader { id: r.id, file: r.file.clone(), s, v, a })
}

/// Least-squares cubic through `y` sampled every [`DT`] from 0, in powers of `t - at`:
/// `[c0, c1, c2, c3]` (so value c0, slope c1, half-curvature c2 at `at`).
fn cubic_fit(y: &[f64], at: f64) -> [f64; 4] {
    let mut m = [[0.0f64; 5]; 4];
    for (k, &yk) in y.iter().enumerate() {
        let t = k as f64 * DT - at;
        let p = [1.0, t, t * t, t * t * t];
        for r in 0..4 {
            for c in 0..4 {
                m[r][c] += p[r] * p[c];
            }
            m[r][4] += p[r] * yk;
        }
    }
    // Gaussian elimination with partial pivoting (4 x 4, well conditioned for 21 samples).
    #[allow(clippy::needless_range_loop)] // elimination reads clearer with indices
    for col in 0..4 {
        let piv = (col..4).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs())).unwrap_or(col);
        m.swap(col, piv);
        for r in col + 1..4 {
            let f = m[r][col] / m[col][col];
            for c in col..5 {
                m[r][c] -= f * m[col][c];
            }
        }
    }
    let mut x = [0.0; 4];
    for r in (0..4).rev() {
        let tail: f64 = (r + 1..4).map(|c| m[r][c] * x[c]).sum();
        x[r] = (m[r][4] - tail) / m[r][r];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_recovers_a_cubic_and_its_derivatives() {
        let f = |t: f64| 3.0 + 12.0 * t - 0.8 * t * t + 0.05 * t * t * t;
        let y: Vec<f64> = (0..21).map(|k| f(k as f64 * DT)).collect();
        let c = cubic_fit(&y, 0.7);
        let t: f64 = 0.7;
        assert!((c[0] - f(t)).abs() < 1e-9);
        assert!((c[1] - (12.0 - 1.6 * t + 0.15 * t * t)).abs() < 1e-9);
        assert!((2.0 * c[2] - (-1.6 + 0.3 * t)).abs() < 1e-8);
    }
}
