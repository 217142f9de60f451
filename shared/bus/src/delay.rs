//! The `delay` fault of a stream, at its publisher: a wrapper around the topic's [`Outbox`] that
//! holds each sample back while a delay of its stream is active.

use emsus_types::faults::{Fault, Kind, Target, stream_delay};

use crate::{BusError, Outbox, Stamped};

/// A publisher with its stream's delay faults.
pub struct Delayed<T: Stamped> {
    outbox: Outbox<T>,
    delays: Vec<Fault>,
}

impl<T: Stamped> Delayed<T> {
    /// `outbox` with the `delay` faults of `schedule` on its stream.
    pub fn new(outbox: Outbox<T>, schedule: &[Fault]) -> Self {
        let label = outbox.label();
        let delays = schedule
            .iter()
            .filter(|f| f.target == Target::Stream(label) && matches!(f.kind, Kind::Delay(_)))
            .cloned()
            .collect();
        Self { outbox, delays }
    }

    /// Sends `sample` after any delay of its step (the role sleeps: that is the fault).
    pub fn send(&self, sample: T) -> Result<(), BusError> {
        if let Some(d) = stream_delay(&self.delays, self.outbox.label(), sample.step()) {
            std::thread::sleep(d);
        }
        self.outbox.send(sample)
    }

    /// The publisher itself.
    pub fn outbox(&self) -> &Outbox<T> {
        &self.outbox
    }
}
