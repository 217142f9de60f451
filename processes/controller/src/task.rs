//! The controller role's step (see `emsus_bus::protocol`): one corner's controller with its
//! fault schedule and its memory, used by the in-process runner and the controller process alike.

use emsus_bus::faults::{self, Fault, Target};
use emsus_bus::samples::{CurrentCommand, PlantState};
use emsus_bus::scenario::ControllerKind;
use emsus_bus::topics::stream;
use emsus_bus::{Corner, Scenario};

use crate::{Controller, ControllerError, CornerMeasurement, measurement};

/// One corner's controller as a task: `PlantState{k}` in, `CurrentCommand{k}` out.
#[derive(Debug, Clone)]
pub struct ControllerTask {
    corner: Corner,
    controller: Controller,
    /// The faults it applies: its output faults and the drops of the states it receives.
    faults: Vec<Fault>,
    /// The actuator's current limit (A), for the out-of-range fault.
    limit_a: f64,
    dt_s: f64,
    run_id: u64,
    /// The last measurement it got (held over a dropped state).
    measured: Option<CornerMeasurement>,
    /// The last step it answered.
    last: Option<u64>,
}

impl ControllerTask {
    /// The controller of `corner` for a validated scenario, stamping `run_id`: the kind the
    /// scenario gives that corner ([`emsus_bus::scenario::ControllerParams::at`]), or `kind` at
    /// every corner. A kind that is not built in (`python`) is an error: it runs as a process
    /// of its own; so is an LQR that cannot be designed.
    pub fn new(
        corner: Corner,
        kind: Option<ControllerKind>,
        s: &Scenario,
        run_id: u64,
    ) -> Result<Self, ControllerError> {
        let a = &s.actuator;
        let faults = s
            .fault_schedule()
            .into_iter()
            .filter(|f| {
                f.target == Target::Controller(corner)
                    || f.target == Target::Stream(stream::PLANT_STATE)
            })
            .collect();
        let params = s.controller.at(corner, kind);
        Ok(Self {
            corner,
            controller: Controller::new(
                params.kind,
                &params,
                &crate::lqr::CornerModel::of(s, corner),
                a.max_current_a,
            )?,
            faults,
            limit_a: a.max_current_a,
            dt_s: s.dt_s,
            run_id,
            measured: None,
            last: None,
        })
    }

    /// The command for `state` (its step may be later than the last one plus one: after a stall
    /// the controller's memory spans the whole gap).
    pub fn step(&mut self, state: &PlantState) -> CurrentCommand {
        let step = state.step;
        let gap = self.last.map_or(1, |l| step - l) as f64;
        let fresh = measurement(&state.corners[self.corner.index()]);
        let m = faults::held(
            &self.faults,
            faults::SampleAt {
                stream: stream::PLANT_STATE,
                step,
                corner: self.corner,
            },
            fresh,
            &mut self.measured,
        );
        // The oracle reads the whole state it received (it is not realisable anyway).
        let current_a = self.controller.command(&m, Some(state), self.dt_s * gap);
        let current_a =
            faults::controller_output(&self.faults, self.corner, step, current_a, self.limit_a);
        self.last = Some(step);
        CurrentCommand {
            run_id: self.run_id,
            step,
            corner: self.corner.index() as u32,
            reserved: 0,
            current_a,
        }
    }

    /// The corner it controls.
    pub fn corner(&self) -> Corner {
        self.corner
    }
}
