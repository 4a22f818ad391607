//! `fisheye-stereo info`.

use fisheye_stereo::Error;

/// Print the GPU adapter wgpu finds (lavapipe on a machine without a GPU)
#[derive(clap::Args)]
pub struct Args {}

pub fn run(args: Args) -> Result<(), Error> {
    let Args {} = args;
    let ctx = fisheye_stereo::gpu::GpuContext::headless()?;
    say!("GPU adapter: {}", ctx.describe());
    Ok(())
}
