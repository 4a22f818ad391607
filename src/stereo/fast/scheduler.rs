//! The two-thread schedule of the downward sweep: a row's inputs made by whichever thread gets
//! there first, rows handed over through a ring of buffers, waiting that spins, yields, sleeps.

use super::*;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// What the downward sweep keeps from frame to frame: its row buffers in flight, the rows
/// of paths across rows, the consumer's scratch and the speckle labels (no frame allocates
/// or clears them: every row overwrites what it reads).
pub(super) struct SweepState {
    pub(super) jobs: Vec<RowJob>,
    pub(super) paths: (PathRow, PathRow),
    pub(super) scratch: FinishScratch,
    pub(super) regions: Option<SpeckleRegions>,
    /// The row above the consumer's, as matched (for the speckle labels).
    pub(super) above: Vec<f32>,
    /// Per row, whether the consumer refined it during the sweep, in time it would
    /// otherwise have waited for the producer (the rest is refined after the sweep).
    pub(super) refined: Vec<bool>,
    /// The consumer's texture test of its row.
    pub(super) texture: TextureRows,
    /// Census rows not in use ([`CENSUS_ROWS`] in all: the others are in flight).
    pub(super) census_rows: Vec<CensusRow>,
    /// Each thread's scratch for the right census rows it makes.
    pub(super) census_scratch: [CensusScratch; 2],
    /// Run the sweep on this thread alone (a machine with one core, or asked for:
    /// [`FastMatcher::with_one_thread`]).
    pub(super) one_thread: bool,
    /// How the producer hands its sums over ([`FastMatcher::with_handover`]).
    pub(super) handover: Handover,
    /// The last two-thread frame's hand-over and probed round trip.
    pub(super) last_handover: Option<(Handover, Option<Duration>)>,
}

impl SweepState {
    /// `in_place`: the kernels update one row of paths ([`Kernels::paths_in_place`]).
    pub(super) fn new(width: usize, height: usize, p: &SgmParams, in_place: bool) -> Self {
        let nd = p.max_disparity;
        let second = if in_place { PathRow::empty() } else { PathRow::new(width, nd) };
        SweepState {
            jobs: (0..RING).map(|_| RowJob::new(width * nd)).collect(),
            paths: (PathRow::new(width, nd), second),
            scratch: FinishScratch::new(width, nd, in_place),
            regions: (p.speckle_size > 0).then(|| SpeckleRegions::new(width, height, p.speckle_range)),
            above: vec![f32::INFINITY; width],
            refined: vec![false; height],
            texture: TextureRows::new(width),
            census_rows: (0..CENSUS_ROWS).map(|_| CensusRow::new(width, nd)).collect(),
            census_scratch: [(); 2].map(|()| (vec![0; 6 * width], vec![false; width])),
            one_thread: std::thread::available_parallelism().map_or(1, |n| n.get()) < 2,
            handover: Handover::Auto,
            last_handover: None,
        }
    }
}

/// The downward sweep (module docs) into `disparity`, before refinement and speckles; the
/// speckle regions of the map (as matched) in `state.regions`, labelled row by row as the
/// rows finish, where the filter is on.
#[allow(clippy::too_many_arguments)]
pub(super) fn run_downward(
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
    let SweepState {
        jobs,
        paths,
        scratch,
        regions,
        above,
        refined,
        texture,
        census_rows,
        census_scratch,
        one_thread,
        handover,
        last_handover,
    } = state;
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
    let mut produce = move |paths: &mut (PathRow, PathRow), job: &mut RowJob, y: usize, stream: bool| {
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
        isa.downward_paths(&row.inputs(gray, width, y), p, paths, &row.costs, job.partial(), stream);
        job.y = y;
        row
    };
    texture.start_frame();
    let mut consume = |scratch: &mut FinishScratch, job: &mut RowJob, row: CensusRow, lrow: &mut [f32]| {
        let y = job.y;
        isa.textured_row(gray, width, height, p.texture_threshold, y, texture);
        let left_ok = &row.left_ok;
        let rows = FinishRow { image: gray, y, gray: &gray[width * y..width * (y + 1)], left_ok, tex: &texture.row };
        isa.finish_downward(&rows, &row.costs, job.partial(), p, scratch, lrow);
        if let Some(r) = regions.as_mut() {
            r.add_row(y, lrow, (y > 0).then_some(&above[..]));
            above.copy_from_slice(lrow);
        }
        lock(census).free.push(row);
    };
    let rows = disparity.chunks_exact_mut(width);
    if *one_thread || height < 2 {
        let job = &mut jobs[0];
        for (y, lrow) in rows.enumerate() {
            let row = produce(paths, job, y, false);
            consume(scratch, job, row, lrow);
        }
        census_rows.append(&mut lock(census).free);
        return;
    }
    let frame = Frame { isa, left: left.0, right: right.0, width, height, p };
    let two = TwoThreads { census, jobs, paths, scratch, refined, consumer_scratch };
    *last_handover = Some(sweep_on_two_threads(&frame, two, *handover, rows, make_census, produce, consume));
    // the census rows come back too (any the consumer made beyond a stopped sweep's rows)
    let mut queue = lock(census);
    census_rows.append(&mut queue.free);
    census_rows.extend(queue.ready.drain(..).map(|(_, row)| row));
}

/// What the two threads read of a frame.
struct Frame<'a> {
    isa: Kernels,
    left: &'a [u8],
    right: &'a [u8],
    width: usize,
    height: usize,
    p: &'a SgmParams,
}

/// What the two threads share or hand over besides the rows.
struct TwoThreads<'a> {
    census: &'a Mutex<CensusQueue>,
    jobs: &'a mut Vec<RowJob>,
    paths: &'a mut (PathRow, PathRow),
    scratch: &'a mut FinishScratch,
    refined: &'a mut [bool],
    consumer_scratch: &'a mut CensusScratch,
}

/// The sweep on two threads: the producer (↓ ↘ ↙ → paths) on a thread of its own, the rest
/// (finishing each row, census rows ahead, refinement while waiting) on this one. Returns
/// the hand-over the producer used, with the round trip it measured ([`Handover::Auto`]).
#[allow(clippy::too_many_arguments)]
fn sweep_on_two_threads<'r>(
    frame: &Frame,
    two: TwoThreads,
    handover: Handover,
    rows: std::slice::ChunksExactMut<'r, f32>,
    make_census: impl Fn(usize, CensusRow, &mut CensusScratch) -> CensusRow + Copy,
    mut produce: impl FnMut(&mut (PathRow, PathRow), &mut RowJob, usize, bool) -> CensusRow + Send,
    mut consume: impl FnMut(&mut FinishScratch, &mut RowJob, CensusRow, &mut [f32]),
) -> (Handover, Option<Duration>) {
    let Frame { isa, left, right, width, height, p } = *frame;
    let TwoThreads { census, jobs, paths, scratch, refined, consumer_scratch } = two;
    // the producer (↓ ↘ ↙ → paths) on a thread of its own, the rest here; buffers go round
    let (full_tx, full_rx) = mpsc::sync_channel::<(RowJob, CensusRow)>(RING);
    let (free_tx, free_rx) = mpsc::sync_channel::<RowJob>(RING);
    for job in jobs.drain(..) {
        free_tx.send(job).expect("the receiver is alive");
    }
    let probe_flag = AtomicU32::new(0);
    let (probe_flag, auto) = (&probe_flag, handover == Handover::Auto);
    std::thread::scope(|scope| {
        let producer = scope.spawn(move || {
            // Auto: cached until the probe, a few rows in (both threads settled on their cores)
            let mut stream = handover == Handover::Streamed;
            let mut used = (if stream { Handover::Streamed } else { Handover::Cached }, None);
            for y in 0..height {
                if auto && y == PROBE_ROW {
                    let round_trip = probe_round_trip(probe_flag);
                    stream = round_trip.is_some_and(|t| t > HANDOVER_ROUND_TRIP && t < ONE_CORE_ROUND_TRIP);
                    used = (if stream { Handover::Streamed } else { Handover::Cached }, round_trip);
                }
                let Some(mut job) = receive(&free_rx, || false) else { break };
                let row = produce(paths, &mut job, y, stream);
                if full_tx.send((job, row)).is_err() {
                    break;
                }
            }
            // the buffers come back to it: the next frame uses them again
            (free_rx, used)
        });
        // rows matched here and not yet refined, the latest last (speckles are labelled
        // before the refinement, on the map as matched)
        let mut unrefined: Vec<(usize, &mut [f32])> = Vec::with_capacity(height);
        for (y, lrow) in rows.enumerate() {
            // the producer's probe of the round trip, answered here as soon as it begins
            if auto {
                echo_while_probed(probe_flag);
            }
            // while the producer's next row is not there: census rows ahead of it (which
            // it would make itself), else the refinement of a finished row; this thread's
            // share of the work then follows the two threads' speeds on any CPU
            let idle = || {
                if auto && echo_while_probed(probe_flag) {
                    return true;
                }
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
                        refine_row(isa, left, right, (width, height), p.refine_radius, y, row);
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
            Ok((free_rx, used)) => {
                jobs.extend(free_rx.try_iter());
                used
            }
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}

/// A round trip between the two threads above this means their cores share no cache (two
/// dies of a multi-die CPU): the sums are then streamed ([`Handover::Auto`]). It lies
/// between the round trips measured on one die and across dies (docs/matcher.md).
pub const HANDOVER_ROUND_TRIP: Duration = Duration::from_nanos(220);

/// A round trip above this is two threads taking turns on one core (a context switch each
/// way), not a trip between caches: no reason to stream.
const ONE_CORE_ROUND_TRIP: Duration = Duration::from_micros(2);

/// The row at which the producer probes the round trip (its first rows start both threads).
const PROBE_ROW: usize = 2 * RING;

/// Round trips the producer times ([`probe_round_trip`]), after one that waits for the
/// consumer to notice.
const PROBE_ROUNDS: u32 = 32;

/// How long either side of the probe waits for the other before it goes on without.
const PROBE_PATIENCE: Duration = Duration::from_micros(500);

/// The probe's value once the producer is done with it.
const PROBE_DONE: u32 = u32::MAX;

/// The producer's side of the probe: the median of [`PROBE_ROUNDS`] round trips of a value
/// through `flag` to the consumer ([`echo_while_probed`]) and back; `None` where the consumer
/// did not answer within [`PROBE_PATIENCE`].
fn probe_round_trip(flag: &AtomicU32) -> Option<Duration> {
    let start = Instant::now();
    let mut times = [Duration::ZERO; PROBE_ROUNDS as usize];
    for i in 0..=PROBE_ROUNDS {
        let sent = Instant::now();
        flag.store(2 * i + 1, Ordering::Release);
        let mut waits = 0;
        while flag.load(Ordering::Acquire) != 2 * i + 2 {
            if start.elapsed() > PROBE_PATIENCE {
                flag.store(PROBE_DONE, Ordering::Release);
                return None;
            }
            wait_a_little(&mut waits);
        }
        if i > 0 {
            times[i as usize - 1] = sent.elapsed();
        }
    }
    flag.store(PROBE_DONE, Ordering::Release);
    times.sort_unstable();
    Some(times[times.len() / 2])
}

/// The consumer's side of the probe: where the producer has begun it, each odd value it
/// sets comes back one higher until it is done (or [`PROBE_PATIENCE`] passed). Whether it
/// had begun.
fn echo_while_probed(flag: &AtomicU32) -> bool {
    let v = flag.load(Ordering::Acquire);
    if v == PROBE_DONE || v.is_multiple_of(2) {
        return false;
    }
    let start = Instant::now();
    let mut waits = 0;
    loop {
        let v = flag.load(Ordering::Acquire);
        if v == PROBE_DONE || start.elapsed() > PROBE_PATIENCE {
            return true;
        }
        if !v.is_multiple_of(2) {
            // not over the producer's PROBE_DONE: only where the value is still the one seen
            let _ = flag.compare_exchange(v, v + 1, Ordering::AcqRel, Ordering::Acquire);
            waits = 0;
        } else {
            wait_a_little(&mut waits);
        }
    }
}

/// How many rows beyond its own the consumer makes census rows for the producer (which is
/// up to [`RING`] rows ahead of it).
pub(super) const CENSUS_AHEAD: usize = RING + 2;

/// Census rows a sweep has: the producer's, its ring's, the consumer's and those the
/// consumer makes ahead.
pub(super) const CENSUS_ROWS: usize = 2 * RING + 6;

/// A thread's scratch for a row of right planes before [`reverse_padded`].
pub(super) type CensusScratch = (Vec<u8>, Vec<bool>);

/// A row's census: the left planes ([j][x], 6 planes), whether the left census is valid,
/// and the right census reversed and padded ([j][k] over 7 planes of w + D: planes 0..6
/// at k = w − 1 − x, plane 6 is 48 where the pixel is invalid (or k ≥ w), else 0).
pub(super) struct CensusRow {
    pub(super) left: Vec<u8>,
    pub(super) left_ok: Vec<bool>,
    pub(super) right: Vec<u8>,
    /// C(x, d) of the row, [x][d] (w × D).
    pub(super) costs: Vec<u8>,
}

impl CensusRow {
    pub(super) fn new(width: usize, nd: usize) -> Self {
        CensusRow {
            left: vec![0; 6 * width],
            left_ok: vec![false; width],
            right: vec![0; 7 * (width + nd)],
            costs: vec![0; width * nd],
        }
    }

    /// The row's census as the producer's kernels take it (`gray`: the left image).
    pub(super) fn inputs<'a>(&'a self, gray: &'a [u8], width: usize, y: usize) -> DownwardRow<'a> {
        DownwardRow { left: &self.left, left_ok: &self.left_ok, right: &self.right, gray, width, y }
    }
}

/// The census rows of a sweep: the next row nobody has taken, the free buffers, and the
/// rows the consumer made ahead of the producer, in order.
pub(super) struct CensusQueue {
    pub(super) next: usize,
    pub(super) free: Vec<CensusRow>,
    pub(super) ready: VecDeque<(usize, CensusRow)>,
}

/// The lock of a mutex whose holder cannot leave it inconsistent (a panic there ends the
/// sweep anyway).
pub(super) fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A channel's next message, waiting a while before sleeping (a row takes tens of
/// microseconds, a thread's wake-up about as long); while it has not come, `idle` does a
/// piece of other work (false: none left).
pub(super) fn receive<T>(rx: &mpsc::Receiver<T>, mut idle: impl FnMut() -> bool) -> Option<T> {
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
pub(super) const SPINS: u32 = 64;
pub(super) const YIELDS: u32 = 512;

/// One step of waiting for the other thread: a spin, then (after [`SPINS`]) a yield of
/// the core. Where another thread shares the core — the other half of the pipeline, or
/// the caller's own work — spinning would burn the time slice that thread needs to make
/// what is waited for: with a busy loop beside it on one core, the kept matcher took 3.4×
/// its time instead of OpenCV's 1.6×.
pub(super) fn wait_a_little(waits: &mut u32) {
    if *waits < SPINS {
        std::hint::spin_loop();
    } else {
        std::thread::yield_now();
    }
    *waits += 1;
}
