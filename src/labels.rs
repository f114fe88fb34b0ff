//! What each axis of a table is called and measured in, for `inspect` and the pictures: the
//! table's own labels (format 1.1), else the model's state names and units, else a capture-set
//! table's state and inputs in flight, else `axis I`.

use reachtab_runtime::Table;
use reachtab_runtime::models::ModelId;

/// An axis's name and unit (the unit may be empty).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Label {
    pub(crate) name: String,
    pub(crate) unit: String,
}

impl Label {
    /// `name [unit]`, or the name alone when there is no unit.
    pub(crate) fn text(&self) -> String {
        if self.unit.is_empty() { self.name.clone() } else { format!("{} [{}]", self.name, self.unit) }
    }
}

/// One label per axis of `table`.
pub(crate) fn axis_labels(table: &Table<'_>) -> Vec<Label> {
    let model = ModelId::from_u32(table.model_id());
    let capture = table.kind() == reachtab_runtime::TableKind::CaptureSet;
    table
        .axis_labels()
        .iter()
        .enumerate()
        .map(|(i, stored)| {
            if !stored.name().is_empty() {
                return Label { name: stored.name().into(), unit: stored.unit().into() };
            }
            if let Some(m) = model
                && let (Some(n), Some(u)) = (m.state_names().get(i), m.state_units().get(i))
            {
                return Label { name: (*n).into(), unit: (*u).into() };
            }
            if capture {
                let (name, unit) = match i {
                    0 => ("p1".into(), "mm"),
                    1 => ("v1".into(), "mm/s"),
                    2 => ("p2".into(), "mm"),
                    3 => ("v2".into(), "mm/s"),
                    k => (format!("in_flight_{}", k - 3), "mm/s²"),
                };
                return Label { name, unit: unit.into() };
            }
            Label { name: format!("axis {i}"), unit: stored.unit().into() }
        })
        .collect()
}
