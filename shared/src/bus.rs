//! The bus: samples on shared memory, one iceoryx2 prefix per run, typed topics, and the wait
//! strategies by which a role waits for its next sample.
//!
//! Every sample layout (`#[repr(C)]`, `ZeroCopySend`, a versioned type name) and every service
//! name and setting lives here, so no role spells them. The supervisor creates every service
//! (central-daemon style) and roles only open them. Each data topic is paired with an event
//! service of the same name: publishers notify it after a send when a subscriber may be blocked.

use std::fmt::Debug;
use std::marker::PhantomData;
use std::rc::Rc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::service::port_factory::PortFactory as _;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::Corner;
use crate::faults::{Fault, Kind, Target};
use crate::samples::StepsDone;
use crate::scenario::stream;

/// Run identifier stamped into every sample.
pub type RunId = u64;

/// Prefix of every iceoryx2 resource emsus creates; a run appends its run id.
pub const PREFIX_FAMILY: &str = "emsus_";

/// The iceoryx2 resource prefix of a run: `emsus_<run id in hex>_`.
pub fn run_prefix(run_id: RunId) -> String {
    format!("{PREFIX_FAMILY}{run_id:016x}_")
}

/// Why the bus could not be set up or used.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The prefix is not a valid iceoryx2 file name.
    #[error("invalid bus prefix `{prefix}`")]
    Prefix {
        /// The prefix.
        prefix: String,
    },
    /// An iceoryx2 call failed.
    #[error("{what}: {message}")]
    Iceoryx {
        /// What was being done, naming the service.
        what: String,
        /// iceoryx2's error.
        message: String,
    },
    /// No sample came within the deadline.
    #[error("no `{topic}` sample for step {step} within {waited_ms} ms")]
    Timeout {
        /// The topic waited on.
        topic: &'static str,
        /// The step that was expected.
        step: u64,
        /// How long was waited.
        waited_ms: u128,
    },
}

/// The error of an iceoryx2 call; `what` is only formatted when the call failed, so the hot
/// path never allocates.
fn ice<E: Debug>(what: impl FnOnce() -> String) -> impl FnOnce(E) -> BusError {
    move |e| BusError::Iceoryx {
        what: what(),
        message: format!("{e:?}"),
    }
}

/// The iceoryx2 configuration of a run: the default one with the run's prefix.
pub fn run_config(prefix: &str) -> Result<Config, BusError> {
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|_| BusError::Prefix {
        prefix: prefix.to_string(),
    })?;
    Ok(config)
}

/// An iceoryx2 node for one process of a run. Signal handling is left to emsus (the supervisor
/// handles Ctrl-C; roles end by the default action of SIGTERM and SIGKILL).
pub fn node(config: &Config, name: &str) -> Result<Node<ipc::Service>, BusError> {
    let node_name = NodeName::new(name).map_err(ice(|| format!("node name `{name}`")))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(ice(|| format!("create node `{name}`")))
}

/// Whether the run has a live node named `name` (iceoryx2's dead-node detection: a node whose
/// process ended is dead, or gone once cleaned up). For the roles, whose nodes all exist before the
/// first step, `false` while stepping means the process is gone.
pub fn node_alive(config: &Config, name: &str) -> bool {
    let mut alive = false;
    let _ = Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Alive(view) = &state
            && iceoryx2::node::NodeView::details(view)
                .as_ref()
                .is_some_and(|d| d.name() == name)
        {
            alive = true;
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    });
    alive
}

/// How a role waits for its next sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// Block on the topic's event service (a syscall per hop, lowest CPU).
    Block,
    /// Busy-poll (fastest with a core per process; starves others on a small machine).
    Spin,
    /// Poll and yield the core between polls.
    Yield,
    /// Yield for a while, then block.
    Hybrid,
    /// Off the critical path (the road, the supervisor, the logger): drain what is there, then
    /// wait a fixed interval. No listener, so publishers never pay to wake it.
    Interval,
}

impl WaitStrategy {
    /// Every strategy.
    pub const ALL: [WaitStrategy; 4] = [
        WaitStrategy::Block,
        WaitStrategy::Spin,
        WaitStrategy::Yield,
        WaitStrategy::Hybrid,
    ];

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            WaitStrategy::Block => "block",
            WaitStrategy::Spin => "spin",
            WaitStrategy::Yield => "yield",
            WaitStrategy::Hybrid => "hybrid",
            WaitStrategy::Interval => "interval",
        }
    }

    /// The strategy of a name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Whether a waiter may sleep on the event service, so that publishers must notify.
    pub fn may_block(self) -> bool {
        matches!(self, WaitStrategy::Block | WaitStrategy::Hybrid)
    }
}

/// How long the hybrid strategy yields before it blocks.
const HYBRID_YIELD: Duration = Duration::from_micros(200);

/// The poll interval of [`WaitStrategy::Interval`]: at 50 000 steps/s, 250 steps, far inside the
/// road's window and the collectors' buffers.
pub const POLL_INTERVAL: Duration = Duration::from_millis(5);

/// How long a sample may be late before its receiver asks iceoryx2's dead-node detection whether
/// the sender's node still lives.
pub const LIVENESS_SLICE: Duration = Duration::from_millis(5);

/// A sample that carries its run and step.
pub trait Stamped: Copy + Debug + ZeroCopySend + 'static {
    /// Run id.
    fn run_id(&self) -> RunId;
    /// Step index.
    fn step(&self) -> u64;
    /// Every physical value is finite (a sample that is not is rejected like one of another
    /// run). Commands are exempt: the actuator checks them itself, as a driver would.
    fn finite(&self) -> bool {
        true
    }
}

/// The iceoryx2 name of a service of the run.
fn service_name(name: &str) -> Result<ServiceName, BusError> {
    ServiceName::new(name).map_err(ice(|| format!("service name `{name}`")))
}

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

impl<T: Stamped> Topic<T> {
    fn new(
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
            delays: Vec::new(),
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
const EXPENDABLE: &str = "expendable";

/// An expendable subscriber's port id and when its publisher last skipped it.
type Expendable = (u128, Option<Instant>);

/// What a sparing publisher knows of its expendable subscribers: their port ids and when it last
/// skipped each. Shared with the publisher's backpressure handler.
#[derive(Clone)]
struct Stalls {
    limit: Duration,
    receivers: Arc<Mutex<Vec<Expendable>>>,
    skipped: Arc<AtomicU64>,
}

impl Stalls {
    fn new(limit: Duration) -> Self {
        Self {
            limit,
            receivers: Arc::default(),
            skipped: Arc::default(),
        }
    }

    /// The handler: wait for any subscriber that is not expendable; skip an expendable one whose
    /// buffer has been full for the limit, and at once while it was skipped within the limit (a
    /// stalled subscriber costs one wait, not one per sample).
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
        let recent = last.is_some_and(|t| t.elapsed() < self.limit);
        if recent || info.elapsed_time >= self.limit {
            *last = Some(Instant::now());
            self.skipped.fetch_add(1, Ordering::Relaxed);
            BackpressureAction::DiscardData
        } else {
            std::thread::yield_now();
            BackpressureAction::Retry
        }
    }
}

/// The sending end of a topic.
pub struct Outbox<T: Stamped> {
    service: iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Option<iceoryx2::port::notifier::Notifier<ipc::Service>>,
    label: &'static str,
    stalls: Option<Stalls>,
    /// The run's `delay` faults on this stream (see [`Outbox::delayed_by`]).
    delays: Vec<Fault>,
}

impl<T: Stamped> Outbox<T> {
    /// Applies the `delay` faults of `schedule` on this topic's stream: [`Outbox::send`] holds a
    /// sample back for as long as one is active at its step (the role sleeps: that is the fault).
    pub fn delayed_by(mut self, schedule: &[Fault]) -> Self {
        self.delays = schedule
            .iter()
            .filter(|f| f.target == Target::Stream(self.label) && matches!(f.kind, Kind::Delay(_)))
            .cloned()
            .collect();
        self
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

    /// Sends one sample (copied into shared memory) and wakes blocked subscribers, after any
    /// active delay fault of its stream.
    pub fn send(&self, sample: T) -> Result<(), BusError> {
        if let Some(d) = crate::faults::stream_delay(&self.delays, self.label, sample.step()) {
            std::thread::sleep(d);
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

/// How many empty polls pass between two readings of the clock while waiting by polling alone
/// (spin, yield).
///
/// A process switch on this kind of virtual machine flushes the TLB (no PCID), so every page a
/// poll touches costs a page walk on each turn: reading the clock (the vDSO's code and data
/// pages) on every poll made each turn measurably slower. Timeouts are milliseconds and those
/// polls microseconds apart, so reading the clock every 64th poll is still far finer than any
/// deadline. A strategy that may sleep between polls reads it on every poll.
const POLLS_PER_CLOCK_READ: u32 = 64;

/// The time a wait has taken. Polling alone, it is read only every [`POLLS_PER_CLOCK_READ`]
/// polls and starts at the first reading, so a sample found in the first polls never reads the
/// clock at all. A zero timeout is over at once.
#[derive(Debug)]
struct PollClock {
    start: Option<Instant>,
    every: u32,
    polls: u32,
    waited: Duration,
}

impl PollClock {
    fn new(wait: WaitStrategy) -> Self {
        let polling = matches!(wait, WaitStrategy::Spin | WaitStrategy::Yield);
        Self {
            start: (!polling).then(Instant::now),
            every: if polling { POLLS_PER_CLOCK_READ } else { 1 },
            polls: 0,
            waited: Duration::ZERO,
        }
    }

    fn waited(&mut self, timeout: Duration) -> Duration {
        if timeout.is_zero() {
            return Duration::ZERO;
        }
        self.polls += 1;
        if self.polls.is_multiple_of(self.every) {
            let start = *self.start.get_or_insert_with(Instant::now);
            self.waited = start.elapsed();
        }
        self.waited
    }
}

/// The receiving end of a topic.
pub struct Inbox<T: Stamped> {
    subscriber: Subscriber<ipc::Service, T, ()>,
    listener: Option<iceoryx2::port::listener::Listener<ipc::Service>>,
    wait: WaitStrategy,
    run_id: RunId,
    label: &'static str,
    rejected: u64,
    /// Take the first sample of the step asked for or later (an expendable subscriber).
    catch_up: bool,
    /// The boards that tell when nobody else on this role's CPU needs it: while they do, the
    /// yield strategy and hybrid's yielding phase spin instead (see [`Progress`]). No boards:
    /// never.
    mates: Rc<Mates>,
    /// Polls while spinning, for the occasional yield.
    spins: u32,
}

impl<T: Stamped> Inbox<T> {
    /// Spins instead of yielding while waiting for a step `mates` are ready for
    /// ([`Mates::ready`]).
    pub fn spin_when(&mut self, mates: Rc<Mates>) {
        self.mates = mates;
    }

    /// Samples rejected so far for a wrong run id or step, or a value that is not finite.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The next sample if one is there, of any step of this run.
    pub fn try_next(&mut self) -> Result<Option<T>, BusError> {
        loop {
            let got = self
                .subscriber
                .receive()
                .map_err(ice(|| format!("receive on `{}`", self.label)))?;
            match got {
                None => return Ok(None),
                Some(s) if s.run_id() == self.run_id && s.finite() => return Ok(Some(*s)),
                Some(_) => self.rejected += 1,
            }
        }
    }

    /// Waits up to `timeout` for the next sample of this run, whatever its step; `None` when
    /// none came.
    pub fn next_any(&mut self, timeout: Duration) -> Result<Option<T>, BusError> {
        let mut clock = PollClock::new(self.wait);
        loop {
            if let Some(s) = self.try_next()? {
                return Ok(Some(s));
            }
            let waited = clock.waited(timeout);
            if waited >= timeout {
                return Ok(None);
            }
            self.pause(waited, timeout, None)?;
        }
    }

    /// One wait of the strategy between two polls, waiting for `step` if known.
    fn pause(
        &mut self,
        waited: Duration,
        timeout: Duration,
        step: Option<u64>,
    ) -> Result<(), BusError> {
        // Hybrid spins only in its yielding phase: a paced run still sleeps between steps.
        let may_spin = match self.wait {
            WaitStrategy::Yield => true,
            WaitStrategy::Hybrid => waited < HYBRID_YIELD,
            _ => false,
        };
        if may_spin && step.is_some_and(|k| self.mates.ready(k)) {
            self.spins = self.spins.wrapping_add(1);
            if self.spins.is_multiple_of(SPINS_PER_YIELD) {
                std::thread::yield_now();
            } else {
                std::hint::spin_loop();
            }
            return Ok(());
        }
        match self.wait {
            WaitStrategy::Spin => std::hint::spin_loop(),
            WaitStrategy::Yield => std::thread::yield_now(),
            WaitStrategy::Hybrid if waited < HYBRID_YIELD => std::thread::yield_now(),
            WaitStrategy::Block | WaitStrategy::Hybrid => self.block(timeout - waited)?,
            // A timed pause, not a synchronisation: the samples wait in the buffer meanwhile.
            WaitStrategy::Interval => std::thread::sleep(POLL_INTERVAL.min(timeout - waited)),
        }
        Ok(())
    }

    /// Waits for the sample of `step`, until `timeout`. Samples of another run or step are
    /// counted in [`Inbox::rejected`] and dropped, never returned. An expendable subscriber takes
    /// a later step too, and drops only older ones.
    pub fn next(&mut self, step: u64, timeout: Duration) -> Result<T, BusError> {
        let mut clock = PollClock::new(self.wait);
        loop {
            if let Some(s) = self.try_next()? {
                if s.step() == step || (self.catch_up && s.step() > step) {
                    return Ok(s);
                }
                self.rejected += 1;
                continue;
            }
            let waited = clock.waited(timeout);
            if waited >= timeout {
                return Err(BusError::Timeout {
                    topic: self.label,
                    step,
                    waited_ms: waited.as_millis(),
                });
            }
            self.pause(waited, timeout, Some(step))?;
        }
    }

    /// Waits for the sample of `step` in slices of `slice`, asking `go_on` after every empty
    /// slice whether to keep waiting (an error or `false` ends the wait: `false` gives `None`),
    /// and failing after `timeout` in all.
    pub fn next_watched<E: From<BusError>>(
        &mut self,
        step: u64,
        slice: Duration,
        timeout: Duration,
        mut go_on: impl FnMut() -> Result<bool, E>,
    ) -> Result<Option<T>, E> {
        let start = Instant::now();
        loop {
            match self.next(step, slice) {
                Ok(s) => return Ok(Some(s)),
                Err(BusError::Timeout { .. }) => {}
                Err(e) => return Err(e.into()),
            }
            if !go_on()? {
                return Ok(None);
            }
            let waited = start.elapsed();
            if waited >= timeout {
                return Err(BusError::Timeout {
                    topic: self.label,
                    step,
                    waited_ms: waited.as_millis(),
                }
                .into());
            }
        }
    }

    /// Waits for the sample of `step` while the node `sender` lives: `None` once it is gone
    /// (asked after every [`LIVENESS_SLICE`] without a sample), failing after `timeout` in all.
    pub fn next_while_alive(
        &mut self,
        step: u64,
        timeout: Duration,
        config: &Config,
        sender: &str,
    ) -> Result<Option<T>, BusError> {
        self.next_watched(step, LIVENESS_SLICE, timeout, || {
            Ok::<_, BusError>(node_alive(config, sender))
        })
    }

    fn block(&self, remaining: Duration) -> Result<(), BusError> {
        if let Some(l) = &self.listener {
            // A notification that arrived since the last poll returns at once, so no wake-up is
            // lost; a stale one only costs one more poll. The slice bounds the wait so that the
            // caller's deadline is honoured.
            match l.timed_wait(|_| {}, remaining.min(Duration::from_millis(50))) {
                // A signal (a stop and continue, say) cut the wait short: poll again.
                Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(ice(|| format!("wait on `{}`", self.label))(e)),
            }
        }
        Ok(())
    }
}

/// How many polls a spinning wait makes between two yields: a safety valve for anything off the
/// critical path that wants the CPU, not part of the step's hand-offs.
const SPINS_PER_YIELD: u32 = 256;

/// A role's progress board: an iceoryx2 blackboard with one entry, the steps the role has done
/// ([`StepsDone`]): a controller its commands, the actuator its outputs.
///
/// Why it exists: yielding processes that share a CPU take turns, and on this kind of machine a
/// turn (a process switch) costs about 2 us. A role that knows nobody else on its CPU has work
/// before the sample it waits for arrives spins instead of yielding: no turn is wasted on the
/// others, and the sample is seen the moment it lands. The boards are how it knows, at the cost
/// of one store per step for the writer and a load per poll for the waiter. Which boards a role
/// reads, and how far ahead of the awaited step each must be, is [`crate::role::spin_rule`].
#[derive(Debug, Clone)]
pub struct Progress {
    name: String,
}

/// A role's end of its progress board.
pub struct ProgressWriter {
    _writer: iceoryx2::port::writer::Writer<ipc::Service, u64>,
    entry: iceoryx2::port::writer::EntryHandleMut<ipc::Service, u64, StepsDone>,
    run_id: RunId,
}

/// The progress boards a waiting role reads: it may spin while waiting for step k once every
/// board shows at least k + its lead steps done.
#[derive(Default)]
pub struct Mates {
    boards: Vec<Board>,
    run_id: RunId,
}

/// One progress board as a waiter reads it: its reader, its entry and the lead it must show.
struct Board {
    _reader: iceoryx2::port::reader::Reader<ipc::Service, u64>,
    entry: iceoryx2::port::reader::EntryHandle<ipc::Service, u64, StepsDone>,
    lead: u64,
}

/// The progress board as created by the supervisor; dropping it releases it.
pub struct CreatedProgress {
    _board: iceoryx2::service::port_factory::blackboard::PortFactory<ipc::Service, u64>,
}

impl Progress {
    /// The board of `role` (written by controllers and the actuator).
    pub fn of(role: crate::Role) -> Self {
        Self {
            name: format!("emsus/progress/{}", role.node_name()),
        }
    }

    fn service_name(&self) -> Result<ServiceName, BusError> {
        service_name(&self.name)
    }

    /// Creates the board (the supervisor, with the topics).
    pub fn create(&self, node: &Node<ipc::Service>) -> Result<CreatedProgress, BusError> {
        let board = node
            .service_builder(&self.service_name()?)
            .blackboard_creator::<u64>()
            .add::<StepsDone>(0, StepsDone::default())
            .max_readers(4)
            .max_nodes(8)
            .create()
            .map_err(ice(|| format!("create board `{}`", self.name)))?;
        Ok(CreatedProgress { _board: board })
    }

    fn open(
        &self,
        node: &Node<ipc::Service>,
    ) -> Result<iceoryx2::service::port_factory::blackboard::PortFactory<ipc::Service, u64>, BusError>
    {
        node.service_builder(&self.service_name()?)
            .blackboard_opener::<u64>()
            .open()
            .map_err(ice(|| format!("open board `{}`", self.name)))
    }

    /// The role's writer.
    pub fn writer(
        &self,
        node: &Node<ipc::Service>,
        run_id: RunId,
    ) -> Result<ProgressWriter, BusError> {
        let writer = self
            .open(node)?
            .writer_builder()
            .create()
            .map_err(ice(|| format!("writer on `{}`", self.name)))?;
        let entry = writer
            .entry::<StepsDone>(&0)
            .map_err(ice(|| format!("entry of `{}`", self.name)))?;
        Ok(ProgressWriter {
            _writer: writer,
            entry,
            run_id,
        })
    }
}

impl ProgressWriter {
    /// Records that the role has done `step`.
    pub fn done(&self, step: u64) {
        self.entry.update_with_copy(StepsDone {
            run_id: self.run_id,
            steps: step + 1,
        });
    }
}

impl Mates {
    /// Reads the boards of `rule`'s roles, each with its lead (none: never spin).
    pub fn of(
        node: &Node<ipc::Service>,
        rule: &[(crate::Role, u64)],
        run_id: RunId,
    ) -> Result<Self, BusError> {
        let mut boards = Vec::new();
        for &(role, lead) in rule {
            let p = Progress::of(role);
            let reader = p
                .open(node)?
                .reader_builder()
                .create()
                .map_err(ice(|| format!("reader on `{}`", p.name)))?;
            let entry = reader
                .entry::<StepsDone>(&0)
                .map_err(ice(|| format!("entry of `{}`", p.name)))?;
            boards.push(Board {
                _reader: reader,
                entry,
                lead,
            });
        }
        Ok(Self { boards, run_id })
    }

    /// Whether there are boards and each shows, for this run, `step` + its lead steps done.
    pub fn ready(&self, step: u64) -> bool {
        !self.boards.is_empty()
            && self.boards.iter().all(|b| {
                let a = *b.entry.get();
                a.run_id == self.run_id && a.steps >= step + b.lead
            })
    }
}

/// Every topic of a run.
pub mod topics {
    use super::*;
    use crate::samples::*;

    /// How far the road may run ahead of the plant (steps): more than it can fall behind in
    /// one poll interval at any speed the bus reaches.
    pub const ROAD_WINDOW: u64 = 1024;

    /// Buffer of the supervisor's and the logger's subscriptions: their slack before they would
    /// hold the plant back (steps).
    pub const COLLECTOR_BUFFER: usize = 2048;

    /// Road samples, road -> plant (and collectors).
    pub fn road() -> Topic<RoadSample> {
        Topic::new("emsus/road".into(), stream::ROAD, COLLECTOR_BUFFER, 1, 4)
    }

    /// Plant state, plant -> controllers, actuator, collectors.
    pub fn plant_state() -> Topic<PlantState> {
        Topic::new(
            "emsus/plant-state".into(),
            stream::PLANT_STATE,
            COLLECTOR_BUFFER,
            1,
            10,
        )
    }

    /// The current command of one corner, controller -> actuator.
    pub fn current_command(corner: Corner) -> Topic<CurrentCommand> {
        Topic::new(
            format!("emsus/current-command/{}", corner.name()),
            stream::CURRENT_COMMAND,
            COLLECTOR_BUFFER,
            1,
            4,
        )
    }

    /// Actuator output, actuator -> plant, road (its progress), collectors. The plant has a
    /// second publisher: it speaks for a dead actuator (no force) so that the run goes on.
    pub fn actuator_output() -> Topic<ActuatorOutput> {
        Topic::new(
            "emsus/actuator-output".into(),
            stream::ACTUATOR_OUTPUT,
            COLLECTOR_BUFFER,
            2,
            4,
        )
    }

    /// Role status, roles -> supervisor.
    pub fn status() -> Topic<RoleStatus> {
        Topic::new("emsus/status".into(), "status", 256, 16, 2)
    }

    /// Run control, supervisor -> roles.
    pub fn control() -> Topic<Control> {
        Topic::new("emsus/control".into(), "control", 16, 1, 16)
    }
}

/// Removes the run's iceoryx2 domain segment (a node counter iceoryx2 creates per prefix and never
/// removes, as it has no owner). Call it only when no process of the run is alive any more.
#[allow(unsafe_code)]
pub fn remove_domain_segment(config: &Config) -> bool {
    // SAFETY: iceoryx2 requires that no other process uses the domain (the prefix). Every prefix
    // belongs to one run, and the caller has checked that no node of it is alive.
    unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(config) }
        .unwrap_or(false)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::samples::CurrentCommand;

    fn command(run_id: RunId, step: u64) -> CurrentCommand {
        CurrentCommand {
            run_id,
            step,
            corner: 0,
            reserved: 0,
            current_a: step as f64,
        }
    }

    #[test]
    fn every_strategy_keeps_its_deadline_though_polls_read_the_clock_rarely() {
        let run_id: RunId = 0x7e58_0000_0000_0000 | u64::from(std::process::id());
        let config = run_config(&run_prefix(run_id)).expect("config");
        {
            let node = node(&config, "test").expect("node");
            let topic = topics::current_command(Corner::RearLeft);
            let _created = topic.create(&node).expect("create");
            let _out = topic.publisher(&node, true).expect("publisher");
            for wait in [
                WaitStrategy::Yield,
                WaitStrategy::Hybrid,
                WaitStrategy::Block,
                WaitStrategy::Interval,
            ] {
                let mut inbox = topic.subscriber(&node, 4, run_id, wait).expect("sub");
                let start = Instant::now();
                let late = inbox.next(0, Duration::from_millis(30));
                let took = start.elapsed();
                assert!(matches!(late, Err(BusError::Timeout { .. })), "{wait:?}");
                assert!(
                    took >= Duration::from_millis(30) && took < Duration::from_millis(300),
                    "{wait:?} gave up after {took:?}"
                );
                // A zero timeout polls once and gives up at once.
                assert!(inbox.next(0, Duration::ZERO).is_err());
            }
        }
        remove_domain_segment(&config);
    }

    #[test]
    fn a_waiter_may_spin_only_once_every_board_shows_its_lead_for_this_run() {
        let run_id: RunId = 0x7e59_0000_0000_0000 | u64::from(std::process::id());
        let config = run_config(&run_prefix(run_id)).expect("config");
        {
            let node = node(&config, "test").expect("node");
            let fl = crate::Role::Controller(Corner::FrontLeft);
            let fr = crate::Role::Controller(Corner::FrontRight);
            let _a = Progress::of(fl).create(&node).expect("board");
            let _b = Progress::of(fr).create(&node).expect("board");
            let w_fl = Progress::of(fl).writer(&node, run_id).expect("writer");
            let w_fr = Progress::of(fr).writer(&node, run_id).expect("writer");
            let mates = Mates::of(&node, &[(fl, 1), (fr, 1)], run_id).expect("mates");
            assert!(!mates.ready(0), "nothing answered yet");
            w_fl.done(0);
            assert!(!mates.ready(0), "FR has not answered step 0");
            w_fr.done(0);
            assert!(mates.ready(0));
            assert!(!mates.ready(1), "lead 1: step 1 needs its answers");
            // A board of another run (a stale writer) never counts.
            let other = Mates::of(&node, &[(fl, 0)], run_id + 1).expect("mates");
            assert!(!other.ready(0));
            assert!(!Mates::default().ready(0), "no boards: never spin");
        }
        remove_domain_segment(&config);
    }

    #[test]
    fn samples_of_another_run_or_step_are_counted_and_never_returned() {
        // Its own prefix, so this test never meets a run or another test.
        let run_id: RunId = 0x7e57_0000_0000_0000 | u64::from(std::process::id());
        let config = run_config(&run_prefix(run_id)).expect("config");
        {
            let node = node(&config, "test").expect("node");
            let topic = topics::current_command(Corner::FrontLeft);
            let _created = topic.create(&node).expect("create");
            let out = topic.publisher(&node, false).expect("publisher");
            let mut inbox = topic
                .subscriber(&node, 16, run_id, WaitStrategy::Yield)
                .expect("subscriber");
            out.send(command(run_id + 1, 0)).expect("send");
            out.send(command(run_id, 5)).expect("send");
            out.send(command(run_id, 0)).expect("send");
            let got = inbox.next(0, Duration::from_secs(1)).expect("step 0");
            assert_eq!((got.run_id, got.step), (run_id, 0));
            assert_eq!(inbox.rejected(), 2, "one wrong run, one wrong step");
            // A plant state with a NaN is rejected too.
            let states = topics::plant_state();
            let _created = states.create(&node).expect("create");
            let out = states.publisher(&node, false).expect("publisher");
            let mut inbox = states
                .subscriber(&node, 16, run_id, WaitStrategy::Yield)
                .expect("subscriber");
            let mut bad = crate::samples::PlantState {
                run_id,
                step: 0,
                ..Default::default()
            };
            bad.corners[2].tyre_load_n = f64::NAN;
            out.send(bad).expect("send");
            out.send(crate::samples::PlantState {
                run_id,
                step: 0,
                ..Default::default()
            })
            .expect("send");
            let got = inbox.next(0, Duration::from_secs(1)).expect("step 0");
            assert!(got.corners[2].tyre_load_n == 0.0);
            assert_eq!(inbox.rejected(), 1, "the NaN state");
            let late = inbox.next(1, Duration::from_millis(20));
            assert!(
                matches!(late, Err(BusError::Timeout { step: 1, .. })),
                "{late:?}"
            );
        }
        // Every port and node of the prefix is gone: leave nothing in shared memory.
        assert!(remove_domain_segment(&config));
    }
}
