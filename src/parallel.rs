//! The threads one run computes on (`train.threads`): the calling thread plus `threads − 1`
//! long-lived helpers. Work is cut into contiguous chunks, the first done by the calling thread
//! itself while the helpers take the rest, and what is computed, and in which order, does not
//! depend on the number of threads.
//!
//! Why not a rayon pool: training hands work to the helpers every 10–300 µs (each vectorised
//! world step, each network pass or half-minibatch gradient), and rayon parks an idle worker within
//! microseconds; waking it again cost about 70 µs per hand-off on the 2-core virtual machine this
//! was measured on — more than stepping eight landing2d worlds — so two threads ran slower than
//! one. These helpers spin for a few milliseconds after each piece of work before they park, so
//! a hand-off during training costs well under a microsecond, and they sleep when training pauses
//! (evaluation, checkpoints) or ends.

use std::cell::{RefCell, UnsafeCell};
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::{self, JoinHandle, Thread};
use std::time::{Duration, Instant};

/// How long an idle helper spins, waiting for the next piece of work, before it parks.
pub const SPIN_BEFORE_PARKING: Duration = Duration::from_millis(5);

/// A piece of work: called with the lane index (0 = the calling thread).
type Task = dyn Fn(usize) + Sync;

/// What the calling thread and the helpers share.
struct Shared {
    /// Bumped (after `task` is set) each time work is handed out, and at shutdown.
    generation: AtomicU64,
    /// The work of the current generation; written only by the caller that holds `busy`, while
    /// no helper runs.
    task: UnsafeCell<Option<*const Task>>,
    /// Helpers still running the current generation's work.
    pending: AtomicUsize,
    /// Per helper: parked (or about to park), so the next hand-off must wake it.
    sleeping: Vec<AtomicBool>,
    /// A helper's piece of work panicked.
    panicked: AtomicBool,
    shutdown: AtomicBool,
    /// A hand-off is in progress (a nested or concurrent call runs on its caller alone).
    busy: AtomicBool,
}

// SAFETY: `task` is written only by the thread holding `busy` while `pending` is 0 (no helper
// reads it then), and read by helpers only between the generation bump that publishes it and
// their decrement of `pending`; the pointee outlives that window because the caller waits for
// `pending` to reach 0 before it returns.
unsafe impl Sync for Shared {}
unsafe impl Send for Shared {}

/// The calling thread and its helpers.
pub struct Lanes {
    shared: Arc<Shared>,
    helpers: Vec<(Thread, Option<JoinHandle<()>>)>,
}

impl std::fmt::Debug for Lanes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Lanes({} threads)", self.threads())
    }
}

fn helper_loop(shared: &Shared, lane: usize) {
    let me = lane - 1;
    let mut seen = 0u64;
    loop {
        let idle_since = Instant::now();
        let mut spins = 0u32;
        loop {
            let g = shared.generation.load(Ordering::Acquire);
            if g != seen {
                seen = g;
                break;
            }
            spins = spins.wrapping_add(1);
            if !spins.is_multiple_of(256) || idle_since.elapsed() < SPIN_BEFORE_PARKING {
                std::hint::spin_loop();
                continue;
            }
            shared.sleeping[me].store(true, Ordering::SeqCst);
            if shared.generation.load(Ordering::SeqCst) == seen {
                thread::park();
            }
            shared.sleeping[me].store(false, Ordering::SeqCst);
        }
        if shared.shutdown.load(Ordering::Acquire) {
            return;
        }
        // SAFETY: see `Shared`; the generation bump we just observed published `task`.
        let task = unsafe { (*shared.task.get()).expect("work was handed out") };
        let task: &Task = unsafe { &*task };
        if catch_unwind(AssertUnwindSafe(|| task(lane))).is_err() {
            shared.panicked.store(true, Ordering::SeqCst);
        }
        shared.pending.fetch_sub(1, Ordering::AcqRel);
    }
}

/// Waits for the helpers of the current hand-off, even when the caller's own share panicked.
struct WaitForHelpers<'a>(&'a Shared);

impl Drop for WaitForHelpers<'_> {
    fn drop(&mut self) {
        let start = Instant::now();
        let mut spins = 0u32;
        while self.0.pending.load(Ordering::Acquire) != 0 {
            spins = spins.wrapping_add(1);
            if !spins.is_multiple_of(256) || start.elapsed() < Duration::from_micros(200) {
                std::hint::spin_loop();
            } else {
                thread::yield_now();
            }
        }
        self.0.busy.store(false, Ordering::Release);
    }
}

impl Lanes {
    /// `threads` lanes in all (at least 1): the caller and `threads − 1` helper threads, but no
    /// more lanes than the machine has cores (spinning helpers would take turns with the caller
    /// on a shared core; the result is the same with fewer lanes, only slower).
    pub fn new(threads: usize) -> Result<Lanes, String> {
        let cores = thread::available_parallelism().map_or(1, |n| n.get());
        let n_helpers = threads.clamp(1, cores.max(1)) - 1;
        let shared = Arc::new(Shared {
            generation: AtomicU64::new(0),
            task: UnsafeCell::new(None),
            pending: AtomicUsize::new(0),
            sleeping: (0..n_helpers).map(|_| AtomicBool::new(false)).collect(),
            panicked: AtomicBool::new(false),
            shutdown: AtomicBool::new(false),
            busy: AtomicBool::new(false),
        });
        let mut lanes = Lanes {
            shared: shared.clone(),
            helpers: Vec::with_capacity(n_helpers),
        };
        for lane in 1..=n_helpers {
            let s = shared.clone();
            let handle = thread::Builder::new()
                .name(format!("flightschool-lane-{lane}"))
                .spawn(move || helper_loop(&s, lane))
                .map_err(|e| format!("cannot start {n_helpers} helper threads: {e}"))?;
            lanes.helpers.push((handle.thread().clone(), Some(handle)));
        }
        Ok(lanes)
    }

    /// One lane: everything runs on the calling thread.
    pub fn single() -> Arc<Lanes> {
        Arc::new(Lanes::new(1).expect("one lane starts no thread"))
    }

    /// Lanes in all (the calling thread counts).
    pub fn threads(&self) -> usize {
        self.helpers.len() + 1
    }

    /// Runs `task(lane)` for every lane at once, lane 0 on the calling thread, and returns when
    /// all are done. A nested or concurrent call runs every lane on its own caller, in order.
    fn broadcast(&self, task: &(dyn Fn(usize) + Sync + '_)) {
        let shared = &*self.shared;
        if self.helpers.is_empty()
            || shared
                .busy
                .compare_exchange(false, true, Ordering::Acquire, Ordering::Relaxed)
                .is_err()
        {
            (0..self.threads()).for_each(task);
            return;
        }
        // SAFETY: we hold `busy` and `pending` is 0, so no helper reads `task` now; the pointee
        // lives until `WaitForHelpers` has seen every helper finish. The transmute only erases
        // the borrow's lifetime.
        unsafe {
            *shared.task.get() = Some(std::mem::transmute::<
                &(dyn Fn(usize) + Sync + '_),
                *const Task,
            >(task));
        }
        shared.pending.store(self.helpers.len(), Ordering::SeqCst);
        shared.generation.fetch_add(1, Ordering::SeqCst);
        for (i, (thread, _)) in self.helpers.iter().enumerate() {
            if shared.sleeping[i].load(Ordering::SeqCst) {
                thread.unpark();
            }
        }
        {
            let _wait = WaitForHelpers(shared);
            task(0);
        }
        if shared.panicked.swap(false, Ordering::SeqCst) {
            resume_unwind(Box::new("a helper thread panicked"));
        }
    }

    /// Calls `f` on every item; the items are cut into one contiguous chunk per lane and the
    /// first chunk runs on the calling thread.
    pub fn for_each_mut<T: Send>(&self, items: &mut [T], f: impl Fn(&mut T) + Sync) {
        let lanes = self.threads();
        if lanes == 1 || items.len() < 2 {
            items.iter_mut().for_each(f);
            return;
        }
        let size = items.len().div_ceil(lanes);
        let (len, base) = (items.len(), ChunkPtr(items.as_mut_ptr()));
        self.broadcast(&|lane| {
            let start = (lane * size).min(len);
            let end = (start + size).min(len);
            // SAFETY: lane k takes items[k·size .. (k+1)·size], disjoint from every other
            // lane's, and `items` is borrowed mutably until `broadcast` returns.
            let chunk = unsafe { std::slice::from_raw_parts_mut(base.at(start), end - start) };
            chunk.iter_mut().for_each(&f);
        });
    }

    /// `f(0), …, f(n − 1)` computed across the lanes, in order.
    pub fn map<R: Send>(&self, n: usize, f: impl Fn(usize) -> R + Sync) -> Vec<R> {
        if self.threads() == 1 || n < 2 {
            return (0..n).map(f).collect();
        }
        let mut slots: Vec<(usize, Option<R>)> = (0..n).map(|i| (i, None)).collect();
        self.for_each_mut(&mut slots, |(i, slot)| *slot = Some(f(*i)));
        slots
            .into_iter()
            .map(|(_, r)| r.expect("every slot is filled"))
            .collect()
    }
}

thread_local! {
    /// The lanes that fused ops called on this thread may spread their work over.
    static OP_LANES: RefCell<Option<Arc<Lanes>>> = const { RefCell::new(None) };
}

/// While alive, fused network ops called on this thread may spread their work over these lanes
/// ([`op_lanes`]); dropping it restores what was there before. Ops that do so compute every
/// element exactly as on one thread, so a run does not change with the number of lanes.
pub struct OpLanes {
    previous: Option<Arc<Lanes>>,
}

impl OpLanes {
    /// Lets ops on this thread use `lanes` until the returned guard is dropped.
    pub fn enter(lanes: &Arc<Lanes>) -> OpLanes {
        let previous = OP_LANES.with(|l| l.replace(Some(lanes.clone())));
        OpLanes { previous }
    }
}

impl Drop for OpLanes {
    fn drop(&mut self) {
        let previous = self.previous.take();
        OP_LANES.with(|l| *l.borrow_mut() = previous);
    }
}

/// The lanes ops on this thread may use (see [`OpLanes`]); `None` outside any scope, and on
/// helper threads.
pub fn op_lanes() -> Option<Arc<Lanes>> {
    OP_LANES.with(|l| l.borrow().clone())
}

/// The first item of a slice the lanes share out (see `for_each_mut`).
struct ChunkPtr<T>(*mut T);

impl<T> ChunkPtr<T> {
    /// The item at `offset` (through a method, so closures capture the whole `Sync` wrapper).
    fn at(&self, offset: usize) -> *mut T {
        self.0.wrapping_add(offset)
    }
}

impl<T> Clone for ChunkPtr<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for ChunkPtr<T> {}
// SAFETY: each lane touches only its own chunk behind the pointer (see `for_each_mut`), and
// `T: Send`.
unsafe impl<T: Send> Sync for ChunkPtr<T> {}
unsafe impl<T: Send> Send for ChunkPtr<T> {}

impl Drop for Lanes {
    fn drop(&mut self) {
        self.shared.shutdown.store(true, Ordering::SeqCst);
        self.shared.generation.fetch_add(1, Ordering::SeqCst);
        for (thread, handle) in &mut self.helpers {
            thread.unpark();
            if let Some(h) = handle.take() {
                let _ = h.join();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Lanes;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn every_item_is_visited_once_in_order_on_any_number_of_lanes() {
        for threads in 1..=3 {
            let lanes = Lanes::new(threads).unwrap();
            for n in [0usize, 1, 2, 5, 16] {
                let mut items: Vec<usize> = (0..n).collect();
                lanes.for_each_mut(&mut items, |x| *x = *x * 10 + 1);
                assert_eq!(items, (0..n).map(|x| x * 10 + 1).collect::<Vec<_>>());
                assert_eq!(
                    lanes.map(n, |i| i * i),
                    (0..n).map(|i| i * i).collect::<Vec<_>>()
                );
            }
        }
    }

    #[test]
    fn helpers_wake_after_parking_and_nested_calls_run_inline() {
        let lanes = Lanes::new(2).unwrap();
        std::thread::sleep(super::SPIN_BEFORE_PARKING * 3);
        let count = AtomicUsize::new(0);
        let mut items = vec![0u32; 8];
        lanes.for_each_mut(&mut items, |x| {
            *x += 1;
            count.fetch_add(1, Ordering::SeqCst);
            let inner = lanes.map(2, |i| i + 1);
            assert_eq!(inner, vec![1, 2]);
        });
        assert_eq!(items, vec![1; 8]);
        assert_eq!(count.load(Ordering::SeqCst), 8);
    }

    #[test]
    fn op_lanes_are_scoped_to_the_thread_and_the_guard() {
        let two = std::sync::Arc::new(Lanes::new(2).unwrap());
        let one = std::sync::Arc::new(Lanes::new(1).unwrap());
        assert!(super::op_lanes().is_none());
        {
            let _outer = super::OpLanes::enter(&two);
            assert_eq!(super::op_lanes().unwrap().threads(), two.threads());
            {
                let _inner = super::OpLanes::enter(&one);
                assert_eq!(super::op_lanes().unwrap().threads(), 1);
            }
            assert_eq!(super::op_lanes().unwrap().threads(), two.threads());
            // Helper threads see none: their ops run on themselves.
            let seen = two.map(2, |_| super::op_lanes().is_some());
            assert_eq!(seen, vec![true, two.threads() == 1]);
        }
        assert!(super::op_lanes().is_none());
    }

    #[test]
    fn a_panicking_helper_reaches_the_caller() {
        let lanes = Lanes::new(2).unwrap();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            lanes.map(2, |i| if i == 1 { panic!("boom") } else { i })
        }));
        assert!(r.is_err());
        assert_eq!(lanes.map(2, |i| i), vec![0, 1]);
    }
}
