//! `fisheye-stereo`: a thin command line over the library; each subcommand is a module of
//! `commands/` (its arguments and its `run`).
#![forbid(unsafe_code)]

mod commands;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "fisheye-stereo",
    version,
    about = "Fish-eye stereo: epipolar rectification for lenses up to and beyond 180° (Abraham & Förstner)",
    long_about = "Fish-eye stereo: epipolar rectification for lenses up to and beyond 180°, after Abraham & \
Förstner, 'Fish-Eye-Stereo Calibration and Epipolar Rectification'.\n\n\
Rectification maps both images into a virtual stereo camera whose rows are epipolar lines: \
row y of the left and right images sees the same plane through the baseline. The \
epipolar-equidistant (x' = c·ψ, y' = c·β) and epipolar-stereographic models keep more than \
180° of field; perspective is the classical pinhole rectification.\n\n\
Start with `fisheye-stereo demo --out demo`, then see `fisheye-stereo rectify --help`."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Rectify(commands::rectify::Args),
    Virtual(commands::virtual_camera::Args),
    Demo(commands::demo::Args),
    Stereo(commands::stereo::Args),
    Detect(commands::detect::Args),
    Calibrate(commands::calibrate::Args),
    Match(commands::match_pair::Args),
    Convert(commands::convert::Args),
    Board(commands::board::Args),
    Synth(commands::synth::Args),
    Info(commands::info::Args),
    Bench(commands::bench::Args),
}

fn run(cli: Cli) -> Result<(), fisheye_stereo::Error> {
    match cli.command {
        Command::Rectify(args) => commands::rectify::run(args),
        Command::Virtual(args) => commands::virtual_camera::run(args),
        Command::Demo(args) => commands::demo::run(args),
        Command::Stereo(args) => commands::stereo::run(args),
        Command::Detect(args) => commands::detect::run(args),
        Command::Calibrate(args) => commands::calibrate::run(args),
        Command::Match(args) => commands::match_pair::run(args),
        Command::Convert(args) => commands::convert::run(args),
        Command::Board(args) => commands::board::run(args),
        Command::Synth(args) => commands::synth::run(args),
        Command::Info(args) => commands::info::run(args),
        Command::Bench(args) => commands::bench::run(args),
    }
}

/// The Vulkan loader's window-system probes print `error: XDG_RUNTIME_DIR is invalid or not
/// set` on a headless machine although nothing is wrong; with a private runtime folder they
/// stay quiet. Called first, while the process has one thread.
#[cfg(unix)]
fn quiet_window_system_probes() {
    let valid = std::env::var_os("XDG_RUNTIME_DIR").map(std::path::PathBuf::from).is_some_and(|p| p.is_dir());
    if valid {
        return;
    }
    let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
    let dir = std::env::temp_dir().join(format!("fisheye-stereo-runtime-{user}"));
    let made = std::fs::create_dir_all(&dir).is_ok() && {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok()
    };
    if made {
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}

#[cfg(not(unix))]
fn quiet_window_system_probes() {}

fn main() -> ExitCode {
    quiet_window_system_probes();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", commands::cli_words(&e.to_string()));
            ExitCode::FAILURE
        }
    }
}
