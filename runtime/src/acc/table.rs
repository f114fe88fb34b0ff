//! Safe-distance tables (format kind 4): `d_safe` at the nodes of a `(v_host, v_lead)` grid,
//! each stored rounded up to `f32`, and the parameters that give the closed form.

use super::{AccError, MAX_SPEED, Profile, SafeDistance, SafeDistanceParams};
use reachtab_tables::{Axis, SectionKind, Table, TableKind};

/// Number of parameters a safe-distance table stores: `[profile (0 full, 1 mixed),
/// lead_min_accel, host_min_accel, host_max_accel, reaction_time, margin, exp_base (0 when
/// full)]`.
pub const ACC_PARAMS: usize = 7;

/// Why a table is not a usable safe-distance table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SafeDistanceTableError {
    /// The table is of another kind.
    WrongKind,
    /// The parameters are not those of a safe distance.
    Params {
        /// What is wrong.
        why: &'static str,
    },
    /// The parameters are out of range.
    Model(AccError),
    /// The axes or the value section do not match.
    Shape {
        /// What is wrong.
        why: &'static str,
    },
}

impl core::fmt::Display for SafeDistanceTableError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::WrongKind => write!(f, "not a safe-distance table"),
            Self::Params { why } => write!(f, "safe-distance parameters: {why}"),
            Self::Model(e) => write!(f, "safe-distance parameters: {e}"),
            Self::Shape { why } => write!(f, "safe-distance table: {why}"),
        }
    }
}

impl core::error::Error for SafeDistanceTableError {}

/// A safe-distance table: axes `v_host` (0) and `v_lead` (1), m/s; `d_safe` (m) at each node.
///
/// [`SafeDistanceTable::upper`] reads, for a pair of speeds, the node at or above `v_host`
/// and at or below `v_lead`: by the monotonicity of `d_safe` (module docs) and the rounding
/// up of every stored value, the answer is never below the exact `d_safe`. Node coordinates
/// are [`Axis::node`], the same function the writer evaluated them with, so the comparison
/// that picks the node is exact.
#[derive(Clone, Copy, Debug)]
pub struct SafeDistanceTable<'a> {
    model: SafeDistance,
    host: Axis,
    lead: Axis,
    /// Per axis: `lo`, spacing, its inverse, the last node's coordinate ([`Axis::node`]'s
    /// arithmetic: `lo + i * spacing`, so the cached spacing gives the same coordinates).
    grid: [[f64; 4]; 2],
    values: &'a [f32],
}

/// `lo`, spacing, inverse spacing and last node of an axis.
fn grid_of(a: &Axis) -> [f64; 4] {
    let dx = a.spacing();
    [a.lo, dx, 1.0 / dx, a.node(a.n - 1)]
}

impl<'a> SafeDistanceTable<'a> {
    /// Reads a safe-distance table: kind, parameters, two bounded axes within `[0,
    /// MAX_SPEED]` m/s, and an `f32` value section of shape `[n_host, n_lead]`.
    pub fn from_table(t: &Table<'a>) -> Result<Self, SafeDistanceTableError> {
        if t.kind() != TableKind::SafeDistance {
            return Err(SafeDistanceTableError::WrongKind);
        }
        let p: &[f64; ACC_PARAMS] =
            t.params().try_into().map_err(|_| SafeDistanceTableError::Params { why: "expected 7 parameters" })?;
        let model = SafeDistance::new(Self::from_params(p)?).map_err(SafeDistanceTableError::Model)?;
        let shape = |why| SafeDistanceTableError::Shape { why };
        let [host, lead] = match t.axes() {
            [h, l] => [*h, *l],
            _ => return Err(shape("expected 2 axes (v_host, v_lead)")),
        };
        for a in [host, lead] {
            if a.periodic || !(a.lo >= 0.0 && a.hi <= MAX_SPEED) {
                return Err(shape("speed axes must be bounded within [0, 1000] m/s"));
            }
        }
        let section = t.section(SectionKind::Value).ok_or(shape("no value section"))?;
        let values = section.as_f32().ok_or(shape("the value section must be f32"))?;
        if section.info.shape() != [host.n, lead.n] || values.len() as u64 != host.n.saturating_mul(lead.n) {
            return Err(shape("the value section must have shape [n_host, n_lead]"));
        }
        Ok(Self { model, host, lead, grid: [grid_of(&host), grid_of(&lead)], values })
    }

    /// The stored parameters (inverse of [`SafeDistanceTable::from_params`]).
    pub fn to_params(p: &SafeDistanceParams) -> [f64; ACC_PARAMS] {
        let (profile, base) = match p.profile {
            Profile::Full => (0.0, 0.0),
            Profile::Mixed { base } => (1.0, base),
        };
        [profile, p.lead_min_accel, p.host_min_accel, p.host_max_accel, p.reaction_time, p.margin, base]
    }

    /// The parameters from their stored form (ranges are checked by [`SafeDistance::new`]).
    pub fn from_params(p: &[f64; ACC_PARAMS]) -> Result<SafeDistanceParams, SafeDistanceTableError> {
        let [profile, lead_min_accel, host_min_accel, host_max_accel, reaction_time, margin, base] = *p;
        let profile = match profile {
            0.0 => Profile::Full,
            1.0 => Profile::Mixed { base },
            _ => return Err(SafeDistanceTableError::Params { why: "profile must be 0 (full) or 1 (mixed)" }),
        };
        Ok(SafeDistanceParams { lead_min_accel, host_min_accel, host_max_accel, reaction_time, margin, profile })
    }

    /// The closed form of the table's parameters.
    pub fn model(&self) -> &SafeDistance {
        &self.model
    }

    /// The host-speed axis (m/s).
    pub fn host_axis(&self) -> Axis {
        self.host
    }

    /// The leader-speed axis (m/s).
    pub fn lead_axis(&self) -> Axis {
        self.lead
    }

    /// The stored value at node `(i, j)` (m), if it exists.
    pub fn node(&self, i: u64, j: u64) -> Option<f32> {
        if i >= self.host.n || j >= self.lead.n {
            return None;
        }
        let k = usize::try_from(i.checked_mul(self.lead.n)?.checked_add(j)?).ok()?;
        self.values.get(k).copied()
    }

    /// `d_safe` (m), never below the exact value: the stored value at the node at or above
    /// `v_host` and at or below `v_lead`. A leader faster than the last node reads that node
    /// (conservative); a host faster than the last node, or a leader slower than the first,
    /// is [`AccError::OutOfDomain`]; a NaN, infinite, negative or absurd speed is
    /// [`AccError::Speed`].
    pub fn upper(&self, v_host: f64, v_lead: f64) -> Result<f32, AccError> {
        let ok = |v: f64| v.is_finite() && (0.0..=MAX_SPEED).contains(&v);
        if !(ok(v_host) && ok(v_lead)) {
            return Err(AccError::Speed);
        }
        let [[h_lo, h_dx, h_inv, h_last], [l_lo, l_dx, l_inv, l_last]] = self.grid;
        let (last_h, last_l) = (self.host.n - 1, self.lead.n - 1);
        if v_host > h_last || v_lead < l_lo {
            return Err(AccError::OutOfDomain);
        }
        let h_node = |i: u64| h_lo + i as f64 * h_dx;
        let l_node = |j: u64| l_lo + j as f64 * l_dx;
        // The estimates (truncation of a non-negative product; the cast saturates) are
        // within one node of the answer: the index is below 2^24 and the product's relative
        // error a few ulps. One step each way settles it, and the final comparisons confirm
        // the node is on the conservative side (else the query errs, never guesses).
        let mut i = (((v_host - h_lo) * h_inv).max(0.0) as u64).min(last_h);
        if h_node(i) < v_host && i < last_h {
            i += 1;
        }
        if i > 0 && h_node(i - 1) >= v_host {
            i -= 1;
        }
        let mut j = (((v_lead - l_lo) * l_inv).max(0.0) as u64).min(last_l);
        if v_lead >= l_last {
            j = last_l;
        }
        if l_node(j) > v_lead && j > 0 {
            j -= 1;
        }
        if j < last_l && l_node(j + 1) <= v_lead {
            j += 1;
        }
        if h_node(i) < v_host || l_node(j) > v_lead {
            return Err(AccError::OutOfDomain);
        }
        self.node(i, j).ok_or(AccError::OutOfDomain)
    }

    /// Checks every node against the closed form: each stored value at least the exact
    /// `d_safe` at its node. `Err` gives the first node `(i, j)` below it.
    pub fn check(&self) -> Result<(), (u64, u64)> {
        for i in 0..self.host.n {
            for j in 0..self.lead.n {
                let exact = self.model.d_safe(self.host.node(i), self.lead.node(j));
                match (self.node(i, j), exact) {
                    (Some(v), Ok(e)) if f64::from(v) >= e => {}
                    _ => return Err((i, j)),
                }
            }
        }
        Ok(())
    }
}

/// `v` rounded up to `f32`: the smallest `f32` at or above it (`f32::MAX` caps it; a
/// safe-distance value never comes near).
pub fn f32_up(v: f64) -> f32 {
    let f = v as f32;
    if f64::from(f) < v { f.next_up() } else { f }
}
