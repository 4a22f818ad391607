//! Dense matching on either backend: [`PairMatcher`] (made once for a size, kept from frame
//! to frame), [`match_pair`] for a pair rectified by this crate (with its source masks) and
//! [`match_images`] for one rectified elsewhere. On the CPU the fast matcher
//! ([`crate::stereo::fast`]) or, for penalties beyond its bytes, the reference twin; on the GPU
//! `shaders/sgm.wgsl` ([`gpu::StereoMatcher`]).

use crate::backend::Backend;
use crate::error::Result;
use crate::gpu;
use crate::io::image_io::Image8;
use crate::io::pfm::FloatImage;
use crate::rectify::{RectificationMap, VirtualStereo};
use crate::stereo::{
    check_max_disparity, check_pair_size, cpu, fast, luma, luma_into, triangulate_all, DisparitySigma, SgmParams,
    StereoResult,
};

/// Match a rectified pair (same size as `rect`) on the CPU; `maps` say which virtual pixels
/// have a source in each camera.
pub fn match_pair(
    rect: &VirtualStereo,
    left: &Image8,
    right: &Image8,
    maps: &[RectificationMap; 2],
    params: &SgmParams,
) -> Result<StereoResult> {
    match_pair_on(rect, left, right, maps, params, Backend::Cpu)
}

/// [`match_pair`] on either backend: [`Backend::Gpu`] opens a
/// headless device and runs `shaders/sgm.wgsl` (a real-time app keeps a
/// [`gpu::StereoMatcher`] on its own device instead).
pub fn match_pair_on(
    rect: &VirtualStereo,
    left: &Image8,
    right: &Image8,
    maps: &[RectificationMap; 2],
    params: &SgmParams,
    backend: Backend,
) -> Result<StereoResult> {
    let [w, h] = rect.size;
    let (gl, gr) = (luma(left), luma(right));
    let (vl, vr) = (maps[0].source_mask(), maps[1].source_mask());
    let disp = disparities_on((&gl, &vl), (&gr, &vr), w as usize, h as usize, params, backend)?;
    Ok(triangulate_all(rect, &disp, left, &DisparitySigma::of_maps(maps), params.max_depth_error))
}

/// Disparities (x_L − x_R, ∞ unknown) of a gray pair with its source masks, on `backend`.
fn disparities_on(
    left: (&[u8], &[bool]),
    right: (&[u8], &[bool]),
    w: usize,
    h: usize,
    params: &SgmParams,
    backend: Backend,
) -> Result<Vec<f32>> {
    Engine::new(w as u32, h as u32, params, backend)?.disparities(left, right, w, h)
}

/// Match a pair rectified elsewhere (e.g. by a [`gpu::StereoRectifier`] in the
/// user's app), given as images only: every pixel counts as having a source. The disparity
/// (x_L − x_R in pixels, ∞ where unknown); an error naming `--left`/`--right` where the
/// sizes differ. One call, one [`PairMatcher`]: a caller with a stream of pairs keeps one.
pub fn match_images(left: &Image8, right: &Image8, params: &SgmParams, backend: Backend) -> Result<FloatImage> {
    check_pair_size(left, right)?;
    PairMatcher::new(left.width, left.height, params, backend)?.match_images(left, right)
}

/// A matcher for pairs of one size whose buffers (on the CPU) or device resources (on the
/// GPU) are made once: what a real-time caller keeps from frame to frame.
pub struct PairMatcher {
    width: u32,
    height: u32,
    /// Every pixel counts as having a source.
    all: Vec<bool>,
    /// The pair's luma where it comes in colour (kept from frame to frame).
    luma: [Vec<u8>; 2],
    engine: Engine,
}

enum Engine {
    Fast(fast::FastMatcher),
    /// Penalties beyond the fast path's bytes: the reference twin.
    Reference(SgmParams),
    Gpu {
        matcher: Box<gpu::StereoMatcher>,
        _device: Box<gpu::GpuContext>,
    },
}

impl Engine {
    fn new(width: u32, height: u32, params: &SgmParams, backend: Backend) -> Result<Self> {
        Ok(match backend {
            Backend::Cpu => match fast::FastMatcher::new(width as usize, height as usize, params) {
                Some(m) => Engine::Fast(m),
                None => Engine::Reference(*params),
            },
            Backend::Gpu => {
                let (matcher, ctx) = gpu::StereoMatcher::headless(width, height, params)?;
                Engine::Gpu { matcher: Box::new(matcher), _device: Box::new(ctx) }
            }
        })
    }

    fn disparities(&mut self, left: (&[u8], &[bool]), right: (&[u8], &[bool]), w: usize, h: usize) -> Result<Vec<f32>> {
        Ok(match self {
            Engine::Fast(m) => m.match_gray_owned(left, right)?,
            Engine::Reference(p) => {
                let cl = cpu::census::census(left.0, left.1, w, h);
                let cr = cpu::census::census(right.0, right.1, w, h);
                let s = cpu::sgm::aggregate(&cl, &cr, left.0, w, h, p);
                cpu::sgm::disparities(&s, &cl, (left.0, right.0), w, h, p).0
            }
            Engine::Gpu { matcher, .. } => matcher.match_gray(left, right)?,
        })
    }
}

impl PairMatcher {
    /// A matcher for `width × height` pairs on `backend` (the GPU one on a headless device
    /// of its own).
    pub fn new(width: u32, height: u32, params: &SgmParams, backend: Backend) -> Result<Self> {
        check_max_disparity(params.max_disparity)?;
        let engine = Engine::new(width, height, params, backend)?;
        let all = vec![true; width as usize * height as usize];
        Ok(PairMatcher { width, height, all, luma: [Vec::new(), Vec::new()], engine })
    }

    /// The left disparity map of a rectified pair (gray or colour) of the matcher's size; an
    /// error naming `--left`/`--right` where a size differs. On the CPU the map the sweep
    /// wrote is handed over, not copied.
    pub fn match_images(&mut self, left: &Image8, right: &Image8) -> Result<FloatImage> {
        for (name, image) in [("left", left), ("right", right)] {
            if (image.width, image.height) != (self.width, self.height) {
                return Err(crate::Error::InvalidArgument {
                    name: name.to_string(),
                    message: format!(
                        "{}×{}, the matcher was made for {}×{} pairs",
                        image.width, image.height, self.width, self.height
                    ),
                });
            }
        }
        let (w, h) = (self.width as usize, self.height as usize);
        // a gray image is its own luma
        for (image, buffer) in [left, right].into_iter().zip(&mut self.luma) {
            if image.channels != 1 {
                luma_into(image, buffer);
            }
        }
        let [gl, gr] = [left, right].map(|image| image.channels == 1);
        let gl: &[u8] = if gl { &left.data } else { &self.luma[0] };
        let gr: &[u8] = if gr { &right.data } else { &self.luma[1] };
        let disp = self.engine.disparities((gl, &self.all), (gr, &self.all), w, h)?;
        Ok(FloatImage::new(self.width, self.height, disp))
    }
}
