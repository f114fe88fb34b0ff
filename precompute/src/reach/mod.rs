//! Set-based reachability: intervals with outward rounding and zonotopes whose operations
//! enclose their exact results, for the occupancy of a controlled vehicle.

pub mod interval;
pub mod jet;
pub mod linear;
pub mod nonlinear;
pub mod occupancy;
pub mod vehicle;
pub mod zonotope;

pub use interval::Interval;
pub use jet::{Jet, Scalar};
pub use linear::{LinearError, LinearStep, StepSets};
pub use nonlinear::{ClosedLoop, NonlinearError, Settings};
pub use vehicle::Vehicle;
pub use zonotope::{Frame, IntervalMatrix, SetError, Zonotope};
