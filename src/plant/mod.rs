//! The plant: a planar two-link arm driven by DC motors (model.md §1), its
//! desired trajectory and its disturbances (model.md §2).

pub mod model;
pub mod signal;

pub use model::{
    coriolis_matrix, friction, gravity, link_acceleration, mass_matrix, mass_matrix_at_cos, mechanical_energy, plant_derivative,
    potential_energy, ArmParams, State, N_JOINTS, N_PARAMS, PARAM_NAMES,
};
pub use signal::{Disturbance, JointSines, Reference, Sines, MAX_HARMONICS};
