//! Calibration of a fish-eye stereo rig (paper section 2 and 4): observations,
//! initialisation without a guess, and the self-calibrating bundle adjustment with model
//! selection.

pub mod observations;

pub use linalg::{exp_so3, log_so3};
pub use observations::{Observation, Observations, View};
pub mod bundle;
pub mod calibrate;
pub mod init;
pub(crate) mod linalg;
mod model_fit;
mod quality;
pub mod report;
pub(crate) mod stats;
