//! A typed topic of the catalogue: its publish-subscribe service, its event service and their
//! settings, and the ports built on it.

use std::marker::PhantomData;
use std::rc::Rc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;

use crate::{BusError, Inbox, Outbox, RunId, Stamped, WaitStrategy, ice, service_name};

/// A typed topic: name and settings of a publish-subscribe service and its event service.
#[derive(Debug, Clone)]
pub struct Topic<T> {
    name: String,
    label: &'static str,
    max_buffer: usize,
    max_publishers: usize,
    max_subscribers: usize,
    _payload: PhantomData<T>,
}

/// A topic's name and settings, for roles in other languages (`emsus layout --json`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceInfo {
    /// The service name (`emsus/plant-state`; `{corner}` where a corner's name goes).
    pub name: String,
    /// The stream's label (the name faults use).
    pub label: &'static str,
    /// The largest buffer a subscriber may ask for.
    pub max_buffer: usize,
    /// How many publishers it may have.
    pub max_publishers: usize,
    /// How many subscribers it may have.
    pub max_subscribers: usize,
}

impl<T: Stamped> Topic<T> {
    /// Its name and settings.
    pub fn info(&self) -> ServiceInfo {
        ServiceInfo {
            name: self.name.clone(),
            label: self.label,
            max_buffer: self.max_buffer,
            max_publishers: self.max_publishers,
            max_subscribers: self.max_subscribers,
        }
    }

    pub(crate) fn new(
        name: String,
        label: &'static str,
        max_buffer: usize,
        publishers: usize,
        subscribers: usize,
    ) -> Self {
        Self {
            name,
            label,
            max_buffer,
            max_publishers: publishers,
            max_subscribers: subscribers,
            _payload: PhantomData,
        }
    }

    /// The service name.
    pub fn name(&self) -> &str {
        &self.name
    }

    fn service_name(&self) -> Result<ServiceName, BusError> {
        service_name(&self.name)
    }

    /// Creates the service and its event service (the supervisor does this once per run).
    pub fn create(&self, node: &Node<ipc::Service>) -> Result<CreatedTopic<T>, BusError> {
        let name = self.service_name()?;
        let pubsub = node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .subscriber_max_buffer_size(self.max_buffer)
            // A full subscriber buffer holds the publisher back (retry until delivered) instead
            // of losing its oldest sample (iceoryx2's default): nothing of a step is ever lost.
            .enable_safe_overflow(false)
            .history_size(0)
            .max_publishers(self.max_publishers)
            .max_subscribers(self.max_subscribers)
            .max_nodes(self.max_publishers + self.max_subscribers + 1)
            .create()
            .map_err(ice(|| format!("create service `{}`", self.name)))?;
        let event = node
            .service_builder(&name)
            .event()
            .max_notifiers(self.max_publishers + 1)
            .max_listeners(self.max_subscribers + 1)
            .max_nodes(self.max_publishers + self.max_subscribers + 2)
            .create()
            .map_err(ice(|| format!("create event service `{}`", self.name)))?;
        Ok(CreatedTopic {
            _pubsub: pubsub,
            _event: event,
        })
    }

    fn open_pubsub(
        &self,
        node: &Node<ipc::Service>,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
        BusError,
    > {
        node.service_builder(&self.service_name()?)
            .publish_subscribe::<T>()
            .open()
            .map_err(ice(|| format!("open service `{}`", self.name)))
    }

    fn open_event(
        &self,
        node: &Node<ipc::Service>,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, BusError> {
        node.service_builder(&self.service_name()?)
            .event()
            .open()
            .map_err(ice(|| format!("open event service `{}`", self.name)))
    }

    /// A publisher on an existing topic; it notifies after each send when `notify` is set.
    /// A full subscriber buffer holds it back until the sample is delivered.
    pub fn publisher(
        &self,
        node: &Node<ipc::Service>,
        notify: bool,
    ) -> Result<Outbox<T>, BusError> {
        self.make_publisher(node, notify, None)
    }

    /// A publisher that stops waiting for an expendable subscriber (see
    /// [`Topic::expendable_subscriber`]) whose buffer has stayed full for `stall`: that subscriber
    /// misses samples until it takes them again, and the others are not held back by it. Which
    /// subscribers are expendable is read by [`Outbox::find_expendable`].
    pub fn sparing_publisher(
        &self,
        node: &Node<ipc::Service>,
        notify: bool,
        stall: Duration,
    ) -> Result<Outbox<T>, BusError> {
        self.make_publisher(node, notify, Some(Stalls::new(stall)))
    }

    fn make_publisher(
        &self,
        node: &Node<ipc::Service>,
        notify: bool,
        stalls: Option<Stalls>,
    ) -> Result<Outbox<T>, BusError> {
        let service = self.open_pubsub(node)?;
        let mut builder = service
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered);
        if let Some(st) = &stalls {
            let st = st.clone();
            builder = builder.set_backpressure_handler(move |info: &BackpressureInfo| st.on(info));
        }
        let publisher = builder
            .create()
            .map_err(ice(|| format!("publisher on `{}`", self.name)))?;
        let notifier = if notify {
            Some(
                self.open_event(node)?
                    .notifier_builder()
                    .create()
                    .map_err(ice(|| format!("notifier on `{}`", self.name)))?,
            )
        } else {
            None
        };
        Ok(Outbox {
            service,
            publisher,
            notifier,
            label: self.label,
            stalls,
        })
    }

    /// A subscriber that a [`Topic::sparing_publisher`] may skip while it stalls, and which then
    /// catches up: [`Inbox::next`] gives the first sample of the step asked for *or later*, and
    /// counts the older (stale) ones as rejected. A controller is one: its corner may go passive
    /// while it is away, but the bus must not wait for it.
    pub fn expendable_subscriber(
        &self,
        node: &Node<ipc::Service>,
        buffer: usize,
        run_id: RunId,
        wait: WaitStrategy,
    ) -> Result<Inbox<T>, BusError> {
        let mut inbox = self.make_subscriber(node, buffer, run_id, wait, Some(EXPENDABLE))?;
        inbox.catch_up = true;
        Ok(inbox)
    }

    /// A subscriber on an existing topic holding up to `buffer` samples.
    pub fn subscriber(
        &self,
        node: &Node<ipc::Service>,
        buffer: usize,
        run_id: RunId,
        wait: WaitStrategy,
    ) -> Result<Inbox<T>, BusError> {
        self.make_subscriber(node, buffer, run_id, wait, None)
    }

    fn make_subscriber(
        &self,
        node: &Node<ipc::Service>,
        buffer: usize,
        run_id: RunId,
        wait: WaitStrategy,
        port: Option<&str>,
    ) -> Result<Inbox<T>, BusError> {
        let service = self.open_pubsub(node)?;
        let mut builder = service
            .subscriber_builder()
            .buffer_size(buffer.min(self.max_buffer));
        if let Some(port) = port {
            let name = PortName::new(port).map_err(ice(|| format!("port name `{port}`")))?;
            builder = builder.name(&name);
        }
        let subscriber = builder
            .create()
            .map_err(ice(|| format!("subscriber on `{}`", self.name)))?;
        let listener = if wait.may_block() {
            Some(
                self.open_event(node)?
                    .listener_builder()
                    .create()
                    .map_err(ice(|| format!("listener on `{}`", self.name)))?,
            )
        } else {
            None
        };
        Ok(Inbox {
            subscriber,
            listener,
            wait,
            run_id,
            label: self.label,
            rejected: 0,
            catch_up: false,
            mates: Rc::default(),
            spins: 0,
        })
    }
}

/// The services of a topic as created by the supervisor; dropping it releases them.
pub struct CreatedTopic<T: Stamped> {
    _pubsub: iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    _event: iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
}

/// The port name of an expendable subscriber.
pub const EXPENDABLE: &str = "expendable";

/// An expendable subscriber's port id and when its publisher last skipped it: the time and the
/// number of the send.
type Expendable = (u128, Option<(Instant, u64)>);

/// What a sparing publisher knows of its expendable subscribers: their port ids and when it last
/// skipped each, and when its current send began. Shared with the publisher's backpressure
/// handler.
#[derive(Clone)]
pub(super) struct Stalls {
    limit: Duration,
    pub(super) receivers: Arc<Mutex<Vec<Expendable>>>,
    pub(super) skipped: Arc<AtomicU64>,
    /// Sends begun so far.
    sends: Arc<AtomicU64>,
    /// When the current send began, in nanoseconds from `epoch`.
    send_began_ns: Arc<AtomicU64>,
    epoch: Instant,
}

impl Stalls {
    fn new(limit: Duration) -> Self {
        Self {
            limit,
            receivers: Arc::default(),
            skipped: Arc::default(),
            sends: Arc::default(),
            send_began_ns: Arc::default(),
            epoch: Instant::now(),
        }
    }

    /// Called as each send begins.
    pub(super) fn begin_send(&self) {
        self.sends.fetch_add(1, Ordering::Relaxed);
        let ns = self.epoch.elapsed().as_nanos() as u64;
        self.send_began_ns.store(ns, Ordering::Relaxed);
    }

    /// The handler: wait for any subscriber that is not expendable; skip an expendable one whose
    /// buffer is full once this send has waited the limit, and at once if it was skipped at the
    /// send before or within the limit. The wait is the send's, not one per subscriber, and a
    /// stalled subscriber stays skipped while it stays full: any number of them cost one wait,
    /// not one each per sample.
    fn on(&self, info: &BackpressureInfo) -> BackpressureAction {
        let Ok(mut receivers) = self.receivers.lock() else {
            return BackpressureAction::Retry;
        };
        let Some((_, last)) = receivers
            .iter_mut()
            .find(|(id, _)| *id == info.receiver_port_id)
        else {
            return BackpressureAction::Retry;
        };
        let send = self.sends.load(Ordering::Relaxed);
        let recent = last.is_some_and(|(t, n)| n + 1 >= send || t.elapsed() < self.limit);
        let began = Duration::from_nanos(self.send_began_ns.load(Ordering::Relaxed));
        let waited = self.epoch.elapsed().saturating_sub(began);
        if recent || waited.max(info.elapsed_time) >= self.limit {
            *last = Some((Instant::now(), send));
            self.skipped.fetch_add(1, Ordering::Relaxed);
            BackpressureAction::DiscardData
        } else {
            std::thread::yield_now();
            BackpressureAction::Retry
        }
    }
}
