//! Every service of a run, created by the supervisor (roles only open them), and its own ports.

use emsus_bus::topics;
use emsus_bus::{self as bus, BusError, Inbox, WaitStrategy};
use emsus_types::RunId;
use emsus_types::samples::{
    ActuatorOutput, Control, ControlCommand, PlantState, RoleState, RoleStatus,
};
use emsus_types::{Corner, Role};

/// Every service of the run, owned by the supervisor, and its own ports.
pub(super) struct Services {
    pub(super) _node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    pub(super) _topics: Vec<Box<dyn std::any::Any>>,
    pub(super) states: Inbox<PlantState>,
    pub(super) outputs: Inbox<ActuatorOutput>,
    pub(super) status: Inbox<RoleStatus>,
    pub(super) control: bus::Outbox<Control>,
    pub(super) run_id: RunId,
    /// The fingerprint of the run's scenario, as its roles read it.
    pub(super) scenario_hash: u64,
}

impl Services {
    pub(super) fn create(
        config: &iceoryx2::prelude::Config,
        run_id: RunId,
        scenario_hash: u64,
    ) -> Result<Self, BusError> {
        let node = bus::node(config, "supervisor")?;
        let mut held: Vec<Box<dyn std::any::Any>> = vec![
            Box::new(topics::road().create(&node)?),
            Box::new(topics::plant_state().create(&node)?),
            Box::new(topics::actuator_output().create(&node)?),
            Box::new(topics::status().create(&node)?),
            Box::new(topics::control().create(&node)?),
            Box::new(bus::Progress::of(Role::Actuator).create(&node)?),
            Box::new(topics::look_ahead().create(&node)?),
        ];
        for c in [Corner::FrontLeft, Corner::FrontRight] {
            held.push(Box::new(topics::road_preview(c).create(&node)?));
        }
        for c in Corner::ALL {
            held.push(Box::new(topics::current_command(c).create(&node)?));
            held.push(Box::new(
                bus::Progress::of(Role::Controller(c)).create(&node)?,
            ));
        }
        // Off the critical path: the supervisor drains its buffers on an interval.
        let states = topics::plant_state().subscriber(
            &node,
            topics::COLLECTOR_BUFFER,
            run_id,
            WaitStrategy::Interval,
        )?;
        let outputs = topics::actuator_output().subscriber(
            &node,
            topics::COLLECTOR_BUFFER,
            run_id,
            WaitStrategy::Interval,
        )?;
        let status = topics::status().subscriber(
            &node,
            topics::STATUS_BUFFER,
            run_id,
            WaitStrategy::Block,
        )?;
        let control = topics::control().publisher(&node, true)?;
        Ok(Self {
            _node: node,
            _topics: held,
            states,
            outputs,
            status,
            control,
            run_id,
            scenario_hash,
        })
    }

    pub(super) fn send(
        &self,
        command: ControlCommand,
        realtime_start_ns: u64,
    ) -> Result<(), BusError> {
        self.control.send(Control {
            run_id: self.run_id,
            step: 0,
            command: command as u32,
            reserved: 0,
            realtime_start_ns,
            scenario_hash: self.scenario_hash,
            version: emsus_types::version::CODE,
        })
    }

    /// The logger's done status among the statuses not read yet, if it sent one.
    pub(super) fn logger_done(&mut self) -> Result<Option<RoleStatus>, BusError> {
        let mut done = None;
        while let Some(s) = self.status.try_next()? {
            if s.state == RoleState::Done as u32 && s.role == Role::Logger.code() {
                done = Some(s);
            }
        }
        Ok(done)
    }
}
