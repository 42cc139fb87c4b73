//! The paper's two controllers (model.md §4, §5), the monitoring of the
//! bounding condition along a trajectory (model.md §6), and the theory that
//! predicts the ultimate bound (model.md §7).

pub(crate) mod drive;
pub(crate) mod laws;
pub(crate) mod theory;

pub use drive::{Drive, VelocityEstimate};
pub(crate) use laws::fictitious_current;
pub use laws::{
    control, fictitious_current_with_rate, monitor, monitor_applied, Controller, ErrorState, Law, Observation, RhoL, RhoLBox, RobustLaw,
    Signals, Tracking,
};
