//! The fast CPU matcher: the reference twin's method (census 7×7, Hamming costs, SGM, winner
//! takes all, parabola sub-pixel, left-right check, texture and uniqueness tests, intensity
//! refinement, speckle filter — `stereo::cpu::{census, sgm}`) restructured for speed, with the
//! same disparities bit for bit for either path set (tests/stereo.rs compares the maps): byte
//! path costs (exact where [`supports`] the parameters), a downward sweep of five paths that
//! needs no cost volume, pipelined over two threads, and kernels built per instruction set.
//! docs/matcher.md says how and why, what it costs in memory, and what was tried.
//!
//! The stages, one file each (libSGM's layout): `census.rs` (byte planes of a row), `costs.rs`
//! (C(x, 0..D)), `paths.rs` (the producer's paths), `finish.rs` (→ ←, S, winners, left-right
//! check), `refine.rs` (intensity refinement), `scheduler.rs` (the two threads), `rows.rs`
//! (what they hand over), `cross.rs` (the second path set), `kernels.rs` (instruction sets and
//! dispatch), `registers.rs` (the AVX2 register kernels); this file the matcher that chains them.
// the kernels index several slices by one pixel index
#![allow(clippy::needless_range_loop)]

use crate::stereo::cpu::census::INVALID;
use crate::stereo::cpu::sgm::{p2_for, SgmParams, SgmPaths, SpeckleRegions};
use rayon::prelude::*;
use std::collections::VecDeque;
use std::sync::{mpsc, Mutex};

mod census;
mod costs;
mod cross;
mod finish;
mod kernels;
mod paths;
mod refine;
#[cfg(target_arch = "x86_64")]
mod registers;
mod rows;
mod scheduler;
mod texture;

use census::*;
use costs::*;
use cross::*;
use finish::*;
use paths::*;
use refine::*;
use rows::*;
use scheduler::*;
use texture::*;

pub use kernels::Kernels;
pub use refine::refine_on_intensities;

/// Row buffers in flight between the two threads of the downward sweep.
pub const RING: usize = 6;

pub use scheduler::HANDOVER_ROUND_TRIP;

/// How the downward sweep's producer thread hands each row's path sums (w × D u16) to the
/// consumer thread; the disparities are the same bit for bit either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Handover {
    /// Chosen at each frame: [`Handover::Streamed`] where a round trip between the two
    /// threads takes longer than [`HANDOVER_ROUND_TRIP`] (their cores share no cache), else
    /// [`Handover::Cached`].
    #[default]
    Auto,
    /// Plain stores: the consumer reads the sums from the cache both cores share.
    Cached,
    /// Streaming stores past the caches (AVX2 and AVX-512 kernels; the others store plainly):
    /// the consumer reads the sums from memory instead of from the other core's cache,
    /// across dies, where each line costs a round trip between them.
    Streamed,
}

/// Whether the fast path takes `p` (byte path costs): 48 + max(P2, P1 + 1) ≤ 255.
pub fn supports(p: &SgmParams) -> bool {
    48 + p.p2.max(p.p1.saturating_add(1)) as u32 <= 255 && p.max_disparity >= 1
}

/// Left disparities (x_L − x_R, ∞ unknown) of a gray pair with its source masks: equal bit
/// for bit to the reference twin's (`sgm::disparities(&sgm::aggregate(…), …).0`).
/// `None` where [`supports`] refuses `p` (the caller then runs the reference). One-shot:
/// a real-time caller keeps a [`FastMatcher`], whose buffers are allocated once.
pub fn disparities(
    left: (&[u8], &[bool]),
    right: (&[u8], &[bool]),
    width: usize,
    height: usize,
    p: &SgmParams,
) -> Option<Vec<f32>> {
    let mut m = FastMatcher::new(width, height, p)?;
    m.run(left, right);
    Some(m.disparity)
}

/// The fast CPU matcher for `width × height` pairs with its buffers, allocated once
/// (downward paths: 8·w·h bytes of speckle labels, 4·w·h of the map and the sweep's row
/// buffers, [`RING`]·2·w·D bytes of sums and 3·w·(D + 2) of paths (12·w·(D + 2) with the
/// generic kernels, which keep two rows of each) and 18 row inputs of 14·w + 7·D + w·D, all kept
/// from frame to frame, the map unless [`FastMatcher::match_gray_owned`] hands it over; cross
/// paths: 2·w·h·D + 30·w·h bytes, and per frame ≈ 6·w·D bytes per thread).
pub struct FastMatcher {
    width: usize,
    height: usize,
    p: SgmParams,
    isa: Kernels,
    buffers: Buffers,
    disparity: Vec<f32>,
}

enum Buffers {
    Downward {
        /// The sweep's row buffers and labels, kept from frame to frame.
        sweep: Box<SweepState>,
    },
    Cross {
        cl: Vec<u64>,
        cr: Vec<u64>,
        /// The right census with each row reversed: C(x, d) reads it forwards from w − 1 − x.
        crr: Vec<u64>,
        /// The bottom→top and top→bottom paths, [y][x][d].
        up: Vec<u8>,
        down: Vec<u8>,
        /// The texture test per pixel ([`crate::stereo::cpu::sgm::textured_into`]).
        tex: Vec<bool>,
    },
}

impl FastMatcher {
    /// `None` where [`supports`] refuses `p`.
    pub fn new(width: usize, height: usize, p: &SgmParams) -> Option<Self> {
        if !supports(p) {
            return None;
        }
        let n = width * height;
        let isa = Kernels::detected();
        let buffers = match p.paths {
            SgmPaths::Downward => {
                Buffers::Downward { sweep: Box::new(SweepState::new(width, height, p, isa.paths_in_place(p))) }
            }
            SgmPaths::Cross => {
                let volume = n * p.max_disparity;
                // written once here (not calloc'ed), so that no frame touches a fresh page:
                // the kernel's page clearing cost as much as a whole path
                Buffers::Cross {
                    cl: vec![INVALID; n],
                    cr: vec![INVALID; n],
                    crr: vec![INVALID; n],
                    up: vec![1; volume],
                    down: vec![1; volume],
                    tex: vec![true; n],
                }
            }
        };
        // the map is made by the first frame, whose threads touch its pages first
        let disparity = Vec::new();
        Some(FastMatcher { width, height, p: *p, isa, buffers, disparity })
    }

    /// The same matcher with another set of kernels (for tests and comparisons; the
    /// default is [`Kernels::detected`]), `None` where this CPU does not run it.
    pub fn with_kernels(mut self, kernels: Kernels) -> Option<Self> {
        kernels.is_available().then(|| {
            self.isa = kernels;
            self
        })
    }

    /// The same matcher with the downward sweep on the calling thread alone, as on a machine
    /// with one core (the default there); the same disparities (for tests and comparisons).
    pub fn with_one_thread(mut self) -> Self {
        if let Buffers::Downward { sweep } = &mut self.buffers {
            sweep.one_thread = true;
        }
        self
    }

    /// The kernels this matcher runs.
    pub fn kernels(&self) -> Kernels {
        self.isa
    }

    /// The same matcher with the sums handed over as `handover` says (the default,
    /// [`Handover::Auto`], chooses at each frame); the same disparities.
    pub fn with_handover(mut self, handover: Handover) -> Self {
        if let Buffers::Downward { sweep } = &mut self.buffers {
            sweep.handover = handover;
        }
        self
    }

    /// How the last two-thread frame handed its sums over ([`Handover::Cached`] or
    /// [`Handover::Streamed`]) and, where it measured it ([`Handover::Auto`]), the round trip
    /// between its threads; `None` before such a frame (or with cross paths).
    pub fn last_handover(&self) -> Option<(Handover, Option<std::time::Duration>)> {
        match &self.buffers {
            Buffers::Downward { sweep } => sweep.last_handover,
            Buffers::Cross { .. } => None,
        }
    }

    /// Match a gray pair with its source masks (false: no source); the left disparities,
    /// x_L − x_R, ∞ where unknown. An error where the sizes are not the matcher's.
    pub fn match_gray(&mut self, left: (&[u8], &[bool]), right: (&[u8], &[bool])) -> crate::Result<&[f32]> {
        self.check_sizes(left, right)?;
        self.run(left, right);
        Ok(&self.disparity)
    }

    /// [`Self::match_gray`] with the map handed over instead of lent (no copy): the matcher
    /// makes a new one for its next frame.
    pub fn match_gray_owned(&mut self, left: (&[u8], &[bool]), right: (&[u8], &[bool])) -> crate::Result<Vec<f32>> {
        self.check_sizes(left, right)?;
        self.run(left, right);
        Ok(std::mem::take(&mut self.disparity))
    }

    fn check_sizes(&self, left: (&[u8], &[bool]), right: (&[u8], &[bool])) -> crate::Result<()> {
        let n = self.width * self.height;
        for (g, v) in [left, right] {
            if g.len() != n || v.len() != n {
                return Err(crate::Error::InvalidArgument {
                    name: "image".into(),
                    message: format!("{} pixels, the matcher was made for {}×{}", g.len(), self.width, self.height),
                });
            }
        }
        Ok(())
    }

    /// Every pixel of the map is written by the sweep (its left-right check), so a new map
    /// needs no values: it is made zeroed, its pages untouched until the sweep writes them.
    fn run(&mut self, left: (&[u8], &[bool]), right: (&[u8], &[bool])) {
        let (width, height, p, isa) = (self.width, self.height, self.p, self.isa);
        if self.disparity.len() != width * height {
            self.disparity = vec![0.0; width * height];
        }
        let disparity = &mut self.disparity;
        let refine_on_intensities =
            |l: &[u8], r: &[u8], w, h, radius, d: &mut [f32]| refine_with(isa, l, r, w, h, radius, d);
        let speckle = (p.speckle_size, p.speckle_range);
        match &mut self.buffers {
            Buffers::Downward { sweep } => {
                run_downward(isa, left, right, width, height, &p, sweep, disparity);
                let regions = sweep.regions.as_mut();
                // sgm::refine_and_filter with the regions labelled during the sweep: their
                // sizes and the refinement of the rows the sweep left (SweepState::refined)
                // at once, then the small ones removed, rows in parallel
                let ((), ()) = rayon::join(
                    || regions.map_or((), |r| r.count()),
                    || {
                        let refined = &sweep.refined;
                        disparity.par_chunks_mut(width).enumerate().filter(|(y, _)| !refined[*y]).for_each(
                            |(y, row)| refine_row(isa, left.0, right.0, (width, height), p.refine_radius, y, row),
                        )
                    },
                );
                if let Some(regions) = sweep.regions.as_ref() {
                    disparity.par_chunks_mut(width).enumerate().for_each(|(y, row)| {
                        for (x, d) in row.iter_mut().enumerate() {
                            if regions.in_small(y * width + x, p.speckle_size) {
                                *d = f32::INFINITY;
                            }
                        }
                    });
                }
            }
            Buffers::Cross { cl, cr, crr, up, down, tex } => {
                run_cross(isa, left, (cl, cr, crr), width, height, &p, (up, down), right, tex, disparity);
                let pair = Some((left.0, right.0));
                let radius = p.refine_radius;
                crate::stereo::cpu::sgm::refine_and_filter(
                    pair,
                    width,
                    height,
                    radius,
                    speckle,
                    disparity,
                    refine_on_intensities,
                );
            }
        }
    }
}
