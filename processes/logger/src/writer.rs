//! The writer thread: frames and events reach the [`Recorder`] through a bounded channel, so
//! whoever receives them (the logger role on the bus, or an in-process run) never waits for the
//! disk unless the channel is full.

use std::thread::JoinHandle;

use crossbeam_channel::{Sender, TrySendError, bounded};

use crate::recorder::{Level, RecordError, Recorder, RecordingReport};
use crate::series::Frame;

/// Frames the channel holds: about two send batches.
pub const CHANNEL_FRAMES: usize = 4096;

/// What goes to the writer.
// Frames are nearly every item: boxing them would allocate once per step for nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Item {
    /// One step of run `run`.
    Frame(usize, Frame),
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
}

/// The sending end of a writer thread.
pub struct Writer {
    tx: Sender<Item>,
    handle: JoinHandle<Result<RecordingReport, RecordError>>,
    dropped: u64,
}

/// The writer thread ended before it was told to (it failed: [`Writer::finish`] says why).
#[derive(Debug, thiserror::Error)]
#[error("the recording writer stopped")]
pub struct WriterGone;

impl Writer {
    /// Starts the thread that owns `recorder`.
    pub fn spawn(mut recorder: Recorder) -> Result<Self, RecordError> {
        let (tx, rx) = bounded::<Item>(CHANNEL_FRAMES);
        let handle = std::thread::Builder::new()
            .name("rrd-writer".into())
            .spawn(move || {
                for item in rx {
                    match item {
                        Item::Frame(run, f) => recorder.push(run, &f)?,
                        Item::Event {
                            run,
                            step,
                            t_s,
                            level,
                            text,
                        } => recorder.event(run, step, t_s, level, &text)?,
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
        })
    }

    /// Hands over an item, waiting while the channel is full (back-pressure).
    pub fn send(&self, item: Item) -> Result<(), WriterGone> {
        self.tx.send(item).map_err(|_| WriterGone)
    }

    /// Hands over an item if there is room, else counts it as dropped (real-time runs).
    pub fn send_or_drop(&mut self, item: Item) -> Result<(), WriterGone> {
        match self.tx.try_send(item) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(_)) => {
                self.dropped += 1;
                Ok(())
            }
            Err(TrySendError::Disconnected(_)) => Err(WriterGone),
        }
    }

    /// Items dropped by [`Writer::send_or_drop`].
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Closes the channel and waits for a complete file.
    pub fn finish(self) -> Result<RecordingReport, RecordError> {
        drop(self.tx);
        match self.handle.join() {
            Ok(result) => result,
            Err(_) => Err(RecordError::Rerun {
                path: "writer thread".into(),
                source: "the recording writer thread panicked".into(),
            }),
        }
    }
}
