//! A controller's subscription to the look-ahead sensor: the sample of each step a frame is due,
//! waited for while the sensor lives (it runs ahead, so it is in); once it is gone, none.

use emsus_bus::link::RoleContext;
use emsus_bus::topics;
use emsus_bus::{BusError, Inbox};
use emsus_controller::ControllerTask;
use emsus_types::Role;
use emsus_types::samples::LookAhead;

/// The look-ahead samples of a controller that reads the sensor.
pub(crate) struct LookIn {
    inbox: Inbox<LookAhead>,
    sensor: String,
    gone: bool,
}

impl LookIn {
    /// Its subscription, if `task` reads the sensor.
    pub(crate) fn open(
        link: &emsus_bus::link::RoleLink,
        ctx: &RoleContext,
        task: &ControllerTask,
    ) -> Result<Option<Self>, BusError> {
        if !task.reads_sensor() {
            return Ok(None);
        }
        Ok(Some(Self {
            inbox: topics::look_ahead().subscriber(
                &link.node,
                topics::LOOK_AHEAD_BUFFER,
                ctx.run_id,
                ctx.wait,
            )?,
            sensor: Role::Sensor.node_name(),
            gone: false,
        }))
    }

    /// Hands `task` the samples of the steps from `from` to `to` a frame is due at (more than
    /// one after a stall; at step 0 after those of the frames from before the run).
    pub(crate) fn hand(
        &mut self,
        task: &mut ControllerTask,
        from: u64,
        to: u64,
        ctx: &RoleContext,
    ) -> Result<(), BusError> {
        // At the start, first the frames from before the run, stamped step 0.
        if from == 0 {
            for _ in 0..task.look_ahead_before_run() {
                self.take(task, 0, ctx)?;
            }
        }
        for m in from..=to {
            if task.look_ahead_due(m) {
                self.take(task, m, ctx)?;
            }
        }
        Ok(())
    }

    /// Hands `task` the sample of step `m`, waited for while the sensor lives (none once gone).
    fn take(
        &mut self,
        task: &mut ControllerTask,
        m: u64,
        ctx: &RoleContext,
    ) -> Result<(), BusError> {
        let got = match self.gone {
            true => None,
            false => {
                self.inbox
                    .next_while_alive(m, ctx.sample_timeout, &ctx.config, &self.sensor)?
            }
        };
        if got.is_none() && !self.gone {
            tracing::warn!(step = m, "the look-ahead sensor is gone");
            self.gone = true;
        }
        task.take_look_ahead(m, got.as_ref());
        Ok(())
    }

    /// Samples rejected (of another run or step).
    pub(crate) fn rejected(&self) -> u64 {
        self.inbox.rejected()
    }
}

/// [`LookIn::hand`] when the controller reads the sensor: the samples of the steps `from` to `to`.
pub(crate) fn hand(
    look: Option<&mut LookIn>,
    task: &mut ControllerTask,
    (from, to): (u64, u64),
    ctx: &RoleContext,
) -> Result<(), BusError> {
    match look {
        Some(l) => l.hand(task, from, to, ctx),
        None => Ok(()),
    }
}
