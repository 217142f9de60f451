//! The actuator's hardware faults: which are scheduled at a step and what the faulty hardware
//! does instead of the healthy step.

use emsus_types::faults::{Fault, Kind, SampleAt, Target};
use emsus_types::scenario::CoilModel;
use emsus_types::stream;
use emsus_types::{Corner, Health};

use crate::{Actuator, CornerOutput};

impl Actuator {
    /// The same actuators with the actuator faults of `schedule` (others are ignored).
    pub fn with_faults(mut self, schedule: &[Fault]) -> Self {
        self.faults = schedule
            .iter()
            .filter(|f| {
                matches!(f.target, Target::Actuator(_))
                    || f.target == Target::Stream(stream::CURRENT_COMMAND)
            })
            .cloned()
            .collect();
        self
    }

    /// The hardware fault of corner `i` at step `k`, if any (the first scheduled wins).
    fn fault_at(&self, i: usize, k: u64) -> Option<Kind> {
        self.faults
            .iter()
            .find(|f| f.target == Target::Actuator(Corner::ALL[i]) && f.active(k))
            .map(|f| f.kind)
    }

    /// Step `k` with the scheduled faults and checked commands: as [`Actuator::step`] otherwise.
    pub fn step_at(
        &mut self,
        k: u64,
        command_a: &[Option<f64>; 4],
        stroke_m: &[f64; 4],
        stroke_m_per_s: &[f64; 4],
        dt_s: f64,
    ) -> [CornerOutput; 4] {
        let mut checked = command_a.map(|c| self.checked_command(c));
        for (i, c) in checked.iter_mut().enumerate() {
            let corner = Corner::ALL[i];
            let at = SampleAt {
                stream: stream::CURRENT_COMMAND,
                step: k,
                corner,
            };
            if emsus_types::faults::dropped(&self.faults, at) {
                *c = self.checked_command(None);
            }
        }
        let commands = checked.map(|(c, _)| c);
        let mut out = self.step(&commands, stroke_m, stroke_m_per_s, dt_s);
        for (i, o) in out.iter_mut().enumerate() {
            o.health = checked[i].1;
            match self.fault_at(i, k) {
                Some(kind) => self.apply_fault(i, kind, o, stroke_m[i], stroke_m_per_s[i], dt_s),
                None => self.stuck_a[i] = None,
            }
        }
        out
    }

    /// Replaces corner `i`'s healthy output of this step by what the faulty hardware does.
    fn apply_fault(
        &mut self,
        i: usize,
        kind: Kind,
        o: &mut CornerOutput,
        stroke_m: f64,
        v: f64,
        dt_s: f64,
    ) {
        let kf = self.force_constant_n_per_a;
        let r = self.coil_resistance_ohm;
        match kind {
            Kind::OpenCircuit => {
                self.current_a[i] = 0.0;
                self.integral_v[i] = 0.0;
                *o = CornerOutput {
                    force_n: 0.0,
                    current_a: 0.0,
                    // The open terminals show the back-EMF.
                    voltage_v: kf * v,
                    power_w: 0.0,
                    copper_w: 0.0,
                    mechanical_w: 0.0,
                    saturated: false,
                    health: Health::OpenCircuit,
                };
            }
            Kind::ShortCircuit if self.coil == CoilModel::Rl => {
                // The terminals shorted: V = 0, redone from the state before the step.
                self.current_a[i] = self.before_step[i];
                *o = CornerOutput {
                    health: Health::ShortCircuit,
                    ..self.rl_step(i, None, stroke_m, v, dt_s)
                };
            }
            Kind::ShortCircuit => {
                // The healthy step above already moved the state: redo it from the state before,
                // with the back-EMF current as the loop's target and no limit.
                let (decay, mean) = self.lag(dt_s);
                let target = if r > 0.0 { -kf * v / r } else { 0.0 };
                let start = self.before_step[i];
                self.current_a[i] = target + (start - target) * decay;
                let current_a = target + (start - target) * mean;
                let force_n = self.force_n(current_a, stroke_m);
                *o = CornerOutput {
                    force_n,
                    current_a,
                    voltage_v: 0.0,
                    power_w: 0.0,
                    copper_w: r * current_a * current_a,
                    mechanical_w: force_n * v,
                    saturated: false,
                    health: Health::ShortCircuit,
                };
            }
            Kind::StuckCurrent(value) => {
                let held = *self.stuck_a[i].get_or_insert(value.unwrap_or(self.before_step[i]));
                self.current_a[i] = held;
                let force_n = self.force_n(held, stroke_m);
                self.integral_v[i] = 0.0;
                *o = CornerOutput {
                    force_n,
                    current_a: held,
                    voltage_v: r * held + kf * v,
                    power_w: r * held * held + force_n * v,
                    copper_w: r * held * held,
                    mechanical_w: force_n * v,
                    saturated: false,
                    health: Health::StuckCurrent,
                };
            }
            Kind::Derate(factor) => {
                o.force_n *= factor;
                if self.coil == CoilModel::CurrentSource {
                    o.mechanical_w = o.force_n * v;
                    o.power_w = o.copper_w + o.mechanical_w;
                }
                o.health = Health::Derated;
            }
            // Not actuator kinds (validation keeps them off actuator targets).
            _ => {}
        }
    }
}
