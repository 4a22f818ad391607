//! The test bench (cargo feature `testbench`): what the tests, the benches, the demo and the
//! CLI's `demo`, `bench` and `synth` commands are built from — synthetic data with exact
//! truth, renderers, evaluators, sweeps and speed floors. None of it is needed to calibrate,
//! rectify or match; it is kept out of the default build so that the product's API is what
//! `cargo doc` shows.

pub mod bench;
pub mod board_depth;
pub mod board_views;
pub mod demo;
pub mod floor;
pub mod render_scene;
pub mod rng;
pub mod room;
pub mod scene_renderer;
pub mod stereo_eval;
pub mod sweep;
pub mod synth;
pub mod trig;

pub use rng::Rng;
