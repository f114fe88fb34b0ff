//! Set-based reachability: intervals with outward rounding and zonotopes whose operations
//! enclose their exact results, for the occupancy of a controlled vehicle.

pub mod interval;
pub mod linear;
pub mod zonotope;

pub use interval::Interval;
pub use linear::{LinearError, LinearStep, StepSets};
pub use zonotope::{IntervalMatrix, SetError, Zonotope};
