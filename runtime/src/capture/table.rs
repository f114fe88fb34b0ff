//! Capture-set tables: the parameters a table records, checked, and the override and
//! estimator they give.

use super::{
    Estimate, Intersection, IntersectionError, IntersectionParams, MAX_DELAY, ModeEstimator, Override, Rule, Timing,
};

/// Number of parameters a capture-set table stores (see [`CaptureTable::to_params`]).
pub const CAPTURE_PARAMS: usize = 18;

/// Why a table is not a usable capture-set table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CaptureTableError {
    /// The table is of another kind.
    WrongKind,
    /// The table's parameters are not those of a capture set.
    Params {
        /// What is wrong.
        why: &'static str,
    },
    /// The stored intersection is unusable.
    Model(IntersectionError),
    /// The estimator's ring buffer does not hold the table's window.
    Window {
        /// Positions the table's window needs (its window + 2).
        needs: usize,
    },
}

impl core::fmt::Display for CaptureTableError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::WrongKind => write!(f, "not a capture-set table"),
            Self::Params { why } => write!(f, "capture-set parameters: {why}"),
            Self::Model(e) => write!(f, "capture-set parameters: {e}"),
            Self::Window { needs } => write!(f, "the estimator needs a ring buffer of {needs} positions"),
        }
    }
}

impl core::error::Error for CaptureTableError {}

/// The longest estimator window (accelerations) a capture-set table may record.
pub const MAX_WINDOW: usize = 1_000_000;

/// A capture-set table: the intersection, the timing of its sets, the delay they account
/// for, and the estimator's window and tolerance, checked ([`CaptureTable::new`]). Membership
/// is computed from these exactly (see the module docs), so nothing per node is stored.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CaptureTable {
    model: Intersection,
    timing: Timing,
    delay: usize,
    window: usize,
    tolerance: f64,
}

impl CaptureTable {
    /// A capture-set table for `model`, its sets of `timing`, accounting for `delay` inputs in
    /// flight (0 to [`MAX_DELAY`] samples), with the estimator's window (1 to [`MAX_WINDOW`]
    /// accelerations) and band tolerance (finite, >= 0, mm/s²).
    pub fn new(
        model: Intersection,
        timing: Timing,
        delay: usize,
        window: usize,
        tolerance: f64,
    ) -> Result<Self, CaptureTableError> {
        if delay > MAX_DELAY {
            return Err(CaptureTableError::Params { why: "delay_steps must be 0 to 8 samples" });
        }
        if !(1..=MAX_WINDOW).contains(&window) {
            return Err(CaptureTableError::Params { why: "window must be 1 to 1 000 000 samples" });
        }
        if !(tolerance.is_finite() && tolerance >= 0.0) {
            return Err(CaptureTableError::Params { why: "tolerance must be finite and >= 0" });
        }
        Ok(Self { model, timing, delay, window, tolerance })
    }

    /// The intersection's parameters.
    pub fn model(&self) -> &Intersection {
        &self.model
    }

    /// When the bad set counts.
    pub fn timing(&self) -> Timing {
        self.timing
    }

    /// The delay (samples) the sets account for: their states carry this many inputs in
    /// flight.
    pub fn delay(&self) -> usize {
        self.delay
    }

    /// The estimator's window N (accelerations).
    pub fn window(&self) -> usize {
        self.window
    }

    /// The estimator's band tolerance (mm/s²).
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// Reads the parameters of a capture-set table (kind, count and ranges checked).
    pub fn from_table(t: &reachtab_tables::Table<'_>) -> Result<Self, CaptureTableError> {
        if t.kind() != reachtab_tables::TableKind::CaptureSet {
            return Err(CaptureTableError::WrongKind);
        }
        let p: &[f64; CAPTURE_PARAMS] =
            t.params().try_into().map_err(|_| CaptureTableError::Params { why: "expected 18 parameters" })?;
        let c = Self::from_params(p)?;
        if t.axes().len() != 4 + c.delay {
            return Err(CaptureTableError::Params { why: "expected 4 axes plus one per input in flight" });
        }
        Ok(c)
    }

    /// From the stored parameters: `[dt, vmin, vmax, u_low, u_high, beta_a, gamma_a, beta_b,
    /// gamma_b, d_bar, bad1_lo, bad1_hi, bad2_lo, bad2_hi, timing (0 sampled, 1 swept),
    /// delay_steps, window, tolerance]`; the checks of [`Intersection::new`] and
    /// [`CaptureTable::new`], and whole numbers of samples for the delay and the window.
    pub fn from_params(p: &[f64; CAPTURE_PARAMS]) -> Result<Self, CaptureTableError> {
        let [dt, vmin, vmax, u_low, u_high, ba, ga, bb, gb, d_bar, l1, h1, l2, h2, timing, delay, window, tol] = *p;
        let model = Intersection::new(IntersectionParams::from_array([
            dt, vmin, vmax, u_low, u_high, ba, ga, bb, gb, d_bar, l1, h1, l2, h2,
        ]))
        .map_err(CaptureTableError::Model)?;
        let timing = match timing {
            0.0 => Timing::Sampled,
            1.0 => Timing::Swept,
            _ => return Err(CaptureTableError::Params { why: "timing must be 0 (sampled) or 1 (swept)" }),
        };
        // A whole number in [0, max]: the cast is then exact (NaN fails the range).
        let whole = |v: f64, max: usize| (0.0..=max as f64).contains(&v) && v == (v as u64) as f64;
        if !whole(delay, MAX_DELAY) {
            return Err(CaptureTableError::Params { why: "delay_steps must be a whole number of samples, 0 to 8" });
        }
        if !whole(window, MAX_WINDOW) || window < 1.0 {
            return Err(CaptureTableError::Params { why: "window must be a whole number of samples, 1 to 1 000 000" });
        }
        Self::new(model, timing, delay as usize, window as usize, tol)
    }

    /// The parameters as stored (inverse of [`CaptureTable::from_params`]).
    pub fn to_params(&self) -> [f64; CAPTURE_PARAMS] {
        let m = self.model.params();
        let [[l1, h1], [l2, h2]] = m.bad;
        [
            m.dt,
            m.vmin,
            m.vmax,
            m.u_low,
            m.u_high,
            m.mode_a.beta,
            m.mode_a.gamma,
            m.mode_b.beta,
            m.mode_b.gamma,
            m.d_bar,
            l1,
            h1,
            l2,
            h2,
            match self.timing {
                Timing::Sampled => 0.0,
                Timing::Swept => 1.0,
            },
            self.delay as f64,
            self.window as f64,
            self.tolerance,
        ]
    }

    /// Whether `x` with `in_flight` (as many inputs as the table's delay) is in the table's
    /// capture set for `estimate`; a wrong number of inputs in flight, a non-finite
    /// coordinate or input, and the other states [`Intersection::in_pre_after`] answers
    /// inside are answered `true` (never optimistic).
    pub fn in_capture(&self, x: [f64; 4], in_flight: &[f64], estimate: Estimate) -> bool {
        in_flight.len() != self.delay || self.model.in_capture_after(x, in_flight, estimate, self.timing)
    }

    /// The exact, delay-aware override for this table (`initial`: the input in flight at the
    /// start, finite).
    pub fn exact_override(&self, initial: f64) -> Result<Override, CaptureTableError> {
        Override::new(self.model, self.timing, Rule::Exact, self.delay, initial).map_err(CaptureTableError::Model)
    }

    /// The table's mode estimator; `W` must be the window + 2.
    pub fn estimator<const W: usize>(&self) -> Result<ModeEstimator<W>, CaptureTableError> {
        if W != self.window.saturating_add(2) {
            return Err(CaptureTableError::Window { needs: self.window.saturating_add(2) });
        }
        Ok(ModeEstimator::new(self.tolerance))
    }
}
