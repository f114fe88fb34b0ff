//! The mode estimator: narrows vehicle 2's mode from its measured positions.

use super::{Estimate, Intersection, Mode};

/// The mode estimator: the mean measured acceleration over the last `W - 2` samples (from the
/// last `W` positions after the decision point, by second differences), and the modes it
/// rules out (`|β̂ - βq| > γq d̄ + tolerance`). The estimate starts at `{A, B}` and narrows to
/// `{A}` or `{B}` when exactly one mode stays consistent; the narrowed estimate is kept (the
/// driver does not change mode after the decision point). Evidence against every mode, or
/// against the narrowed one, means the driver left the model: it sets
/// [`ModeEstimator::fault`] and the estimate falls back to `{A, B}` for good, the widest (most
/// cautious) sets. Nothing is guaranteed for a driver outside the model; the caller should
/// treat a fault as such. A position that is NaN or infinite (a broken measurement), and a
/// mean acceleration that is not finite, count as such evidence: they never narrow the
/// estimate.
///
/// `W` is the ring buffer's capacity: the paper's window of N = 20 accelerations needs
/// `W = 22` positions. No allocation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeEstimator<const W: usize> {
    positions: [f64; W],
    len: usize,
    head: usize,
    estimate: Estimate,
    fault: bool,
    tolerance: f64,
}

impl<const W: usize> ModeEstimator<W> {
    /// An empty estimator; `tolerance` (mm/s², >= 0) widens each band so that a driver who
    /// sits exactly on an edge is not ruled out by rounding (or by sensor noise the caller
    /// accounts for). A negative or NaN tolerance could rule out the driver's true mode: such
    /// an estimator starts with [`ModeEstimator::fault`] set and never narrows. `W` must be at
    /// least 3 for the estimate to narrow (a smaller `W` stays `{A, B}`).
    pub const fn new(tolerance: f64) -> Self {
        let fault = tolerance.is_nan() || tolerance < 0.0;
        Self { positions: [0.0; W], len: 0, head: 0, estimate: Estimate::AB, fault, tolerance }
    }

    /// The current estimate.
    pub fn estimate(&self) -> Estimate {
        self.estimate
    }

    /// Whether the samples contradicted every mode or the narrowed one, a position was not
    /// finite, or the tolerance was negative or NaN: the estimate is then `{A, B}` for good.
    pub fn fault(&self) -> bool {
        self.fault
    }

    /// The position `k` samples back from the newest (`k < len`).
    fn back(&self, k: usize) -> f64 {
        let i = (self.head + W - 1 - k) % W;
        self.positions.get(i).copied().unwrap_or(f64::NAN)
    }

    /// The mean measured acceleration over the window, once the buffer is full (`None`
    /// before, and always when `W < 3`). It is NaN or infinite when a position it uses is, or
    /// when the positions' differences overflow.
    pub fn mean_accel(&self, m: &Intersection) -> Option<f64> {
        if W < 3 || self.len < W {
            return None;
        }
        // Σ (p[k+1] - 2 p[k] + p[k-1]) over the window telescopes to the last minus the first
        // position difference.
        let last = self.back(0) - self.back(1);
        let first = self.back(W - 2) - self.back(W - 1);
        Some((last - first) / (m.p.dt * m.p.dt * (W - 2) as f64))
    }

    /// Records the next position sample of vehicle 2 (one per `dT`, after the decision
    /// point) and returns the estimate. A position that is NaN or infinite sets
    /// [`ModeEstimator::fault`]: the estimate is `{A, B}` from then on.
    pub fn push(&mut self, m: &Intersection, position: f64) -> Estimate {
        if let Some(slot) = self.positions.get_mut(self.head) {
            *slot = position;
        }
        self.head = (self.head + 1) % W.max(1);
        self.len = (self.len + 1).min(W);
        if !position.is_finite() {
            // Only the window's first two and last two positions enter the mean: a broken one
            // anywhere must not go unseen.
            self.fault = true;
            self.estimate = Estimate::AB;
            return self.estimate;
        }
        let Some(beta) = self.mean_accel(m) else {
            return self.estimate;
        };
        // A NaN mean fits neither mode: a fault.
        let fits = |q: Mode| (beta - q.beta).abs() <= q.gamma * m.p.d_bar + self.tolerance;
        let (a, b) = (fits(m.p.mode_a), fits(m.p.mode_b));
        if self.fault {
            return self.estimate;
        }
        match (self.estimate, a, b) {
            (Estimate::AB, true, false) => self.estimate = Estimate::A,
            (Estimate::AB, false, true) => self.estimate = Estimate::B,
            (Estimate::AB, false, false) | (Estimate::A, false, _) | (Estimate::B, _, false) => {
                // The driver left the model: fall back to the widest estimate for good.
                self.fault = true;
                self.estimate = Estimate::AB;
            }
            _ => {}
        }
        self.estimate
    }
}
