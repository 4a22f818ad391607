//! Calibration of a fish-eye stereo rig (paper section 2 and 4): observations, synthetic
//! data with known truth, initialisation without a guess, and the self-calibrating bundle
//! adjustment.

pub mod observations;
pub mod synth;

pub use observations::{Observation, Observations, View};
pub mod bundle;
pub mod calibrate;
pub mod init;
pub mod linalg;
pub mod report;
pub mod stats;
pub mod sweep;
