//! The writer thread: frames and events reach the [`Recorder`] through a bounded channel, so
//! whoever receives them (the logger role on the bus, or an in-process run) never waits for the
//! disk unless the channel is full.

use std::thread::JoinHandle;

use crossbeam_channel::{Sender, TrySendError, bounded};

use crate::recorder::{Level, RecordError, Recorder, RecordingReport};
use crate::series::Frame;

/// Frames handed over at once: the writer thread wakes once per batch, not once per step
/// (waking it per step cost the bus a tenth of its rate on two cores).
pub const FRAME_BATCH: usize = 256;

/// Items the channel holds: with full batches, about four `send_columns` batches of frames.
pub const CHANNEL_ITEMS: usize = 32;

/// What goes to the writer.
#[derive(Debug, Clone)]
pub enum Item {
    /// Consecutive steps of run `run`.
    Frames(usize, Vec<Frame>),
    /// An event of run `run`.
    Event {
        /// Run index.
        run: usize,
        /// Step.
        step: u64,
        /// Sim time (s).
        t_s: f64,
        /// Severity.
        level: Level,
        /// Text.
        text: String,
    },
    /// What a look-ahead sensor handed the controllers of run `run` at a step.
    Sensed(usize, Box<emsus_types::samples::LookAhead>),
    /// A PNG logged once (static) at an entity path, e.g. a comparison's spectra.
    Image {
        /// Entity path.
        path: String,
        /// The PNG file's bytes.
        png: Vec<u8>,
    },
}

/// The sending end of a writer thread.
pub struct Writer {
    tx: Sender<Item>,
    handle: JoinHandle<Result<RecordingReport, RecordError>>,
    dropped: u64,
    /// Frames not yet handed over, all of run `pending_run`.
    pending: Vec<Frame>,
    pending_run: usize,
}

/// The writer thread ended before it was told to (it failed: [`Writer::finish`] says why).
#[derive(Debug, thiserror::Error)]
#[error("the recording writer stopped")]
pub struct WriterGone;

impl Writer {
    /// Starts the thread that owns `recorder`.
    pub fn spawn(mut recorder: Recorder) -> Result<Self, RecordError> {
        let (tx, rx) = bounded::<Item>(CHANNEL_ITEMS);
        let handle = std::thread::Builder::new()
            .name("rrd-writer".into())
            .spawn(move || {
                for item in rx {
                    match item {
                        Item::Frames(run, frames) => {
                            for f in &frames {
                                recorder.push(run, f)?;
                            }
                        }
                        Item::Event {
                            run,
                            step,
                            t_s,
                            level,
                            text,
                        } => recorder.event(run, step, t_s, level, &text)?,
                        Item::Image { path, png } => recorder.image(&path, png)?,
                        Item::Sensed(run, sample) => recorder.sensed(run, &sample)?,
                    }
                }
                recorder.finish()
            })
            .map_err(|e| RecordError::Rerun {
                path: "writer thread".into(),
                source: Box::new(e),
            })?;
        Ok(Self {
            tx,
            handle,
            dropped: 0,
            pending: Vec::with_capacity(FRAME_BATCH),
            pending_run: 0,
        })
    }

    /// Adds the frame of a step of run `run`; a full batch is handed over, waiting while the
    /// channel is full (back-pressure), or, with `may_drop` (real-time runs), dropped and
    /// counted instead.
    pub fn frame(&mut self, run: usize, frame: Frame, may_drop: bool) -> Result<(), WriterGone> {
        if run != self.pending_run {
            self.flush(false)?;
            self.pending_run = run;
        }
        self.pending.push(frame);
        if self.pending.len() >= FRAME_BATCH {
            self.flush(may_drop)?;
        }
        Ok(())
    }

    fn flush(&mut self, may_drop: bool) -> Result<(), WriterGone> {
        if self.pending.is_empty() {
            return Ok(());
        }
        let frames = std::mem::replace(&mut self.pending, Vec::with_capacity(FRAME_BATCH));
        let item = Item::Frames(self.pending_run, frames);
        if !may_drop {
            return self.tx.send(item).map_err(|_| WriterGone);
        }
        match self.tx.try_send(item) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(Item::Frames(_, lost))) => {
                self.dropped += lost.len() as u64;
                Ok(())
            }
            Err(TrySendError::Full(_)) => Ok(()),
            Err(TrySendError::Disconnected(_)) => Err(WriterGone),
        }
    }

    /// Hands over an event (after the frames before it), waiting while the channel is full.
    /// Hands over what a look-ahead sensor sent at a step of run `run` (its points are drawn in
    /// the 3D view).
    pub fn sensed(
        &mut self,
        run: usize,
        sample: &emsus_types::samples::LookAhead,
    ) -> Result<(), WriterGone> {
        self.event(Item::Sensed(run, Box::new(*sample)))
    }

    /// Logs a PNG image (static) at `path`.
    pub fn image(&mut self, path: &str, png: Vec<u8>) -> Result<(), WriterGone> {
        self.event(Item::Image {
            path: path.to_string(),
            png,
        })
    }

    pub fn event(&mut self, item: Item) -> Result<(), WriterGone> {
        self.flush(false)?;
        self.tx.send(item).map_err(|_| WriterGone)
    }

    /// Hands over event `e` of run `run` of a run of `dt_s` steps, at the level of its kind.
    pub fn log(
        &mut self,
        run: usize,
        e: &emsus_types::events::Event,
        dt_s: f64,
    ) -> Result<(), WriterGone> {
        self.event(Item::Event {
            run,
            step: e.step,
            t_s: e.step as f64 * dt_s,
            level: e.level(),
            text: e.text.clone(),
        })
    }

    /// Frames dropped by [`Writer::frame`] with `may_drop`.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Hands over what is pending, closes the channel and waits for a complete file.
    pub fn finish(mut self) -> Result<RecordingReport, RecordError> {
        let flushed = self.flush(false);
        drop(self.tx);
        match self.handle.join() {
            // A failed hand-over means the thread had already stopped with its error.
            Ok(result) => result.and_then(|r| {
                flushed.map(|()| r).map_err(|e| RecordError::Rerun {
                    path: "writer thread".into(),
                    source: Box::new(e),
                })
            }),
            Err(_) => Err(RecordError::Rerun {
                path: "writer thread".into(),
                source: "the recording writer thread panicked".into(),
            }),
        }
    }
}
