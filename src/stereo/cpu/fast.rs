//! The fast CPU matcher: the reference twin's method (census 7×7, Hamming costs, SGM,
//! winner takes all, parabola sub-pixel, left-right check, texture and uniqueness tests,
//! intensity refinement, speckle filter — `census.rs`, `sgm.rs`) restructured for speed, with
//! the same result bit for bit for either path set (tests/stereo.rs compares the disparity
//! maps).
//!
//! What changed, and why it is still exact:
//! * Path costs are bytes. L(p, d) ≤ C + P2' ≤ 48 + P2' and min_d L ≤ 48, so with
//!   48 + max(P2, P1 + 1) ≤ 255 ([`supports`]) no value leaves a byte; P1 additions saturate,
//!   which cannot change a minimum taken with m + P2' ≤ 255. Bytes give 32 disparities per
//!   AVX2 instruction (16 with SSE2): the disparity loops are written as plain slice loops
//!   without branches, which LLVM vectorises. Sums of paths are u16 (≤ 5·255).
//! * [`SgmPaths::Downward`] (the default): the census is kept as 6 byte planes (plane j
//!   holds comparisons 8j..8j + 7), the right one reversed and padded by D invalid pixels
//!   per row, so C(x, 0..D) is 6 XOR + byte-popcount passes over contiguous bytes plus one
//!   max with 48 where the right pixel is invalid (a Hamming distance is ≤ 48, so the max
//!   is exact) — no branch per disparity. Every path comes from above or from the side,
//!   so one sweep from the top needs the row above only: no cost volume, no path volume.
//!   Two threads pipeline the rows through a ring of [`RING`] row buffers: the producer
//!   runs a row's ↓ ↘ → paths (the first two need the row above), the consumer its ↙ and
//!   ← paths, S, both winner-takes-alls, the left-right check and the row's speckle labels
//!   (`sgm::SpeckleRegions`, a union-find in raster order); with the register kernels
//!   (`registers.rs`) ↙ moves to the producer. A row's inputs — both images' census planes
//!   of the row and its costs C(x, ·) — are made in the sweep by whichever thread gets to
//!   the row first: whenever the producer's next row is not there yet, the consumer makes
//!   the inputs of a row up to [`RING`] + 2 ahead of its own (the producer makes a row
//!   itself that nobody has taken), else refines one of its finished rows on the
//!   intensities (a pixel's refinement needs its own disparity only; speckles are labelled
//!   before it, on the map as matched); its row's texture test it makes as it finishes
//!   the row. So the two threads' shares follow their speeds on any CPU, and the producer's
//!   fixed share is its paths alone. Fixed splits (census of all rows on both threads before
//!   the sweep, costs in the producer, 3 rows of 8 refined in the consumer) balanced them
//!   with AVX-512 BITALG (1184×1206×64, 2 cores: ≈ 32 ms each on a quiet machine), but on a
//!   Zen 1 without it the producer took 1.5× the consumer's time; there the consumer now
//!   makes all row inputs and refines most rows in the sweep (kept matcher 140 → 127 ms,
//!   `match --repeat` and benches/match_vs_opencv.py time it). A thread that waits spins
//!   briefly, then yields its core, then sleeps: with a busy loop on one of the two cores,
//!   spinning made the kept matcher 3.4× slower (OpenCV 1.6×), yielding 1.65×. The
//!   consumer prefetches its costs and sums 8 pixels ahead (they were written on the other
//!   core; without it the frame took 84.6 instead of 64.8 ms at best, and RING 3 or 12 no
//!   faster than 6). The result does not depend on the threads: each row is computed in one
//!   fixed order. After the sweep the regions' sizes and the remaining refinement (an AVX2
//!   twin of `sgm::refine_on_intensities`, two window rows per instruction) run at once,
//!   then the small regions go, rows in parallel. The row inputs are a pool of 18 buffers
//!   that go round (maker → producer → consumer → free, under one mutex, one lock per
//!   step), not planes of the whole image. The matcher keeps all of it from frame to frame
//!   ([`FastMatcher`]): [`RING`]·2·w·D bytes of path sums + 18 row inputs (14·w + 7·D +
//!   w·D bytes each) + 8·w·h of labels + the map: 39 MB for the whole `match` process on
//!   1184×1206×64 (PNGs and outputs included; 60 MB with whole-image census planes),
//!   against 240 MB with `--paths cross`. A census row is made 32 pixels a block with each
//!   plane in a register (AVX2: 71 M → 31 M instructions a frame).
//! * The winners: where S and d fit 16 bits together (S ≤ 5·(48 + P2'), d < D: the
//!   defaults), both winner-takes-alls are minima of (S << bits | d) over u16 lanes; the
//!   uniqueness test is one more minimum with d − 1..=d + 1 set aside; the right winners
//!   go to 4 arrays by x mod 4 (a run beside the last one's stores cannot be forwarded).
//! * Tried and dropped (measured, 2 cores): AVX-512 builds of the same loops (LLVM's 512-bit
//!   code was slower for the consumer, no faster for the producer on this machine); loop
//!   lengths fixed at compile time for D = 32, 64, 96, 128 (no gain, the consumer 2× slower);
//!   the → path as bytes instead of added to the u16 sums (slower); the generic bodies with
//!   BITALG's popcount alone (no faster: their time went to bounds checks and spills, which
//!   the register kernels removed); ↙ in the consumer with the register kernels, or all
//!   refinement in it or after the sweep (each slower in alternating runs); on AVX2 alone,
//!   the right planes split into nibbles once per row so that a byte's popcount is one
//!   table look-up without the XOR, or carry-save adders over the six planes (half the
//!   shuffles): neither faster on a Zen 1, where the shuffles are not the bound; the
//!   refinement on window rows widened to u16 once per row (loads instead of lane shifts:
//!   the widening cost more than it saved: consumer 34.5 → 37.2 ms).
//! * [`SgmPaths::Cross`] (the GPU's set): the two vertical paths are byte volumes (w·h·D
//!   each, computed at once on two threads), their costs computed on the way; then each row,
//!   in parallel, recomputes its costs, runs the two horizontal paths, sums S in a row buffer
//!   and takes both winner-takes-alls and the left-right check. Peak ≈ 2·w·h·D bytes: 183 MB
//!   for 1184×1206×64. Layouts tried and measured for it on 2 cores (1184×1206, 64
//!   disparities): one volume with per-row joins across strips (the pool's wake-ups cost
//!   more than the rows' work, 440 ms), the same with sequential rows (370 ms, but rows do
//!   not scale with cores), four byte volumes (420 ms, memory-bound); this layout 370–400 ms.
//! * Instruction sets ([`Kernels`], chosen at run time by `is_x86_feature_detected!`): on
//!   x86-64 the generic bodies are compiled twice, for AVX2 + POPCNT and for the baseline
//!   (SSE2); other targets use the portable build. For the downward sweep with D = 32·K
//!   (K ≤ 4, the defaults' 64 among them) both row kernels are also written with AVX2
//!   intrinsics (`registers.rs`): each pixel's K registers stay in registers, the → and ←
//!   predecessors too, with a third of the generic bodies' instructions; there the byte
//!   popcount is AVX-512 BITALG's one instruction where the CPU has it. The crate's only
//!   `unsafe` is the call of these builds after that check (a `#[target_feature]` function
//!   is unsafe to call from code without it); no SIMD crate: `std::arch` has every
//!   intrinsic used, and LLVM vectorises the generic byte loops for either set.
#![allow(clippy::needless_range_loop)]

use super::census::INVALID;
use super::sgm::{p2_for, SgmParams, SgmPaths, SpeckleRegions};
use rayon::prelude::*;
use std::collections::VecDeque;
use std::sync::{mpsc, Mutex};

#[cfg(target_arch = "x86_64")]
mod registers;

/// Row buffers in flight between the two threads of the downward sweep.
pub const RING: usize = 6;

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
    Some(std::mem::take(&mut m.disparity))
}

/// The fast CPU matcher for `width × height` pairs with its buffers, allocated once
/// (downward paths: 8·w·h bytes of speckle labels, 4·w·h of the map and the sweep's row
/// buffers, [`RING`]·2·w·D + 7·w·D bytes and 18 row inputs of 14·w + 7·D + w·D, all kept
/// from frame to frame; cross paths: 2·w·h·D + 30·w·h bytes, and per frame ≈ 6·w·D bytes per
/// thread).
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
        /// The texture test per pixel ([`super::sgm::textured_into`]).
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
        let buffers = match p.paths {
            SgmPaths::Downward => Buffers::Downward { sweep: Box::new(SweepState::new(width, height, p)) },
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
        let disparity = vec![f32::INFINITY; n];
        Some(FastMatcher { width, height, p: *p, isa: Kernels::detected(), buffers, disparity })
    }

    /// The same matcher with another set of kernels (for tests and comparisons; the
    /// default is [`Kernels::detected`]), `None` where this CPU does not run it.
    pub fn with_kernels(mut self, kernels: Kernels) -> Option<Self> {
        kernels.is_available().then(|| {
            self.isa = kernels;
            self
        })
    }

    /// The kernels this matcher runs.
    pub fn kernels(&self) -> Kernels {
        self.isa
    }

    /// Match a gray pair with its source masks (false: no source); the left disparities,
    /// x_L − x_R, ∞ where unknown. An error where the sizes are not the matcher's.
    pub fn match_gray(&mut self, left: (&[u8], &[bool]), right: (&[u8], &[bool])) -> crate::Result<&[f32]> {
        let n = self.width * self.height;
        for (g, v) in [left, right] {
            if g.len() != n || v.len() != n {
                return Err(crate::Error::InvalidArgument {
                    name: "image".into(),
                    message: format!("{} pixels, the matcher was made for {}×{}", g.len(), self.width, self.height),
                });
            }
        }
        self.run(left, right);
        Ok(&self.disparity)
    }

    fn run(&mut self, left: (&[u8], &[bool]), right: (&[u8], &[bool])) {
        let (width, height, p, isa) = (self.width, self.height, self.p, self.isa);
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
                super::sgm::refine_and_filter(pair, width, height, radius, speckle, disparity, refine_on_intensities);
            }
        }
    }
}

/// What the downward sweep keeps from frame to frame: its row buffers in flight, the rows
/// of paths across rows, the consumer's scratch and the speckle labels (no frame allocates
/// or clears them: every row overwrites what it reads).
struct SweepState {
    jobs: Vec<RowJob>,
    paths: (PathRow, PathRow),
    scratch: FinishScratch,
    regions: Option<SpeckleRegions>,
    /// The row above the consumer's, as matched (for the speckle labels).
    above: Vec<f32>,
    /// Per row, whether the consumer refined it during the sweep, in time it would
    /// otherwise have waited for the producer (the rest is refined after the sweep).
    refined: Vec<bool>,
    /// The consumer's texture test of its row (`sgm::textured_row`: column sums, result).
    texture: (Vec<u16>, Vec<bool>),
    /// Census rows not in use ([`CENSUS_ROWS`] in all: the others are in flight).
    census_rows: Vec<CensusRow>,
    /// Each thread's scratch for the right census rows it makes.
    census_scratch: [CensusScratch; 2],
}

impl SweepState {
    fn new(width: usize, height: usize, p: &SgmParams) -> Self {
        let nd = p.max_disparity;
        SweepState {
            jobs: (0..RING).map(|_| RowJob::new(width * nd)).collect(),
            paths: (PathRow::new(width, nd), PathRow::new(width, nd)),
            scratch: FinishScratch::new(width, nd),
            regions: (p.speckle_size > 0).then(|| SpeckleRegions::new(width, height, p.speckle_range)),
            above: vec![f32::INFINITY; width],
            refined: vec![false; height],
            texture: (vec![0; width], vec![false; width]),
            census_rows: (0..CENSUS_ROWS).map(|_| CensusRow::new(width, nd)).collect(),
            census_scratch: [(); 2].map(|()| (vec![0; 6 * width], vec![false; width])),
        }
    }
}

/// The downward sweep (module docs) into `disparity`, before refinement and speckles; the
/// speckle regions of the map (as matched) in `state.regions`, labelled row by row as the
/// rows finish, where the filter is on.
#[allow(clippy::too_many_arguments)]
fn run_downward(
    isa: Kernels,
    left: (&[u8], &[bool]),
    right: (&[u8], &[bool]),
    width: usize,
    height: usize,
    p: &SgmParams,
    state: &mut SweepState,
    disparity: &mut [f32],
) {
    let nd = p.max_disparity;
    let gray = left.0;
    let plane = width * nd;
    let SweepState { jobs, paths, scratch, regions, above, refined, texture, census_rows, census_scratch } = state;
    refined.fill(false);
    // a sweep that stopped early may have kept buffers in flight: make them again
    jobs.resize_with(RING, || RowJob::new(plane));
    census_rows.resize_with(CENSUS_ROWS, || CensusRow::new(width, nd));
    // the census rows, made in the sweep by whichever thread gets to a row first
    let census = Mutex::new(CensusQueue {
        next: 0,
        free: std::mem::take(census_rows),
        ready: VecDeque::with_capacity(CENSUS_ROWS),
    });
    let census = &census;
    let make_census = move |y: usize, mut row: CensusRow, scratch: &mut CensusScratch| {
        isa.census_planes_row(left.0, left.1, width, height, y, &mut row.left, &mut row.left_ok);
        isa.census_planes_row(right.0, right.1, width, height, y, &mut scratch.0, &mut scratch.1);
        reverse_padded(&scratch.0, &scratch.1, width, nd, &mut row.right);
        let mut costs = std::mem::take(&mut row.costs);
        isa.costs_row(&row.inputs(gray, width, y), p, &mut costs);
        row.costs = costs;
        row
    };
    let [producer_scratch, consumer_scratch] = census_scratch;
    let mut produce = move |paths: &mut (PathRow, PathRow), job: &mut RowJob, y: usize| {
        // row y's census: made here unless the consumer has taken it (then it comes); a
        // free buffer comes back from the consumer as it finishes a row
        let mut waits = 0;
        let row = loop {
            let mut queue = lock(census);
            if queue.ready.front().is_some_and(|&(r, _)| r == y) {
                break queue.ready.pop_front().expect("just seen").1;
            }
            if queue.next == y {
                if let Some(row) = queue.free.pop() {
                    queue.next += 1;
                    drop(queue);
                    break make_census(y, row, producer_scratch);
                }
            }
            drop(queue);
            wait_a_little(&mut waits);
        };
        let (prev, cur) = (&paths.0, &mut paths.1);
        isa.downward_paths(&row.inputs(gray, width, y), p, prev, cur, &row.costs, &mut job.partial);
        job.y = y;
        std::mem::swap(&mut paths.0, &mut paths.1);
        row
    };
    let (columns, texture_row) = texture;
    let mut consume = |scratch: &mut FinishScratch, job: &mut RowJob, row: CensusRow, lrow: &mut [f32]| {
        let y = job.y;
        super::sgm::textured_row(gray, width, height, p.texture_threshold, y, texture_row, columns);
        let left_ok = &row.left_ok;
        let rows = FinishRow { image: gray, y, gray: &gray[width * y..width * (y + 1)], left_ok, tex: texture_row };
        isa.finish_downward(&rows, &row.costs, &mut job.partial, p, scratch, lrow);
        if let Some(r) = regions.as_mut() {
            r.add_row(y, lrow, (y > 0).then_some(&above[..]));
            above.copy_from_slice(lrow);
        }
        lock(census).free.push(row);
    };
    let rows = disparity.chunks_exact_mut(width);
    if std::thread::available_parallelism().map_or(1, |n| n.get()) < 2 || height < 2 {
        let job = &mut jobs[0];
        for (y, lrow) in rows.enumerate() {
            let row = produce(paths, job, y);
            consume(scratch, job, row, lrow);
        }
        census_rows.append(&mut lock(census).free);
        return;
    }
    // the producer (↓ ↘ ↙ → paths) on a thread of its own, the rest here; buffers go round
    let (full_tx, full_rx) = mpsc::sync_channel::<(RowJob, CensusRow)>(RING);
    let (free_tx, free_rx) = mpsc::sync_channel::<RowJob>(RING);
    for job in jobs.drain(..) {
        free_tx.send(job).expect("the receiver is alive");
    }
    std::thread::scope(|scope| {
        let producer = scope.spawn(move || {
            for y in 0..height {
                let Some(mut job) = receive(&free_rx, || false) else { break };
                let row = produce(paths, &mut job, y);
                if full_tx.send((job, row)).is_err() {
                    break;
                }
            }
            // the buffers come back to it: the next frame uses them again
            free_rx
        });
        // rows matched here and not yet refined, the latest last (speckles are labelled
        // before the refinement, on the map as matched)
        let mut unrefined: Vec<(usize, &mut [f32])> = Vec::with_capacity(height);
        for (y, lrow) in rows.enumerate() {
            // while the producer's next row is not there: census rows ahead of it (which
            // it would make itself), else the refinement of a finished row; this thread's
            // share of the work then follows the two threads' speeds on any CPU
            let idle = || {
                let ahead = {
                    let mut queue = lock(census);
                    let r = queue.next;
                    if r < height && r <= y + CENSUS_AHEAD {
                        queue.free.pop().map(|row| {
                            queue.next += 1;
                            (r, row)
                        })
                    } else {
                        None
                    }
                };
                if let Some((r, row)) = ahead {
                    let row = make_census(r, row, consumer_scratch);
                    lock(census).ready.push_back((r, row));
                    return true;
                }
                match unrefined.pop() {
                    Some((y, row)) => {
                        refine_row(isa, left.0, right.0, (width, height), p.refine_radius, y, row);
                        refined[y] = true;
                        true
                    }
                    None => false,
                }
            };
            let Some((mut job, row)) = receive(&full_rx, idle) else { break };
            consume(scratch, &mut job, row, lrow);
            // the producer may have stopped and dropped its end: nothing to hand back then
            let _ = free_tx.send(job);
            unrefined.push((y, lrow));
        }
        match producer.join() {
            Ok(free_rx) => jobs.extend(free_rx.try_iter()),
            Err(panic) => std::panic::resume_unwind(panic),
        }
    });
    // the census rows come back too (any the consumer made beyond a stopped sweep's rows)
    let mut queue = lock(census);
    census_rows.append(&mut queue.free);
    census_rows.extend(queue.ready.drain(..).map(|(_, row)| row));
}

/// How many rows beyond its own the consumer makes census rows for the producer (which is
/// up to [`RING`] rows ahead of it).
const CENSUS_AHEAD: usize = RING + 2;

/// Census rows a sweep has: the producer's, its ring's, the consumer's and those the
/// consumer makes ahead.
const CENSUS_ROWS: usize = 2 * RING + 6;

/// A thread's scratch for a row of right planes before [`reverse_padded`].
type CensusScratch = (Vec<u8>, Vec<bool>);

/// A row's census: the left planes ([j][x], 6 planes), whether the left census is valid,
/// and the right census reversed and padded ([j][k] over 7 planes of w + D: planes 0..6
/// at k = w − 1 − x, plane 6 is 48 where the pixel is invalid (or k ≥ w), else 0).
struct CensusRow {
    left: Vec<u8>,
    left_ok: Vec<bool>,
    right: Vec<u8>,
    /// C(x, d) of the row, [x][d] (w × D).
    costs: Vec<u8>,
}

impl CensusRow {
    fn new(width: usize, nd: usize) -> Self {
        CensusRow {
            left: vec![0; 6 * width],
            left_ok: vec![false; width],
            right: vec![0; 7 * (width + nd)],
            costs: vec![0; width * nd],
        }
    }

    /// The row's census as the producer's kernels take it (`gray`: the left image).
    fn inputs<'a>(&'a self, gray: &'a [u8], width: usize, y: usize) -> DownwardRow<'a> {
        DownwardRow { left: &self.left, left_ok: &self.left_ok, right: &self.right, gray, width, y }
    }
}

/// The census rows of a sweep: the next row nobody has taken, the free buffers, and the
/// rows the consumer made ahead of the producer, in order.
struct CensusQueue {
    next: usize,
    free: Vec<CensusRow>,
    ready: VecDeque<(usize, CensusRow)>,
}

/// The lock of a mutex whose holder cannot leave it inconsistent (a panic there ends the
/// sweep anyway).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A channel's next message, waiting a while before sleeping (a row takes tens of
/// microseconds, a thread's wake-up about as long); while it has not come, `idle` does a
/// piece of other work (false: none left).
fn receive<T>(rx: &mpsc::Receiver<T>, mut idle: impl FnMut() -> bool) -> Option<T> {
    let mut waits = 0;
    while waits < SPINS + YIELDS {
        match rx.try_recv() {
            Ok(v) => return Some(v),
            Err(mpsc::TryRecvError::Empty) => {
                if !idle() {
                    wait_a_little(&mut waits);
                }
            }
            Err(mpsc::TryRecvError::Disconnected) => return None,
        }
    }
    rx.recv().ok()
}

/// Busy waits before a thread yields, and yields before it sleeps ([`receive`]).
const SPINS: u32 = 64;
const YIELDS: u32 = 512;

/// One step of waiting for the other thread: a spin, then (after [`SPINS`]) a yield of
/// the core. Where another thread shares the core — the other half of the pipeline, or
/// the caller's own work — spinning would burn the time slice that thread needs to make
/// what is waited for: with a busy loop beside it on one core, the kept matcher took 3.4×
/// its time instead of OpenCV's 1.6×.
fn wait_a_little(waits: &mut u32) {
    if *waits < SPINS {
        std::hint::spin_loop();
    } else {
        std::thread::yield_now();
    }
    *waits += 1;
}

/// One row in flight: the sum of its ↓ ↘ ↙ → paths (w × D, u16; its costs come with its
/// [`CensusRow`]).
struct RowJob {
    y: usize,
    partial: Vec<u16>,
}

impl RowJob {
    fn new(plane: usize) -> Self {
        RowJob { y: 0, partial: vec![0; plane] }
    }
}

/// A row of the downward paths across rows ([`ACROSS`]) with their minima per pixel; each
/// pixel's slot has D + 2 bytes, 255 at both ends, so that a step reads d − 1 and d + 1
/// without a copy.
struct PathRow {
    paths: [Vec<u8>; 3],
    mins: [Vec<u8>; 3],
    /// The → path's slots (previous pixel, this one), in the producer.
    forward: [Vec<u8>; 2],
    /// The row's P2 per pixel for ↓ ↘ ↙ → (the register kernels compute them for the whole
    /// row first, in vector loops).
    penalties: Vec<[u8; 4]>,
}

impl PathRow {
    fn new(width: usize, nd: usize) -> Self {
        let slots = || vec![u8::MAX; width * (nd + 2)];
        PathRow {
            paths: [slots(), slots(), slots()],
            mins: [vec![0; width], vec![0; width], vec![0; width]],
            forward: [vec![u8::MAX; nd + 2], vec![u8::MAX; nd + 2]],
            penalties: vec![[0; 4]; width],
        }
    }
}

/// Row y's inputs of the downward paths.
struct DownwardRow<'a> {
    left: &'a [u8],
    left_ok: &'a [bool],
    right: &'a [u8],
    gray: &'a [u8],
    width: usize,
    y: usize,
}

/// Row y's inputs of the rest of the downward sweep.
struct FinishRow<'a> {
    /// The whole left image, and the row.
    image: &'a [u8],
    y: usize,
    gray: &'a [u8],
    left_ok: &'a [bool],
    tex: &'a [bool],
}

/// The consumer's buffers: the horizontal paths' two slots, S of one pixel, the row's
/// left winners and the right winners.
struct FinishScratch {
    h: [Vec<u8>; 2],
    /// The ↙ path, row above and this row ([`ACROSS`]`[2]`).
    down_left: (PathRow, PathRow),
    sum: Vec<u16>,
    left_best: Vec<(u16, f32)>,
    right_best: Vec<u32>,
    /// The right winners as (S << bits | d) where [`narrow_shift`] allows it.
    right_narrow: Vec<u16>,
    /// The ← path's P2 per pixel of the row (the register kernels).
    backward_p2: Vec<u8>,
}

impl FinishScratch {
    fn new(width: usize, nd: usize) -> Self {
        FinishScratch {
            h: [vec![u8::MAX; nd + 2], vec![u8::MAX; nd + 2]],
            down_left: (PathRow::new(width, nd), PathRow::new(width, nd)),
            sum: vec![0; nd],
            left_best: vec![(0, f32::INFINITY); width],
            right_best: vec![0; SPREAD * (width + nd)],
            right_narrow: vec![0; SPREAD * (width + nd)],
            backward_p2: vec![0; width],
        }
    }
}

/// Where S and d fit one u16 together, the bits d takes: the winners are then minima of
/// (S << bits | d) over 16-bit lanes, twice as many per instruction as u32. S ≤ 5·(48 + P2')
/// with P2' ≤ max(P2, P1 + 1) (module docs).
fn narrow_shift(p: &SgmParams) -> Option<u32> {
    let bits = usize::BITS - (p.max_disparity.max(2) - 1).leading_zeros();
    let s_max = 5 * (48 + p.p2.max(p.p1.saturating_add(1)) as u32);
    ((s_max << bits) + (1 << bits) - 1 < u16::MAX as u32).then_some(bits)
}

/// The right winners of a row are spread over this many arrays by x mod SPREAD and
/// merged at the end (a minimum in any order is the same): pixel x updates the run of D
/// values one place beside x + 1's, and loads that straddle stores still in flight cannot
/// be forwarded, which stalled every pixel.
const SPREAD: usize = 4;

/// The Cross layout (module docs) into `disparity`, before refinement and speckles.
#[allow(clippy::too_many_arguments)]
fn run_cross(
    isa: Kernels,
    left: (&[u8], &[bool]),
    (cl, cr, crr): (&mut [u64], &mut [u64], &mut [u64]),
    width: usize,
    height: usize,
    p: &SgmParams,
    (up, down): (&mut [u8], &mut [u8]),
    right: (&[u8], &[bool]),
    tex: &mut [bool],
    disparity: &mut [f32],
) {
    let p = *p;
    let nd = p.max_disparity;
    let gray = left.0;
    // the byte planes of the downward layout, packed: plane j is bits 47 − 8j..40 − 8j of
    // census::census (the first comparison in the top bit of both)
    let census = |(gray, valid): (&[u8], &[bool]), out: &mut [u64]| {
        out.par_chunks_mut(width).enumerate().for_each_init(
            || (vec![0u8; 6 * width], vec![false; width]),
            |(planes, ok), (y, row)| {
                isa.census_planes_row(gray, valid, width, height, y, planes, ok);
                for (x, c) in row.iter_mut().enumerate() {
                    *c = if ok[x] { (0..6).fold(0u64, |a, j| a << 8 | planes[j * width + x] as u64) } else { INVALID };
                }
            },
        );
    };
    rayon::join(
        || rayon::join(|| census(left, cl), || census(right, cr)),
        || super::sgm::textured_into(gray, width, height, p.texture_threshold, tex),
    );
    for (rev, row) in crr.chunks_exact_mut(width).zip(cr.chunks_exact(width)) {
        for (a, &b) in rev.iter_mut().zip(row.iter().rev()) {
            *a = b;
        }
    }
    let (cl, crr, tex) = (&*cl, &*crr, &*tex);
    // the two vertical paths at once, each over the whole image
    rayon::join(
        || isa.vertical(cl, crr, gray, width, height, &p, true, up),
        || isa.vertical(cl, crr, gray, width, height, &p, false, down),
    );
    // then by rows: costs, the two horizontal paths, S, both winner-takes-alls and the
    // left-right check
    let (up, down) = (&*up, &*down);
    let plane = width * nd;
    disparity.par_chunks_mut(width).enumerate().for_each_init(
        || RowScratch::new(width, nd),
        |scratch, (y, lrow)| {
            let (r, v) = (y * width..(y + 1) * width, y * plane..(y + 1) * plane);
            let rows = Rows { cl: &cl[r.clone()], crr: &crr[r.clone()], tex: &tex[r.clone()], gray: &gray[r] };
            isa.finish_row(&rows, &up[v.clone()], &down[v], &p, scratch, lrow);
        },
    );
}

/// One row of the inputs.
struct Rows<'a> {
    cl: &'a [u64],
    crr: &'a [u64],
    tex: &'a [bool],
    gray: &'a [u8],
}

/// A thread's buffers for [`finish_row_body`].
struct RowScratch {
    costs: Vec<u8>,
    h1: Vec<u8>,
    h2: Vec<u8>,
    sum: Vec<u16>,
    left_best: Vec<(u16, f32)>,
    right_best: Vec<u32>,
}

impl RowScratch {
    fn new(width: usize, nd: usize) -> Self {
        let plane = width * nd;
        RowScratch {
            costs: vec![0; plane],
            h1: vec![0; plane],
            h2: vec![0; plane],
            sum: vec![0; plane],
            left_best: vec![(0, f32::INFINITY); width],
            right_best: vec![0; width + nd],
        }
    }
}

/// The instruction sets the fast matcher's kernels are built for, chosen at run time
/// ([`Kernels::detected`]); all give the same disparities bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Kernels {
    /// Plain loops that LLVM vectorises for the target's baseline (SSE2 on x86-64).
    Portable,
    /// AVX2 and POPCNT (x86-64).
    Avx2,
    /// AVX2 with AVX-512 BITALG's byte popcount on 256-bit registers (x86-64 with AVX-512
    /// F, BW, VL and BITALG: Ice Lake, Sapphire Rapids, Zen 4 and later).
    Avx512Bitalg,
}

impl Kernels {
    /// The fastest set this CPU runs.
    pub fn detected() -> Kernels {
        [Kernels::Avx512Bitalg, Kernels::Avx2].into_iter().find(|k| k.is_available()).unwrap_or(Kernels::Portable)
    }

    /// Whether this CPU runs the set.
    pub fn is_available(self) -> bool {
        match self {
            Kernels::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Kernels::Avx2 => std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("popcnt"),
            #[cfg(target_arch = "x86_64")]
            Kernels::Avx512Bitalg => {
                Kernels::Avx2.is_available()
                    && std::is_x86_feature_detected!("avx512f")
                    && std::is_x86_feature_detected!("avx512bw")
                    && std::is_x86_feature_detected!("avx512vl")
                    && std::is_x86_feature_detected!("avx512bitalg")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Every set this CPU runs, the portable one first.
    pub fn available() -> Vec<Kernels> {
        [Kernels::Portable, Kernels::Avx2, Kernels::Avx512Bitalg].into_iter().filter(|k| k.is_available()).collect()
    }
}

/// Each kernel once as a generic body, then an AVX2 and a portable entry point.
macro_rules! kernels {
    ($($name:ident($($arg:ident: $ty:ty),*) -> $ret:ty = $body:ident;)*) => {
        impl Kernels {
            $(
                #[inline(always)]
                #[allow(clippy::too_many_arguments)]
                fn $name(self, $($arg: $ty),*) -> $ret {
                    match self {
                        #[cfg(target_arch = "x86_64")]
                        // SAFETY: a matcher only holds kernels this CPU runs (Kernels::is_available:
                        // AVX2 and POPCNT for both)
                        #[allow(unsafe_code)]
                        Kernels::Avx2 | Kernels::Avx512Bitalg => unsafe { avx2::$name($($arg),*) },
                        _ => $body($($arg),*),
                    }
                }
            )*
        }
        #[cfg(target_arch = "x86_64")]
        mod avx2 {
            use super::*;
            $(
                #[target_feature(enable = "avx2,popcnt")]
                #[allow(clippy::too_many_arguments)]
                pub(super) fn $name($($arg: $ty),*) -> $ret {
                    $body($($arg),*)
                }
            )*
        }
    };
}

kernels! {
    vertical(cl: &[u64], crr: &[u64], gray: &[u8], width: usize, height: usize, p: &SgmParams, upward: bool, out: &mut [u8]) -> () = vertical_body;
    finish_row(rows: &Rows<'_>, up: &[u8], down: &[u8], p: &SgmParams, scratch: &mut RowScratch, lrow: &mut [f32]) -> () = finish_row_body;
    downward_finish(row: &FinishRow<'_>, costs: &[u8], partial: &mut [u16], p: &SgmParams, scratch: &mut FinishScratch, lrow: &mut [f32]) -> () = downward_finish_body;
    downward_paths_generic(row: &DownwardRow<'_>, p: &SgmParams, prev: &PathRow, cur: &mut PathRow, costs: &[u8], partial: &mut [u16]) -> () = downward_paths_body;
}

impl Kernels {
    /// [`census_planes_row_body`], 32 pixels a block in registers with AVX2.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn census_planes_row(
        self,
        gray: &[u8],
        valid: &[bool],
        width: usize,
        height: usize,
        y: usize,
        planes: &mut [u8],
        ok: &mut [bool],
    ) {
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a matcher only holds kernels this CPU runs (Kernels::is_available: AVX2)
            #[allow(unsafe_code)]
            Kernels::Avx2 | Kernels::Avx512Bitalg => unsafe {
                avx2_census::census_planes_row(gray, valid, width, height, y, planes, ok)
            },
            _ => census_planes_row_body(gray, valid, width, height, y, planes, ok),
        }
    }
}

impl Kernels {
    /// [`downward_paths_body`] with the costs of this instruction set.
    #[inline(always)]
    fn downward_paths(
        self,
        row: &DownwardRow<'_>,
        p: &SgmParams,
        prev: &PathRow,
        cur: &mut PathRow,
        costs: &[u8],
        partial: &mut [u16],
    ) {
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a matcher only holds kernels this CPU runs (Kernels::is_available): AVX2
            // and POPCNT, and for Avx512Bitalg AVX-512 F, BW, VL and BITALG
            #[allow(unsafe_code)]
            Kernels::Avx2 | Kernels::Avx512Bitalg if registers::takes(p) => unsafe {
                registers::producer(matches!(self, Kernels::Avx512Bitalg), row, p, prev, cur, costs, partial)
            },
            _ => self.downward_paths_generic(row, p, prev, cur, costs, partial),
        }
    }

    /// [`costs_row_body`] with the costs of this instruction set (in registers where
    /// [`registers::takes`] the parameters).
    fn costs_row(self, row: &DownwardRow<'_>, p: &SgmParams, costs: &mut [u8]) {
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as in downward_paths
            #[allow(unsafe_code)]
            Kernels::Avx2 | Kernels::Avx512Bitalg if registers::takes(p) => unsafe {
                registers::costs_row(matches!(self, Kernels::Avx512Bitalg), row, p, costs)
            },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above
            #[allow(unsafe_code)]
            Kernels::Avx2 | Kernels::Avx512Bitalg => unsafe { avx2_costs::costs_row(row, costs) },
            _ => costs_row_body(row, costs, costs_planar),
        }
    }
}

impl Kernels {
    /// [`downward_finish_body`], in registers where [`registers::takes`] the parameters.
    #[inline(always)]
    fn finish_downward(
        self,
        row: &FinishRow<'_>,
        costs: &[u8],
        partial: &mut [u16],
        p: &SgmParams,
        scratch: &mut FinishScratch,
        lrow: &mut [f32],
    ) {
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a matcher only holds kernels this CPU runs (Kernels::is_available): AVX2
            // and POPCNT, and for Avx512Bitalg AVX-512 F, BW, VL and BITALG
            #[allow(unsafe_code)]
            Kernels::Avx2 | Kernels::Avx512Bitalg if registers::takes(p) => unsafe {
                registers::consumer(matches!(self, Kernels::Avx512Bitalg), row, costs, partial, p, scratch, lrow)
            },
            _ => self.downward_finish(row, costs, partial, p, scratch, lrow),
        }
    }
}

/// The byte popcounts of the downward costs with AVX2's byte shuffle (LLVM does not
/// vectorise `u8::count_ones`): two 16-entry table look-ups per byte, 32 bytes at once.
/// The intrinsics are safe inside these `target_feature` functions; loads and stores go
/// through bytemuck (`__m256i` is `Pod`), so this needs no `unsafe` either.
#[cfg(target_arch = "x86_64")]
mod avx2_costs {
    use super::*;
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx2,popcnt")]
    pub(super) fn costs_row(row: &DownwardRow<'_>, costs: &mut [u8]) {
        let costs_of = |r: &DownwardRow<'_>, x: usize, o: &mut [u8]| costs_avx2(r, x, o);
        costs_row_body(row, costs, costs_of)
    }

    #[inline]
    #[target_feature(enable = "avx2,popcnt")]
    fn load(v: &[u8]) -> __m256i {
        bytemuck::pod_read_unaligned(&v[..32])
    }

    /// [`costs_planar`], 32 disparities at a time, the rest as there.
    #[inline]
    #[target_feature(enable = "avx2,popcnt")]
    fn costs_avx2(row: &DownwardRow<'_>, x: usize, out: &mut [u8]) {
        let width = row.width;
        let (nd, stride, k) = (out.len(), width + out.len(), width - 1 - x);
        let table = _mm256_setr_epi8(
            0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4,
        );
        let low = _mm256_set1_epi8(0x0f);
        let lefts: [__m256i; 6] = std::array::from_fn(|j| _mm256_set1_epi8(row.left[j * width + x] as i8));
        let whole = nd / 32 * 32;
        for c in (0..whole).step_by(32) {
            let mut acc = _mm256_setzero_si256();
            for (j, l) in lefts.iter().enumerate() {
                let v = _mm256_xor_si256(load(&row.right[j * stride + k + c..]), *l);
                let lo = _mm256_shuffle_epi8(table, _mm256_and_si256(v, low));
                let hi = _mm256_shuffle_epi8(table, _mm256_and_si256(_mm256_srli_epi16::<4>(v), low));
                acc = _mm256_add_epi8(acc, _mm256_add_epi8(lo, hi));
            }
            acc = _mm256_max_epu8(acc, load(&row.right[6 * stride + k + c..]));
            out[c..c + 32].copy_from_slice(bytemuck::bytes_of(&acc));
        }
        if whole < nd {
            costs_tail(row, x, whole, out);
        }
    }
}

/// The disparities `from..` of [`costs_planar`] (the rest after whole SIMD registers).
#[inline(always)]
fn costs_tail(row: &DownwardRow<'_>, x: usize, from: usize, out: &mut [u8]) {
    let width = row.width;
    let (nd, stride, k) = (out.len(), width + out.len(), width - 1 - x);
    let rest = &mut out[from..];
    rest.fill(0);
    for j in 0..6 {
        let l = row.left[j * width + x];
        for (o, &b) in rest.iter_mut().zip(&row.right[j * stride + k + from..j * stride + k + nd]) {
            *o += (l ^ b).count_ones() as u8;
        }
    }
    for (o, &m) in rest.iter_mut().zip(&row.right[6 * stride + k + from..6 * stride + k + nd]) {
        *o = (*o).max(m);
    }
}

/// sgm::refine_on_intensities, bit for bit: for the default 5×5 window with AVX2, two
/// window rows of 8 lanes per instruction; else the twin itself.
pub fn refine_on_intensities(left: &[u8], right: &[u8], width: usize, height: usize, radius: usize, d: &mut [f32]) {
    refine_with(Kernels::detected(), left, right, width, height, radius, d)
}

/// [`refine_on_intensities`] with the kernels of `isa`.
fn refine_with(isa: Kernels, left: &[u8], right: &[u8], width: usize, height: usize, radius: usize, d: &mut [f32]) {
    d.par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, row)| refine_row(isa, left, right, (width, height), radius, y, row));
}

/// Row y of [`refine_with`].
fn refine_row(
    isa: Kernels,
    left: &[u8],
    right: &[u8],
    (width, height): (usize, usize),
    radius: usize,
    y: usize,
    row: &mut [f32],
) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a matcher only holds kernels this CPU runs (Kernels::is_available: AVX2)
        #[allow(unsafe_code)]
        Kernels::Avx2 | Kernels::Avx512Bitalg if radius == 2 => unsafe {
            avx2_refine::refine_row(left, right, width, height, y, row)
        },
        _ => super::sgm::refine_row_on_intensities(left, right, width, height, radius, y, row),
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2_census {
    use super::census_planes_range;
    use std::arch::x86_64::*;

    #[inline]
    #[target_feature(enable = "avx2")]
    fn load(v: &[u8]) -> __m256i {
        bytemuck::pod_read_unaligned(&v[..32])
    }

    /// Eight comparisons of a block shifted into one plane register, first in the top bit:
    /// all ones (−1) where the neighbour is below the centre, subtracted after doubling.
    macro_rules! bits {
        ($window:ident, $c:ident, $bias:ident, $(($dy:literal, $dx:literal)),*) => {{
            let mut plane = _mm256_setzero_si256();
            $(
                let s = _mm256_xor_si256(load(&$window[$dy][$dx..]), $bias);
                plane = _mm256_sub_epi8(_mm256_add_epi8(plane, plane), _mm256_cmpgt_epi8($c, s));
            )*
            plane
        }};
    }

    /// [`super::census_planes_row_body`] in blocks of 32 pixels, each plane and the
    /// validity held in a register across its comparisons, the 48 window offsets constants
    /// (the generic body passes over the row once per comparison, loading and storing the
    /// plane each time: 71 M → 31 M instructions a frame for both images). The last block
    /// overlaps the one before; rows narrower than 38 pixels go as in the generic body.
    /// Where rows y − 3..=y + 3 are valid throughout (a pair without masks), the validity
    /// is not gathered.
    #[target_feature(enable = "avx2")]
    pub(super) fn census_planes_row(
        gray: &[u8],
        valid: &[bool],
        width: usize,
        height: usize,
        y: usize,
        planes: &mut [u8],
        ok: &mut [bool],
    ) {
        let Some(n) = super::census_row_cleared(width, height, y, planes, ok) else { return };
        if n < 32 {
            return census_planes_range(gray, valid, width, y, planes, ok, 0..n);
        }
        let blocks = n.div_ceil(32);
        let bytes: &[u8] = bytemuck::cast_slice(valid);
        let all_valid = !bytes[(y - 3) * width..(y + 4) * width].contains(&0);
        // unsigned s < c as a signed comparison of both with the top bit flipped
        let bias = _mm256_set1_epi8(i8::MIN);
        let centre = &gray[y * width + 3..][..n];
        let rows: [&[u8]; 7] = std::array::from_fn(|dy| &gray[(y + dy - 3) * width..][..width]);
        let valid_rows: [&[u8]; 7] = std::array::from_fn(|dy| &bytes[(y + dy - 3) * width..][..width]);
        for b in 0..blocks {
            // the last block ends at the row's end, overlapping the one before: each pixel's
            // planes depend on its window only
            let x = (32 * b).min(n - 32);
            let c = _mm256_xor_si256(load(&centre[x..]), bias);
            // the block's window: 32 + 6 bytes of each row (x + 38 ≤ width)
            let window: [&[u8; 38]; 7] = rows.map(|r| r[x..x + 38].try_into().expect("38 bytes"));
            let mut good = _mm256_set1_epi8(1);
            if !all_valid {
                for (dy, v) in valid_rows.iter().enumerate() {
                    let v: &[u8; 38] = v[x..x + 38].try_into().expect("38 bytes");
                    for dx in (0..7).filter(|&dx| (dy, dx) != (3, 3)) {
                        good = _mm256_and_si256(good, load(&v[dx..]));
                    }
                }
            }
            // the 48 comparisons written out (constant offsets: no bounds checks, the
            // planes in registers)
            let plane: [__m256i; 6] = [
                bits!(window, c, bias, (0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (0, 5), (0, 6), (1, 0)),
                bits!(window, c, bias, (1, 1), (1, 2), (1, 3), (1, 4), (1, 5), (1, 6), (2, 0), (2, 1)),
                bits!(window, c, bias, (2, 2), (2, 3), (2, 4), (2, 5), (2, 6), (3, 0), (3, 1), (3, 2)),
                bits!(window, c, bias, (3, 4), (3, 5), (3, 6), (4, 0), (4, 1), (4, 2), (4, 3), (4, 4)),
                bits!(window, c, bias, (4, 5), (4, 6), (5, 0), (5, 1), (5, 2), (5, 3), (5, 4), (5, 5)),
                bits!(window, c, bias, (5, 6), (6, 0), (6, 1), (6, 2), (6, 3), (6, 4), (6, 5), (6, 6)),
            ];
            for (j, p) in plane.iter().enumerate() {
                planes[j * width + 3 + x..][..32].copy_from_slice(bytemuck::bytes_of(p));
            }
            let good: [u8; 32] = bytemuck::cast(good);
            for (o, &g) in ok[3 + x..][..32].iter_mut().zip(&good) {
                *o = g != 0;
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2_refine {
    use super::super::sgm::{refine_window, refined, window_ssds};
    use std::arch::x86_64::*;

    /// Eight bytes of `v` (at least 8 long).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn eight(v: &[u8]) -> i64 {
        i64::from_le_bytes(v[..8].try_into().expect("8 bytes"))
    }

    /// Eight bytes of each of two rows as the i16 lanes of one register (row `a` low).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn two_rows(a: &[u8], b: &[u8]) -> __m256i {
        _mm256_cvtepu8_epi16(_mm_set_epi64x(eight(b), eight(a)))
    }

    /// Row y of sgm::refine_on_intensities for the 5×5 window: the SSDs at the three right
    /// shifts, two window rows per instruction (rows y − 2, y − 1 | y, y + 1, then y + 2
    /// alone in the low half).
    #[target_feature(enable = "avx2")]
    pub(super) fn refine_row(left: &[u8], right: &[u8], width: usize, height: usize, y: usize, row: &mut [f32]) {
        const R: usize = 2;
        // lanes 0..4 of each row; 5..7 are the next pixels'
        let five = _mm256_setr_epi16(-1, -1, -1, -1, -1, 0, 0, 0, -1, -1, -1, -1, -1, 0, 0, 0);
        let five_low = _mm256_setr_epi16(-1, -1, -1, -1, -1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0);
        if y < R || y + R >= height {
            return; // refine_window takes no pixel of these rows
        }
        // the window's rows, each `width` long: the loads below need one bounds check
        let (left_rows, right_rows) = (window_rows(left, width, y), window_rows(right, width, y));
        for (x, d) in row.iter_mut().enumerate() {
            let Some((k0, first)) = refine_window(width, height, R, x, y, *d) else {
                continue;
            };
            // 8-byte loads must stay in the row
            if x - R + 8 > width || first + 8 > width {
                *d = refined(k0, window_ssds(left, right, width, R, (x, y), first), *d);
                continue;
            }
            let (l, r) = (x - R, first);
            let mut acc = [_mm256_setzero_si256(); 3];
            for ((j, k), mask) in [(0, 1), (2, 3), (4, 4)].into_iter().zip([five, five, five_low]) {
                let a = two_rows(&left_rows[j][l..l + 8], &left_rows[k][l..l + 8]);
                let b = two_rows(&right_rows[j][r..r + 8], &right_rows[k][r..r + 8]);
                // right columns first + i + s for s = 0, 1, 2: shifts within each row's half
                let shifted = [b, _mm256_srli_si256::<2>(b), _mm256_srli_si256::<4>(b)];
                for (acc, b) in acc.iter_mut().zip(shifted) {
                    let e = _mm256_and_si256(_mm256_sub_epi16(a, b), mask);
                    *acc = _mm256_add_epi32(*acc, _mm256_madd_epi16(e, e));
                }
            }
            // [s0, s1, s2, s2] in each half, then the halves added
            let t = _mm256_hadd_epi32(acc[0], acc[1]);
            let u = _mm256_hadd_epi32(acc[2], acc[2]);
            let v = _mm256_hadd_epi32(t, u);
            let sums = _mm_add_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256::<1>(v));
            let [s0, s1, s2, _] = bytemuck::cast::<__m128i, [i32; 4]>(sums);
            *d = refined(k0, [s0, s1, s2], *d);
        }
    }

    /// Rows y − 2..=y + 2 of an image.
    fn window_rows(image: &[u8], width: usize, y: usize) -> [&[u8]; 5] {
        [0, 1, 2, 3, 4].map(|j| &image[(y + j - 2) * width..][..width])
    }
}

/// Row y of census::census as 6 byte planes (`planes`, 6 × width: plane j holds
/// comparisons 8j..8j + 7, the first in the top bit) and whether it is valid (`ok`); the
/// comparisons run across the row in bytes, 32 pixels per AVX2 instruction.
#[inline(always)]
fn census_planes_row_body(
    gray: &[u8],
    valid: &[bool],
    width: usize,
    height: usize,
    y: usize,
    planes: &mut [u8],
    ok: &mut [bool],
) {
    if let Some(n) = census_row_cleared(width, height, y, planes, ok) {
        census_planes_range(gray, valid, width, y, planes, ok, 0..n);
    }
}

/// Row y's planes and validity cleared (a border row stays so); the number of pixels
/// whose 7×7 window lies inside the image (x = 3..3 + n), `None` on a border row.
fn census_row_cleared(width: usize, height: usize, y: usize, planes: &mut [u8], ok: &mut [bool]) -> Option<usize> {
    planes.fill(0);
    ok.fill(false);
    (width >= 7 && y >= 3 && y + 3 < height).then(|| width - 6)
}

/// Pixels x + 3 for x in `range` of [`census_planes_row_body`] (planes and `ok` cleared
/// there), one comparison at a time across the range.
#[inline(always)]
fn census_planes_range(
    gray: &[u8],
    valid: &[bool],
    width: usize,
    y: usize,
    planes: &mut [u8],
    ok: &mut [bool],
    range: std::ops::Range<usize>,
) {
    let centre = &gray[y * width + 3 + range.start..y * width + 3 + range.end];
    let good = &mut ok[3 + range.start..3 + range.end];
    good.fill(true);
    for (bit, &(dy, dx)) in NEIGHBOURS.iter().enumerate() {
        let start = (y + dy - 3) * width + dx;
        let (src, val) =
            (&gray[start + range.start..start + range.end], &valid[start + range.start..start + range.end]);
        let plane = &mut planes[(bit / 8) * width + 3 + range.start..(bit / 8) * width + 3 + range.end];
        for ((b, &s), &c) in plane.iter_mut().zip(src).zip(centre) {
            *b = (*b << 1) | u8::from(s < c);
        }
        for (g, &v) in good.iter_mut().zip(val) {
            *g &= v;
        }
    }
}

/// The census's 48 comparisons (dy, dx) in the order of its bits: raster order over the
/// 7×7 window without its centre.
const NEIGHBOURS: [(usize, usize); 48] = {
    let mut out = [(0, 0); 48];
    let (mut k, mut i) = (0, 0);
    while i < 49 {
        if i != 24 {
            out[k] = (i / 7, i % 7);
            k += 1;
        }
        i += 1;
    }
    out
};

/// The right census planes of a row reversed (k = w − 1 − x) and padded by D invalid
/// pixels, with plane 6 = 48 where invalid ([`Buffers::Downward`]).
fn reverse_padded(planes: &[u8], ok: &[bool], width: usize, nd: usize, out: &mut [u8]) {
    let stride = width + nd;
    for j in 0..6 {
        let (src, dst) = (&planes[j * width..(j + 1) * width], &mut out[j * stride..(j + 1) * stride]);
        for (a, &b) in dst.iter_mut().zip(src.iter().rev()) {
            *a = b;
        }
        dst[width..].fill(0);
    }
    let inv = &mut out[6 * stride..7 * stride];
    for (a, &b) in inv.iter_mut().zip(ok.iter().rev()) {
        *a = if b { 0 } else { 48 };
    }
    inv[width..].fill(48);
}

/// C(x, 0..D) from the planes (sgm::cost) where the left census is valid: the Hamming
/// distance, 48 where the right pixel is invalid or left of the image.
#[inline(always)]
fn costs_planar(row: &DownwardRow<'_>, x: usize, out: &mut [u8]) {
    let width = row.width;
    let (nd, stride, k) = (out.len(), width + out.len(), width - 1 - x);
    out.fill(0);
    for j in 0..6 {
        let l = row.left[j * width + x];
        let r = &row.right[j * stride + k..j * stride + k + nd];
        for (o, &b) in out.iter_mut().zip(r) {
            *o += (l ^ b).count_ones() as u8;
        }
    }
    for (o, &m) in out.iter_mut().zip(&row.right[6 * stride + k..6 * stride + k + nd]) {
        *o = (*o).max(m);
    }
}

/// C(x, ·) of row y for every pixel (`costs_of_pixel`: [`costs_planar`] or its AVX2 twin),
/// 24 where the left census is invalid (paths cross it neutrally: sgm::cost).
#[inline(always)]
fn costs_row_body(
    row: &DownwardRow<'_>,
    costs: &mut [u8],
    costs_of_pixel: impl Fn(&DownwardRow<'_>, usize, &mut [u8]),
) {
    let nd = costs.len() / row.width.max(1);
    for (x, c) in costs.chunks_exact_mut(nd).enumerate().take(row.width) {
        if row.left_ok[x] {
            costs_of_pixel(row, x, c);
        } else {
            c.fill(24);
        }
    }
}

/// Row y of the downward sweep's producer, from the row's costs ([`costs_row_body`]): the
/// ↓ ↘ ↙ paths from `prev` (row y − 1) into `cur`, their sum into `partial`. A path starts
/// (L = C) where its predecessor leaves the image, as in sgm::aggregate.
#[inline(always)]
fn downward_paths_body(
    row: &DownwardRow<'_>,
    p: &SgmParams,
    prev: &PathRow,
    cur: &mut PathRow,
    costs: &[u8],
    partial: &mut [u16],
) {
    let (width, y, nd) = (row.width, row.y, p.max_disparity);
    let slot = nd + 2;
    let mut m = 0u8;
    let gray_row = &row.gray[y * width..(y + 1) * width];
    for x in 0..width {
        let c = &costs[x * nd..(x + 1) * nd];
        step_across(row.gray, width, y, x, 0, prev, cur, c, p);
        step_across(row.gray, width, y, x, 1, prev, cur, c, p);
        // → along the row
        let [h0, h1] = &mut cur.forward;
        let out = &mut h1[1..nd + 1];
        m = if x == 0 {
            out.copy_from_slice(c);
            min_of(c)
        } else {
            step_padded(h0, m, c, p.p1 as u8, p2_between(gray_row, x, x - 1, p), out)
        };
        let (a, b) = (&cur.paths[0][x * slot + 1..x * slot + 1 + nd], &cur.paths[1][x * slot + 1..x * slot + 1 + nd]);
        for (((s, &a), &b), &f) in partial[x * nd..(x + 1) * nd].iter_mut().zip(a).zip(b).zip(&*out) {
            *s = a as u16 + b as u16 + f as u16;
        }
        std::mem::swap(h0, h1);
    }
}

/// Pixel x of row y on downward path `path` of `cur` from its predecessor in `prev` (row
/// y − 1, x − dx with dx = [`ACROSS`]`[path]`); a path starts (L = C) where the
/// predecessor leaves the image, as in sgm::aggregate.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn step_across(
    gray: &[u8],
    width: usize,
    y: usize,
    x: usize,
    path: usize,
    prev: &PathRow,
    cur: &mut PathRow,
    c: &[u8],
    p: &SgmParams,
) {
    let nd = c.len();
    let slot = nd + 2;
    let xp = x as i64 - ACROSS[path];
    let out = &mut cur.paths[path][x * slot + 1..x * slot + 1 + nd];
    cur.mins[path][x] = if y == 0 || xp < 0 || xp >= width as i64 {
        out.copy_from_slice(c);
        min_of(c)
    } else {
        let xp = xp as usize;
        let here = y * width + x;
        let p2 = p2_between(gray, here, here - width - x + xp, p);
        step_padded(&prev.paths[path][xp * slot..(xp + 1) * slot], prev.mins[path][xp], c, p.p1 as u8, p2, out)
    };
}

/// The paths across rows of the downward sweep as dx (the predecessor of (x, y) is
/// (x − dx, y − 1)): ↓ and ↘ in the producer, ↙ in the consumer, which balances the two
/// threads' work.
const ACROSS: [i64; 3] = [0, 1, -1];

/// Row y of the downward sweep's consumer: the → path (adding to `partial`), the ← path,
/// S, the winner-takes-all of the left image (texture and uniqueness tests, sub-pixel) and
/// of the right, and the left-right check into `lrow` (sgm::disparities_row).
#[inline(always)]
fn downward_finish_body(
    row: &FinishRow<'_>,
    costs: &[u8],
    partial: &mut [u16],
    p: &SgmParams,
    scratch: &mut FinishScratch,
    lrow: &mut [f32],
) {
    let nd = p.max_disparity;
    let width = row.gray.len();
    let p1 = p.p1 as u8;
    let mut m = 0u8;
    let [h0, h1] = &mut scratch.h;
    let narrow = narrow_shift(p);
    scratch.right_best.fill(u32::MAX);
    scratch.right_narrow.fill(u16::MAX);
    for x in (0..width).rev() {
        let c = &costs[x * nd..(x + 1) * nd];
        let out = &mut h1[1..nd + 1];
        m = if x == width - 1 {
            out.copy_from_slice(c);
            min_of(c)
        } else {
            step_padded(h0, m, c, p1, p2_between(row.gray, x, x + 1, p), out)
        };
        let (above, this) = (&scratch.down_left.0, &mut scratch.down_left.1);
        step_across(row.image, width, row.y, x, 2, above, this, c, p);
        let slot = nd + 2;
        let dl = &this.paths[2][x * slot + 1..x * slot + 1 + nd];
        let n = nd.min(x + 1);
        let sum = &mut scratch.sum[..n];
        for (((s, &a), &b), &e) in sum.iter_mut().zip(&partial[x * nd..x * nd + n]).zip(&*out).zip(dl) {
            *s = a + b as u16 + e as u16;
        }
        let textured = row.left_ok[x] && row.tex[x];
        let k = (x % SPREAD) * (width + nd) + width - 1 - x;
        if let Some(bits) = narrow {
            for (b, (&v, &d)) in scratch.right_narrow[k..k + n].iter_mut().zip(sum.iter().zip(&INDEX[..n])) {
                *b = (*b).min(v << bits | d);
            }
            scratch.left_best[x] = if textured { best_of_narrow(sum, bits, p) } else { (0, f32::INFINITY) };
        } else {
            scratch.left_best[x] = if textured { best_of(sum, p) } else { (0, f32::INFINITY) };
            for (b, (&v, d)) in scratch.right_best[k..k + n].iter_mut().zip(sum.iter().zip(0u32..)) {
                *b = (*b).min((v as u32) << 16 | d);
            }
        }
        std::mem::swap(h0, h1);
    }
    if let Some(bits) = narrow {
        merge_right_narrow(scratch, width, nd, bits);
    } else {
        let (first, rest) = scratch.right_best.split_at_mut(width + nd);
        for other in rest.chunks_exact(width + nd) {
            for (a, &b) in first.iter_mut().zip(other) {
                *a = (*a).min(b);
            }
        }
    }
    std::mem::swap(&mut scratch.down_left.0, &mut scratch.down_left.1);
    left_right_check(&scratch.left_best, &scratch.right_best, p, lrow);
}

/// The right winners of a row from the [`SPREAD`] packed arrays into `right_best`.
#[inline(always)]
fn merge_right_narrow(scratch: &mut FinishScratch, width: usize, nd: usize, bits: u32) {
    let (first, rest) = scratch.right_narrow.split_at_mut(width + nd);
    for other in rest.chunks_exact(width + nd) {
        for (a, &b) in first.iter_mut().zip(other) {
            *a = (*a).min(b);
        }
    }
    for (r, &v) in scratch.right_best.iter_mut().zip(&*first) {
        *r = if v == u16::MAX { u32::MAX } else { ((v >> bits) as u32) << 16 | (v & ((1 << bits) - 1)) as u32 };
    }
}

/// The left map of a row from its winners: d where the right winner at x − bd agrees
/// within the tolerance, else ∞. `right_best` is indexed by width − 1 − x_R.
#[inline(always)]
fn left_right_check(left_best: &[(u16, f32)], right_best: &[u32], p: &SgmParams, lrow: &mut [f32]) {
    let width = lrow.len();
    for (x, (&(bd, d), l)) in left_best.iter().zip(lrow.iter_mut()).enumerate() {
        *l = f32::INFINITY;
        if !d.is_finite() {
            continue;
        }
        let r = right_best[width - 1 - (x - bd as usize)];
        if r != u32::MAX && ((r & 0xffff) as f32 - bd as f32).abs() <= p.lr_tolerance {
            *l = d;
        }
    }
}

/// C(x, d) of pixel x of a row (sgm::cost): Hamming distances of the census signatures, 24
/// where the left one is invalid, 48 where the right one is or lies left of the image.
/// `crr` is the right row reversed: cr[x − d] = crr[w − 1 − x + d], read forwards.
#[inline(always)]
fn costs_of(cl: &[u64], crr: &[u64], x: usize, out: &mut [u8]) {
    let c = cl[x];
    if c == INVALID {
        out.fill(24);
        return;
    }
    let n = out.len().min(x + 1);
    let k = crr.len() - 1 - x;
    for (o, &r) in out[..n].iter_mut().zip(&crr[k..k + n]) {
        let v = (c ^ r).count_ones() as u8;
        *o = if r == INVALID { 48 } else { v };
    }
    out[n..].fill(48);
}

#[inline(always)]
fn min_of(v: &[u8]) -> u8 {
    v.iter().fold(u8::MAX, |a, &b| a.min(b))
}

/// A vertical path over the whole image (bottom→top with `upward`, else top→bottom) into
/// `out` ([y][x][d]), its costs computed on the way.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn vertical_body(
    cl: &[u64],
    crr: &[u64],
    gray: &[u8],
    width: usize,
    height: usize,
    p: &SgmParams,
    upward: bool,
    out: &mut [u8],
) {
    let nd = p.max_disparity;
    let plane = width * nd;
    let mut mins = vec![0u8; width];
    let mut c = vec![0u8; nd];
    let mut pad = padding(nd);
    for k in 0..height {
        let y = if upward { height - 1 - k } else { k };
        let row = y * width..(y + 1) * width;
        // the previous row on the path and this one, borrowed apart
        let (prev, cur) = if k == 0 {
            (&[][..], &mut out[y * plane..(y + 1) * plane])
        } else if upward {
            let (a, b) = out.split_at_mut((y + 1) * plane);
            (&b[..plane], &mut a[y * plane..])
        } else {
            let (a, b) = out.split_at_mut(y * plane);
            (&a[(y - 1) * plane..], &mut b[..plane])
        };
        let yp = if upward { y + 1 } else { y.wrapping_sub(1) };
        for x in 0..width {
            costs_of(&cl[row.clone()], &crr[row.clone()], x, &mut c);
            let r = x * nd..(x + 1) * nd;
            if k == 0 {
                cur[r].copy_from_slice(&c);
                mins[x] = min_of(&c);
            } else {
                let p2 = p2_between(gray, y * width + x, yp * width + x, p);
                mins[x] = step(&prev[r.clone()], mins[x], &c, p.p1 as u8, p2, &mut cur[r], &mut pad);
            }
        }
    }
}

/// One row after the vertical paths: its costs, the two horizontal paths, S = U + D + both,
/// the winner-takes-all of the left image (texture and uniqueness tests, sub-pixel) and of
/// the right, and the left-right check into `lrow` (sgm::disparities_row).
#[inline(always)]
fn finish_row_body(rows: &Rows<'_>, up: &[u8], down: &[u8], p: &SgmParams, scratch: &mut RowScratch, lrow: &mut [f32]) {
    let nd = p.max_disparity;
    for (x, c) in scratch.costs.chunks_exact_mut(nd).enumerate() {
        costs_of(rows.cl, rows.crr, x, c);
    }
    horizontal_body(&scratch.costs, rows.gray, p, false, &mut scratch.h1);
    horizontal_body(&scratch.costs, rows.gray, p, true, &mut scratch.h2);
    for ((((s, &u), &d), &a), &b) in scratch.sum.iter_mut().zip(up).zip(down).zip(&scratch.h1).zip(&scratch.h2) {
        *s = u as u16 + d as u16 + a as u16 + b as u16;
    }
    best_left_body(&scratch.sum, rows.cl, rows.tex, p, &mut scratch.left_best);
    best_right_body(&scratch.sum, nd, &mut scratch.right_best);
    left_right_check(&scratch.left_best, &scratch.right_best, p, lrow);
}

/// A horizontal path of one row (left→right, or right→left with `backward`) into `out`.
#[inline(always)]
fn horizontal_body(costs: &[u8], gray: &[u8], p: &SgmParams, backward: bool, out: &mut [u8]) {
    let nd = p.max_disparity;
    let width = gray.len();
    let mut m = 0u8;
    let mut pad = padding(nd);
    for k in 0..width {
        let x = if backward { width - 1 - k } else { k };
        let c = &costs[x * nd..(x + 1) * nd];
        if k == 0 {
            out[x * nd..(x + 1) * nd].copy_from_slice(c);
            m = min_of(c);
            continue;
        }
        let xp = if backward { x + 1 } else { x - 1 };
        let p2 = p2_between(gray, x, xp, p);
        // the previous pixel's values and this one's, borrowed apart
        let (prev, cur) = if backward {
            let (a, b) = out.split_at_mut(xp * nd);
            (&b[..nd], &mut a[x * nd..])
        } else {
            let (a, b) = out.split_at_mut(x * nd);
            (&a[xp * nd..], &mut b[..nd])
        };
        m = step(prev, m, c, p.p1 as u8, p2, cur, &mut pad);
    }
}

/// Per pixel of the row: (first argmin of S over 0..min(D, x + 1), its sub-pixel
/// disparity), the disparity ∞ where the census is invalid or the texture or uniqueness
/// test refuses it (sgm::disparities_row before the left-right check).
#[inline(always)]
fn best_left_body(sum: &[u16], cl: &[u64], tex: &[bool], p: &SgmParams, out: &mut [(u16, f32)]) {
    let nd = p.max_disparity;
    for (x, o) in out.iter_mut().enumerate() {
        *o = if cl[x] == INVALID || !tex[x] {
            (0, f32::INFINITY)
        } else {
            best_of(&sum[x * nd..x * nd + nd.min(x + 1)], p)
        };
    }
}

/// The winner of one pixel's S over its disparities: (first argmin, sub-pixel disparity),
/// the disparity ∞ where the uniqueness test refuses it.
#[inline(always)]
fn best_of(costs: &[u16], p: &SgmParams) -> (u16, f32) {
    // (S, d) packed: the smallest is the first minimum
    let packed = costs.iter().zip(0u32..).fold(u32::MAX, |a, (&v, d)| a.min((v as u32) << 16 | d));
    let (best, bd) = ((packed >> 16) as u16, (packed & 0xffff) as usize);
    if p.uniqueness > 0 {
        let lo = costs[..bd.saturating_sub(1)].iter().fold(u16::MAX, |a, &b| a.min(b));
        let hi = costs.get(bd + 2..).map_or(u16::MAX, |r| r.iter().fold(u16::MAX, |a, &b| a.min(b)));
        let second = lo.min(hi);
        let has_second = bd >= 2 || bd + 2 < costs.len();
        if has_second && 100 * (second as u32) < (100 + p.uniqueness as u32) * (best as u32) {
            return (bd as u16, f32::INFINITY);
        }
    }
    (bd as u16, super::sgm::subpixel(costs, bd))
}

/// 0, 1, 2, … as u16 lanes (zipped with costs, where a counting iterator would not vectorise).
static INDEX: [u16; 1024] = {
    let mut v = [0u16; 1024];
    let mut i = 0;
    while i < 1024 {
        v[i] = i as u16;
        i += 1;
    }
    v
};

/// [`best_of`] on (S << bits | d) in u16 lanes ([`narrow_shift`]), `costs` as scratch.
#[inline(always)]
fn best_of_narrow(costs: &mut [u16], bits: u32, p: &SgmParams) -> (u16, f32) {
    let index = &INDEX[..costs.len()];
    let packed = costs.iter().zip(index).fold(u16::MAX, |a, (&v, &d)| a.min(v << bits | d));
    let (best, bd) = (packed >> bits, (packed & ((1 << bits) - 1)) as usize);
    if p.uniqueness > 0 {
        // the minimum with bd − 1..=bd + 1 set aside (restored for the sub-pixel fit)
        let near = bd.saturating_sub(1)..(bd + 2).min(costs.len());
        let mut kept = [u16::MAX; 3];
        kept[..near.len()].copy_from_slice(&costs[near.clone()]);
        costs[near.clone()].fill(u16::MAX);
        let second = costs.iter().fold(u16::MAX, |a, &b| a.min(b));
        costs[near.clone()].copy_from_slice(&kept[..near.len()]);
        let has_second = bd >= 2 || bd + 2 < costs.len();
        if has_second && 100 * (second as u32) < (100 + p.uniqueness as u32) * (best as u32) {
            return (bd as u16, f32::INFINITY);
        }
    }
    (bd as u16, super::sgm::subpixel(costs, bd))
}

/// d_R(x_R) = first argmin over d of S(x_R + d, d) for the whole row, as (S << 16 | d) at
/// index width − 1 − x_R: pixel x updates the contiguous run from width − 1 − x, and the
/// packed minimum is the first minimum; u32::MAX where none.
#[inline(always)]
fn best_right_body(sum: &[u16], nd: usize, best: &mut [u32]) {
    let width = sum.len() / nd;
    best.fill(u32::MAX);
    for x in 0..width {
        let n = nd.min(x + 1);
        let k = width - 1 - x;
        for (d, (b, &v)) in best[k..k + n].iter_mut().zip(&sum[x * nd..x * nd + n]).enumerate() {
            *b = (*b).min((v as u32) << 16 | d as u32);
        }
    }
}

/// One path step (sgm::step in bytes): out = C + min(prev, prev∓1 + P1, m + P2) − m, with m
/// the minimum of `prev`; returns the minimum of `out`. `pad` (n + 2 bytes, 255 at both
/// ends, see [`padding`]) takes a copy of `prev`, so that every d runs the same
/// branch-free lanes: 255 + P1 saturates to 255 ≥ m + P2, which the minimum ignores.
#[inline(always)]
fn step(prev: &[u8], m: u8, c: &[u8], p1: u8, p2: u8, out: &mut [u8], pad: &mut [u8]) -> u8 {
    let n = c.len();
    pad[1..n + 1].copy_from_slice(prev);
    step_padded(pad, m, c, p1, p2, &mut out[..n])
}

/// [`step`] on a previous pixel held padded (n + 2 bytes, 255 at both ends).
#[inline(always)]
fn step_padded(pad: &[u8], m: u8, c: &[u8], p1: u8, p2: u8, out: &mut [u8]) -> u8 {
    let n = c.len();
    let jump = m.wrapping_add(p2);
    let mut least = u8::MAX;
    let (lo, mid, hi) = (&pad[..n], &pad[1..n + 1], &pad[2..n + 2]);
    for (((o, &c), (&a, &b)), &h) in out[..n].iter_mut().zip(&c[..n]).zip(lo.iter().zip(mid)).zip(hi) {
        let best = b.min(jump).min(a.saturating_add(p1)).min(h.saturating_add(p1));
        let v = c.wrapping_add(best.wrapping_sub(m));
        *o = v;
        least = least.min(v);
    }
    least
}

/// The scratch of [`step`] for `nd` disparities.
fn padding(nd: usize) -> Vec<u8> {
    vec![u8::MAX; nd + 2]
}

/// P2 between two pixels (sgm::p2_for), as a byte ([`supports`] bounds it).
#[inline(always)]
fn p2_between(gray: &[u8], a: usize, b: usize, p: &SgmParams) -> u8 {
    p2_for(gray, a, b, p.p1, p.p2) as u8
}
