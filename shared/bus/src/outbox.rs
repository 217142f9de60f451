//! The sending end of a topic.

use std::sync::atomic::Ordering;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;

use crate::topic::{EXPENDABLE, Stalls};
use crate::{BusError, Stamped, ice};

/// The sending end of a topic.
pub struct Outbox<T: Stamped> {
    pub(super) service:
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    pub(super) publisher: Publisher<ipc::Service, T, ()>,
    pub(super) notifier: Option<iceoryx2::port::notifier::Notifier<ipc::Service>>,
    pub(super) label: &'static str,
    pub(super) stalls: Option<Stalls>,
}

impl<T: Stamped> Outbox<T> {
    /// The stream label of the topic (the name faults use).
    pub fn label(&self) -> &'static str {
        self.label
    }

    /// Reads which subscribers of the topic are expendable (call it once every role is ready);
    /// returns how many. Always 0 for a publisher that is not sparing.
    pub fn find_expendable(&self) -> usize {
        let Some(stalls) = &self.stalls else {
            return 0;
        };
        let mut ids = Vec::new();
        self.service.dynamic_config().list_subscribers(|d| {
            if d.subscriber_name.as_str() == EXPENDABLE {
                ids.push((d.subscriber_id.value(), None));
            }
            CallbackProgression::Continue
        });
        let n = ids.len();
        if let Ok(mut r) = stalls.receivers.lock() {
            *r = ids;
        }
        n
    }

    /// Samples not delivered to a stalled expendable subscriber.
    pub fn skipped(&self) -> u64 {
        self.stalls
            .as_ref()
            .map_or(0, |s| s.skipped.load(Ordering::Relaxed))
    }

    /// Sends one sample (copied into shared memory) and wakes blocked subscribers.
    pub fn send(&self, sample: T) -> Result<(), BusError> {
        if let Some(s) = &self.stalls {
            s.begin_send();
        }
        self.publisher
            .send_copy(sample)
            .map_err(ice(|| format!("send on `{}`", self.label)))?;
        if let Some(n) = &self.notifier {
            n.notify()
                .map_err(ice(|| format!("notify on `{}`", self.label)))?;
        }
        Ok(())
    }
}
