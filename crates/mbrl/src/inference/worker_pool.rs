//! [`WorkerPool`]: threads started once that run the parts of a parallel forward pass, so
//! that a plan's dozens of forward passes do not each spawn and join threads. Jobs and their
//! completions travel on crossbeam channels; between jobs a worker spins for a few tens of
//! microseconds (a plan's passes come in bursts) before it blocks, so it wakes fast inside a
//! plan and costs nothing between plans. The workers inherit the creating thread's priority.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TryRecvError};

/// Most threads a pool runs (the caller's included): the parts of a job are laid out in
/// fixed arrays of this size, so that dispatching one allocates nothing.
pub const MAX_THREADS: usize = 8;

/// How long an idle worker (or the waiting caller) spins before it blocks.
const SPIN: Duration = Duration::from_micros(50);

type Task = dyn Fn(usize) + Sync;

/// One part of a job: the task (borrowed for the duration of [`WorkerPool::run`], which
/// waits for every part before it returns) and the part's index.
struct Job {
    task: *const Task,
    part: usize,
}

// SAFETY: the task is `Sync`, and `run` keeps it alive until every worker reported back.
unsafe impl Send for Job {}

/// A pool of `threads − 1` workers; the calling thread runs the last part itself.
pub struct WorkerPool {
    jobs: Vec<Sender<Job>>,
    done: Receiver<bool>,
    handles: Vec<JoinHandle<()>>,
}

impl std::fmt::Debug for WorkerPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorkerPool")
            .field("threads", &self.threads())
            .finish()
    }
}

fn spin_recv<T>(rx: &Receiver<T>) -> Option<T> {
    let start = Instant::now();
    loop {
        match rx.try_recv() {
            Ok(v) => return Some(v),
            Err(TryRecvError::Disconnected) => return None,
            Err(TryRecvError::Empty) if start.elapsed() < SPIN => std::hint::spin_loop(),
            Err(TryRecvError::Empty) => return rx.recv().ok(),
        }
    }
}

impl WorkerPool {
    /// A pool for `threads` threads in all (1 to [`MAX_THREADS`]: the caller alone at
    /// least).
    pub fn new(threads: usize) -> std::io::Result<Self> {
        let threads = threads.clamp(1, MAX_THREADS);
        let (done_tx, done) = crossbeam_channel::unbounded();
        let mut jobs = Vec::new();
        let mut handles = Vec::new();
        for i in 1..threads {
            let (tx, rx) = crossbeam_channel::bounded::<Job>(1);
            let done_tx = done_tx.clone();
            let handle = std::thread::Builder::new()
                .name(format!("lf-pool-{i}"))
                .spawn(move || {
                    while let Some(job) = spin_recv(&rx) {
                        // SAFETY: `run` keeps the task alive until this part reports.
                        let task = unsafe { &*job.task };
                        let ok = catch_unwind(AssertUnwindSafe(|| task(job.part))).is_ok();
                        if done_tx.send(ok).is_err() {
                            break;
                        }
                    }
                })?;
            jobs.push(tx);
            handles.push(handle);
        }
        Ok(Self {
            jobs,
            done,
            handles,
        })
    }

    /// Threads in all, the caller's included.
    pub fn threads(&self) -> usize {
        self.jobs.len() + 1
    }

    /// Runs `task(0)` … `task(parts − 1)` in parallel (parts ≤ [`WorkerPool::threads`]; the
    /// last on the calling thread) and returns when all are done. A part that panics makes
    /// `run` panic once every part has finished.
    pub fn run(&mut self, parts: usize, task: &(dyn Fn(usize) + Sync)) {
        let parts = parts.clamp(1, self.threads());
        // SAFETY: only the lifetime is erased; `Wait` below does not let this function
        // return (or unwind) before every sent part has reported back.
        let erased: &'static Task = unsafe { std::mem::transmute(task) };
        let mut wait = Wait {
            done: &self.done,
            pending: 0,
            failed: false,
        };
        for (part, tx) in self.jobs.iter().take(parts - 1).enumerate() {
            let job = Job { task: erased, part };
            if tx.send(job).is_ok() {
                wait.pending += 1;
            } else {
                // A worker that is gone (it cannot be: workers only exit when the pool
                // drops): do its part here.
                task(part);
            }
        }
        task(parts - 1);
        wait.finish();
        assert!(!wait.failed, "a worker's part of the job panicked");
    }
}

/// Waits for the outstanding parts, also while unwinding from a panic of the caller's part.
struct Wait<'a> {
    done: &'a Receiver<bool>,
    pending: usize,
    failed: bool,
}

impl Wait<'_> {
    fn finish(&mut self) {
        while self.pending > 0 {
            match spin_recv(self.done) {
                Some(ok) => self.failed |= !ok,
                None => self.failed = true,
            }
            self.pending -= 1;
        }
    }
}

impl Drop for Wait<'_> {
    fn drop(&mut self) {
        self.finish();
    }
}

impl Drop for WorkerPool {
    fn drop(&mut self) {
        self.jobs.clear(); // closes the channels: idle workers return
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn every_part_runs_once_per_call_on_threads_started_once() {
        let mut pool = WorkerPool::new(3).unwrap();
        let hits: Vec<AtomicUsize> = (0..3).map(|_| AtomicUsize::new(0)).collect();
        let names = std::sync::Mutex::new(std::collections::BTreeSet::new());
        for _ in 0..100 {
            pool.run(3, &|p| {
                hits[p].fetch_add(1, Ordering::Relaxed);
                let name = std::thread::current().name().map(str::to_owned);
                names.lock().unwrap().insert(name);
            });
        }
        assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 100));
        // Two workers and the caller, no others: the threads were not respawned.
        assert_eq!(names.lock().unwrap().len(), 3);
        pool.run(1, &|p| assert_eq!(p, 0));
    }

    #[test]
    fn a_panicking_part_panics_the_caller_after_the_others_finish() {
        let mut pool = WorkerPool::new(2).unwrap();
        let finished = AtomicUsize::new(0);
        let r = catch_unwind(AssertUnwindSafe(|| {
            pool.run(2, &|p| {
                if p == 0 {
                    panic!("part 0");
                }
                std::thread::sleep(Duration::from_millis(20));
                finished.fetch_add(1, Ordering::Relaxed);
            })
        }));
        assert!(r.is_err());
        assert_eq!(finished.load(Ordering::Relaxed), 1);
        // The pool still works.
        pool.run(2, &|_| {
            finished.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(finished.load(Ordering::Relaxed), 3);
    }
}
