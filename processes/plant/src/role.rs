//! The plant role: for each step publishes `PlantState{k}`, waits for `ActuatorOutput{k}` and
//! integrates [t_k, t_k+1]. With `--realtime` it paces step k to start at t0 + k dt on the wall
//! clock, and measures each step's latency (publish of the state to arrival of the force).

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use emsus_bus::Role;
use emsus_bus::bus::{BusError, RunId, topics};
use emsus_bus::faults::health;
use emsus_bus::role::{RoleContext, RoleReport};
use emsus_bus::samples::{ActuatorCorner, ActuatorOutput};
use emsus_bus::scenario::VehicleParams;

use crate::Plant;

/// The output of a lost actuator: no command taken, no current, no force.
fn lost_actuator(run_id: RunId, step: u64) -> ActuatorOutput {
    ActuatorOutput {
        run_id,
        step,
        corners: [ActuatorCorner {
            command_a: f64::NAN,
            health: health::ACTUATOR_LOST,
            ..ActuatorCorner::default()
        }; 4],
    }
}

/// Runs the plant role for `steps` steps of `dt_s`.
pub fn run(
    ctx: &RoleContext,
    params: &VehicleParams,
    schedule: &[emsus_bus::faults::Fault],
    steps: u64,
    dt_s: f64,
) -> Result<RoleReport, BusError> {
    let mut link = ctx.link(Role::Plant)?;
    // A stalled controller must not hold the plant back: its corner is passive meanwhile.
    let out = topics::plant_state()
        .sparing_publisher(&link.node, ctx.wait.may_block(), ctx.stall)?
        .delayed_by(schedule);
    let mut road = topics::road().subscriber(
        &link.node,
        topics::ROAD_WINDOW as usize + 2,
        ctx.run_id,
        ctx.wait,
    )?;
    let mut forces = topics::actuator_output().subscriber(&link.node, 4, ctx.run_id, ctx.wait)?;
    // Once the controllers beside it have answered, nothing on this CPU needs it: spin.
    forces.spin_when(ctx.mate_boards(&link.node, Role::Plant)?);
    // Speaks for the actuator once its process is gone, so that everyone else goes on.
    let stand_in = topics::actuator_output().publisher(&link.node, ctx.wait.may_block())?;
    let actuator = Role::Actuator.node_name();
    let mut actuator_lost = false;
    let start = link.ready()?;
    let expendable = out.find_expendable();
    tracing::debug!(
        expendable,
        "subscribers the plant may skip while they stall"
    );
    let mut pacer = Pacer::new(start.realtime_start_ns, dt_s);
    let mut at_rest = None;
    let stepping = Instant::now();
    for k in 0..=steps {
        let r = road.next(k, ctx.sample_timeout)?;
        // At rest on the road under the wheels at t = 0, as the in-process runner starts.
        let plant = at_rest.get_or_insert_with(|| Plant::on_road(params, &r.start_m));
        let sent = pacer.wait_for_step(k);
        out.send(
            plant
                .outputs(&r.start_m)
                .to_sample(ctx.run_id, k, &r.start_m),
        )?;
        let got = if actuator_lost {
            None
        } else {
            forces.next_while_alive(k, ctx.sample_timeout, &ctx.config, &actuator)?
        };
        let a = match got {
            Some(a) => a,
            None => {
                if !actuator_lost {
                    tracing::warn!(step = k, "actuator gone: no force from now on");
                    actuator_lost = true;
                }
                stand_in.send(lost_actuator(ctx.run_id, k))?;
                // The plant's own subscription gets the stand-in too: reading it back keeps that
                // buffer from filling (a full one would hold the stand-in publisher back).
                forces.next(k, ctx.sample_timeout)?
            }
        };
        pacer.record(k, sent);
        if k < steps {
            plant.advance(&r.window(), &a.corners.map(|c| c.force_n), dt_s);
        }
    }
    let mut report = pacer.report();
    report.stepping_ns = stepping.elapsed().as_nanos() as u64;
    report.step = steps;
    report.rejected = road.rejected() + forces.rejected();
    report.dropped = out.skipped();
    link.done(report)
}

/// Real-time pacing and latency statistics (inactive as fast as possible).
struct Pacer {
    t0: Option<Instant>,
    dt: Duration,
    /// Latency histogram in microseconds; the last bucket collects everything longer.
    histogram_us: Vec<u32>,
    misses: u64,
    max_ns: u64,
}

impl Pacer {
    fn new(start_unix_ns: u64, dt_s: f64) -> Self {
        let t0 = (start_unix_ns > 0).then(|| {
            let now_unix = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .unwrap_or_default();
            let ahead = Duration::from_nanos(start_unix_ns).saturating_sub(now_unix);
            Instant::now() + ahead
        });
        Self {
            t0,
            dt: Duration::from_secs_f64(dt_s),
            histogram_us: if t0.is_some() {
                vec![0; 100_001]
            } else {
                Vec::new()
            },
            misses: 0,
            max_ns: 0,
        }
    }

    fn deadline(&self, t0: Instant, k: u64) -> Instant {
        t0 + self.dt.mul_f64(k as f64)
    }

    /// Waits for the wall-clock start of step `k` (a deadline, not a synchronisation); returns
    /// when the step's state is sent.
    fn wait_for_step(&self, k: u64) -> Instant {
        if let Some(t0) = self.t0 {
            let due = self.deadline(t0, k);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        Instant::now()
    }

    fn record(&mut self, k: u64, sent: Instant) {
        let Some(t0) = self.t0 else { return };
        let now = Instant::now();
        let latency = now - sent;
        self.max_ns = self.max_ns.max(latency.as_nanos() as u64);
        let bucket = (latency.as_micros() as usize).min(self.histogram_us.len() - 1);
        self.histogram_us[bucket] += 1;
        if now > self.deadline(t0, k + 1) {
            self.misses += 1;
        }
    }

    fn report(&self) -> RoleReport {
        let total: u64 = self.histogram_us.iter().map(|&n| u64::from(n)).sum();
        let mut seen = 0;
        let mut p99_us = 0;
        for (us, &n) in self.histogram_us.iter().enumerate() {
            seen += u64::from(n);
            if seen * 100 >= total * 99 {
                p99_us = us as u64;
                break;
            }
        }
        RoleReport {
            deadline_misses: self.misses,
            latency_p99_ns: if total > 0 { (p99_us + 1) * 1000 } else { 0 },
            latency_max_ns: self.max_ns,
            ..RoleReport::default()
        }
    }
}
