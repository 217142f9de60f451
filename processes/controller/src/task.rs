//! The controller role's step (see `emsus_types::protocol`): one corner's controller with its
//! fault schedule and its memory, used by the in-process runner and the controller process alike.

use emsus_types::faults::{self, Fault, Target};
use emsus_types::samples::{CurrentCommand, LookAhead, PlantState, RoadPreview};
use emsus_types::scenario::{ControllerKind, PreviewSource};
use emsus_types::stream;
use emsus_types::{Corner, Scenario};

use crate::lookahead::LookAheadReport;
use crate::{Controller, ControllerError, CornerMeasurement, measurement};

/// One corner's controller as a task: `PlantState{k}` in, `CurrentCommand{k}` out.
#[derive(Debug)]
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
    /// Its part in the rear-axle preview, if it has one.
    preview: Option<PreviewPart>,
    /// The look-ahead sensor it reads, if it reads one, and how many frames from before the run
    /// it hands over first.
    sensor: Option<(emsus_types::scenario::SensorParams, usize)>,
}

/// A corner's part in the rear-axle preview (`controller.preview`).
#[derive(Debug, Clone)]
enum PreviewPart {
    /// A front corner: publishes the road under it every step.
    Front {
        source: PreviewSource,
        /// The true road under the wheel at the last step (the `road` source).
        last_road_m: Option<f64>,
        /// The road's height from the first step (m): the velocities summed.
        road_m: f64,
        /// The sample of the last step.
        sample: Option<RoadPreview>,
    },
    /// A rear corner: takes the road of the front corner on its track.
    Rear {
        from: Corner,
        /// The sample handed over for the next step.
        pending: Option<RoadPreview>,
    },
}

/// What a rear corner's preview did: steps commanded with it and without it (the run's start,
/// until a wheelbase of the front's road is in, and while none comes).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct PreviewCounts {
    /// Steps with the whole preview.
    pub with: u64,
    /// Steps without it.
    pub without: u64,
}

impl ControllerTask {
    /// The controller of `corner` for a validated scenario, stamping `run_id`: the kind the
    /// scenario gives that corner ([`emsus_types::scenario::ControllerParams::at`]), or `kind` at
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
        let sensor = params.reads_sensor_at(corner).then(|| s.sensor());
        let stream = params.preview() && params.preview_source() != PreviewSource::Sensor;
        let preview = stream.then(|| match corner.is_front() {
            true => PreviewPart::Front {
                source: params.preview_source(),
                last_road_m: None,
                road_m: 0.0,
                sample: None,
            },
            false => PreviewPart::Rear {
                from: corner.same_track(),
                pending: None,
            },
        });
        let model = crate::lqr::CornerModel::of(s, corner);
        let mut controller = Controller::new(params.kind, &params, &model, a.max_current_a)?;
        if let (Some(sensor), Controller::Lqr(l)) = (&sensor, &mut controller) {
            // The rear wheel on a track meets what the sensor saw a wheelbase later.
            let offset_m = match corner.is_front() {
                true => 0.0,
                false => s.vehicle.wheelbase_m(),
            };
            let track = usize::from(!corner.is_left());
            let look = crate::lookahead::SensorPreview::new(
                &model,
                &crate::lqr::Weights::of(&params),
                sensor,
                track,
                offset_m,
                s.speed_m_per_s(),
            )
            .map_err(|reason| ControllerError::Preview { corner, reason })?;
            l.set_look_ahead(look);
        }
        Ok(Self {
            corner,
            controller,
            faults,
            limit_a: a.max_current_a,
            dt_s: s.dt_s,
            run_id,
            measured: None,
            last: None,
            preview,
            sensor: sensor.map(|p| {
                let before = p.before_run(s.vehicle.wheelbase_m(), s.speed_m_per_s(), s.dt_s);
                (p, before.len())
            }),
        })
    }

    /// Gives an oracle the road ahead (`heights_m(t)`: the road's heights under the four wheels
    /// at time t, for the run of scenario `s`; see [`crate::oracle::Oracle::set_road_ahead`]).
    /// Other kinds do not read the road.
    pub fn with_road_ahead(mut self, heights_m: impl Fn(f64) -> [f64; 4], s: &Scenario) -> Self {
        if let Controller::Oracle(o) = &mut self.controller {
            o.set_road_ahead(heights_m, s.steps(), self.dt_s);
        }
        self
    }

    /// Whether it reads the road ahead (an oracle: see [`Self::with_road_ahead`]).
    pub fn reads_road_ahead(&self) -> bool {
        matches!(self.controller, Controller::Oracle(_))
    }

    /// Whether it reads the look-ahead sensor (`preview_source = "sensor"`).
    pub fn reads_sensor(&self) -> bool {
        self.sensor.is_some()
    }

    /// Whether the look-ahead sensor it reads has a sample at step `k` (a frame is due).
    pub fn look_ahead_due(&self, k: u64) -> bool {
        self.sensor
            .as_ref()
            .is_some_and(|(p, _)| p.due(k, self.dt_s))
    }

    /// How many frames from before the run the look-ahead sensor hands over ahead of its sample
    /// of step 0 (stamped step 0).
    pub fn look_ahead_before_run(&self) -> usize {
        self.sensor.as_ref().map_or(0, |(_, n)| *n)
    }

    /// Hands it the look-ahead sensor's sample of a step a frame is due, before [`Self::step`]
    /// of that step (`None`: none came, the sensor is gone).
    pub fn take_look_ahead(&mut self, step: u64, sample: Option<&LookAhead>) {
        if let Controller::Lqr(l) = &mut self.controller {
            l.receive_look_ahead(step, sample);
        }
    }

    /// What its look-ahead did so far, if it reads the sensor.
    pub fn look_ahead_report(&self) -> Option<LookAheadReport> {
        match &self.controller {
            Controller::Lqr(l) => l.look_ahead().map(|p| p.report().clone()),
            _ => None,
        }
    }

    /// The front corner whose road this (rear) corner previews.
    pub fn previews_from(&self) -> Option<Corner> {
        match &self.preview {
            Some(PreviewPart::Rear { from, .. }) => Some(*from),
            _ => None,
        }
    }

    /// Whether this (front) corner publishes the road under it for the rear.
    pub fn publishes_preview(&self) -> bool {
        matches!(self.preview, Some(PreviewPart::Front { .. }))
    }

    /// Hands a rear corner, before its step k, the front's preview of step k - 1 (`None`: none
    /// came; one of another step counts as none: the role that hands it over has checked the
    /// step and counted the others).
    pub fn take_preview(&mut self, sample: Option<RoadPreview>) {
        if let Some(PreviewPart::Rear { pending, .. }) = &mut self.preview {
            *pending = sample;
        }
    }

    /// A front corner's preview of its last step.
    pub fn preview_sample(&self) -> Option<RoadPreview> {
        match &self.preview {
            Some(PreviewPart::Front { sample, .. }) => *sample,
            _ => None,
        }
    }

    /// What a rear corner's preview did so far.
    pub fn preview_counts(&self) -> Option<PreviewCounts> {
        let Some(PreviewPart::Rear { .. }) = &self.preview else {
            return None;
        };
        let (with, without) = match &self.controller {
            Controller::Lqr(l) => l.preview().map_or((0, 0), |p| p.counts()),
            _ => (0, 0),
        };
        Some(PreviewCounts { with, without })
    }

    /// Before the step of `state`: a rear corner takes the front's road of the step before.
    fn preview_in(&mut self, step: u64) {
        let (Some(PreviewPart::Rear { pending, .. }), Controller::Lqr(l)) =
            (&mut self.preview, &mut self.controller)
        else {
            return;
        };
        let got = pending.take();
        let Some(m) = step.checked_sub(1) else {
            return;
        };
        let wanted = got.filter(|p| p.step == m);
        l.receive_preview(m, wanted.map(|p| p.road_m_per_s));
    }

    /// After the step of `state`: a front corner's sample of the road under it.
    fn preview_out(&mut self, state: &PlantState) {
        let Some(PreviewPart::Front {
            source,
            last_road_m,
            road_m,
            sample,
        }) = &mut self.preview
        else {
            return;
        };
        let i = self.corner.index();
        let velocity = match (source, &self.controller) {
            (PreviewSource::Road, _) => {
                let now = state.road_m[i];
                let v = last_road_m.map_or(0.0, |last| (now - last) / self.dt_s);
                *last_road_m = Some(now);
                v
            }
            (PreviewSource::Estimate, Controller::Lqr(l)) => l.road_velocity_estimate(),
            (PreviewSource::Estimate | PreviewSource::Sensor, _) => 0.0,
        };
        *road_m += velocity * self.dt_s;
        *sample = Some(RoadPreview {
            run_id: self.run_id,
            step: state.step,
            corner: i as u32,
            reserved: 0,
            road_m_per_s: velocity,
            road_m: *road_m,
        });
    }

    /// The command for `state` (its step may be later than the last one plus one: after a stall
    /// the controller's memory spans the whole gap).
    pub fn step(&mut self, state: &PlantState) -> CurrentCommand {
        let step = state.step;
        self.preview_in(step);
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
        // The oracle reads the whole state it received (it is not realisable anyway). An FMU
        // steps over the gap from where it is, its time counted in steps.
        let current_a = match &mut self.controller {
            Controller::Fmu(f) => f.command(&m, gap as u64, self.dt_s),
            c => c.command(&m, Some(state), self.dt_s * gap),
        };
        let current_a =
            faults::controller_output(&self.faults, self.corner, step, current_a, self.limit_a);
        self.preview_out(state);
        self.last = Some(step);
        CurrentCommand {
            run_id: self.run_id,
            step,
            corner: self.corner.index() as u32,
            reserved: 0,
            current_a,
        }
    }

    /// Why its controller failed, if it did (an FMU whose call returned Error, Discard or
    /// Fatal): from then on it commands zero.
    pub fn failure(&self) -> Option<&str> {
        match &self.controller {
            Controller::Fmu(f) => f.failure(),
            _ => None,
        }
    }

    /// The corner it controls.
    pub fn corner(&self) -> Corner {
        self.corner
    }
}

/// The four controllers' step as the runners take it: each rear corner that previews first takes
/// its front's road of the step before its own (as on the bus), then every corner's command.
pub fn step_all(controllers: &mut [ControllerTask; 4], state: &PlantState) -> [Option<f64>; 4] {
    if controllers.iter().any(|c| c.previews_from().is_some()) {
        let sent = controllers.each_ref().map(|c| c.preview_sample());
        for c in controllers.iter_mut() {
            if let Some(front) = c.previews_from() {
                c.take_preview(sent[front.index()]);
            }
        }
    }
    controllers
        .each_mut()
        .map(|c| Some(c.step(state).current_a))
}
