//! The paper's two controllers (model.md §4, §5), the monitoring of the
//! bounding condition along a trajectory (model.md §6), and the theory that
//! predicts the ultimate bound (model.md §7).

pub mod laws;
pub mod theory;

pub use laws::{
    control, control_corrective, control_robust, fictitious_current, fictitious_current_with_rate, monitor, robust_voltage, Controller,
    ErrorState, Law, Observation, RhoL, RhoLBox, RobustLaw, Signals, Tracking,
};
