//! The threads a vector of cars is stepped on: the caller's and workers of their own, each worker
//! owning its share of the cars. A call hands each worker a job over a channel and does the
//! caller's share meanwhile; between the calls of a training loop (tens of microseconds of Python)
//! the workers spin for their next job rather than sleep, so a step costs no wake-up.

use std::any::Any;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TryRecvError, bounded};

/// What a worker is given: a job on its cars, whose answer comes back boxed.
type Job<T> = Box<dyn FnOnce(&mut Vec<T>) -> Box<dyn Any + Send> + Send>;

/// How long a thread waiting on a channel spins before it sleeps. Long: waking a sleeping thread
/// can take a millisecond on a virtual machine whose idle CPU halts, ten times a step of 64 cars;
/// a training loop calls again well within it.
const SPIN: Duration = Duration::from_millis(10);

/// The next message of `rx`, spinning for [`SPIN`] first; `None` once its sender is gone.
fn receive<M>(rx: &Receiver<M>) -> Option<M> {
    let start = Instant::now();
    loop {
        match rx.try_recv() {
            Ok(m) => return Some(m),
            Err(TryRecvError::Disconnected) => return None,
            Err(TryRecvError::Empty) if start.elapsed() < SPIN => std::thread::yield_now(),
            Err(TryRecvError::Empty) => return rx.recv().ok(),
        }
    }
}

struct Worker<T> {
    jobs: Option<Sender<Job<T>>>,
    answers: Receiver<Box<dyn Any + Send>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// Items of type `T` split in runs, the first the caller's, each other one a worker's.
pub(crate) struct Shares<T: Send + 'static> {
    mine: Vec<T>,
    workers: Vec<Worker<T>>,
    /// The items a run holds (the last may hold fewer).
    run: usize,
    len: usize,
}

/// A worker's thread has gone (a panic in a job).
#[derive(Debug)]
pub(crate) struct Lost;

impl<T: Send + 'static> Shares<T> {
    /// `items` on `threads` threads (the caller's and up to `threads - 1` workers).
    pub(crate) fn new(mut items: Vec<T>, threads: usize) -> std::io::Result<Self> {
        let len = items.len();
        let run = len.div_ceil(threads.max(1)).max(1);
        let mut rest = items.split_off(run.min(len));
        let mut workers = Vec::new();
        while !rest.is_empty() {
            let tail = rest.split_off(run.min(rest.len()));
            let mut cars = std::mem::replace(&mut rest, tail);
            let (jobs, job_rx) = bounded::<Job<T>>(1);
            let (answer_tx, answers) = bounded(1);
            let thread = std::thread::Builder::new()
                .name("emsus-cars".into())
                .spawn(move || {
                    while let Some(job) = receive(&job_rx) {
                        if answer_tx.send(job(&mut cars)).is_err() {
                            break;
                        }
                    }
                })?;
            workers.push(Worker {
                jobs: Some(jobs),
                answers,
                thread: Some(thread),
            });
        }
        Ok(Self {
            mine: items,
            workers,
            run,
            len,
        })
    }

    /// How many items in all.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Every item once, one from each thread's run in turn: jobs given to the first few items of
    /// this order are spread over the threads.
    pub(crate) fn spread(&self) -> Vec<usize> {
        let threads = self.len.div_ceil(self.run);
        (0..self.run)
            .flat_map(|round| (0..threads).map(move |i| i * self.run + round))
            .filter(|&at| at < self.len)
            .collect()
    }

    /// `f(item, arg)` of every item with its argument of `args` (one an item, in order), each
    /// thread on its own run at the same time: the answers in order.
    pub(crate) fn each<A, R, F>(&mut self, mut args: Vec<A>, f: F) -> Result<Vec<R>, Lost>
    where
        A: Send + 'static,
        R: Send + 'static,
        F: Fn(&mut T, A) -> R + Clone + Send + 'static,
    {
        assert_eq!(args.len(), self.len, "one argument an item");
        let mut rest = args.split_off(self.mine.len());
        for w in &self.workers {
            let tail = rest.split_off(self.run.min(rest.len()));
            let own = std::mem::replace(&mut rest, tail);
            let f = f.clone();
            let job: Job<T> = Box::new(move |items: &mut Vec<T>| {
                let answers: Vec<R> = items.iter_mut().zip(own).map(|(t, a)| f(t, a)).collect();
                Box::new(answers) as Box<dyn Any + Send>
            });
            w.jobs.as_ref().ok_or(Lost)?.send(job).map_err(|_| Lost)?;
        }
        let mut all: Vec<R> = self
            .mine
            .iter_mut()
            .zip(args)
            .map(|(t, a)| f(t, a))
            .collect();
        for w in &self.workers {
            let answers = receive(&w.answers).ok_or(Lost)?;
            all.extend(*answers.downcast::<Vec<R>>().map_err(|_| Lost)?);
        }
        Ok(all)
    }
}

impl<T: Send + 'static> Drop for Shares<T> {
    fn drop(&mut self) {
        for w in &mut self.workers {
            // The worker's loop ends when its job channel closes.
            w.jobs.take();
            if let Some(t) = w.thread.take() {
                let _ = t.join();
            }
        }
    }
}
