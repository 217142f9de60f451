//! `emsus role NAME ...`: the entry point of every role process, and the one definition of a
//! role's command line ([`RoleArgs`]: parsed here, written by the supervisor with
//! [`RoleArgs::to_args`]). It reads the run's resolved scenario, builds the role's task and hands
//! it to the role module of its crate.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context as _, bail};
use emsus_bus::link::RoleContext;
use emsus_bus::{self as bus, WaitStrategy};
use emsus_types::scenario::ControllerKind;
use emsus_types::{Corner, Role};

use emsus_run::input;

/// A stepping role: `--external` and `emsus role --mates` values.
pub fn stepping_role(s: &str) -> Result<Role, String> {
    match s.parse::<Role>()? {
        Role::Logger => Err("the logger is not a stepping role".to_string()),
        r => Ok(r),
    }
}

/// The default longest wait for one sample while stepping (ms).
const SAMPLE_TIMEOUT_MS: u64 = 10_000;
/// The default longest wait for the supervisor's start and finish (ms).
/// Long: the roles wait for the start while the road synthesises (minutes for the longest road),
/// and they follow the supervisor's death anyway.
const CONTROL_TIMEOUT_MS: u64 = 3_600_000;

/// Arguments of `emsus role`, as the supervisor passes them.
#[derive(Debug, Clone, clap::Args)]
pub struct RoleArgs {
    /// road, plant, controller, actuator, logger or sensor.
    pub name: String,
    /// The corner of a controller: FL, FR, RL or RR.
    #[arg(long)]
    pub corner: Option<Corner>,
    /// The run id (hex) the supervisor printed.
    #[arg(long)]
    pub run_id: String,
    /// The run's resolved scenario (`scenario.toml` in the run directory).
    #[arg(long)]
    pub scenario: PathBuf,
    /// The controller kind of the run (every role: the controllers step it, and it is part of the
    /// scenario fingerprint of every handshake).
    #[arg(long)]
    pub controller: Option<ControllerKind>,
    /// block, spin, yield or hybrid.
    #[arg(long, default_value = "hybrid")]
    pub wait: WaitStrategy,
    /// Pin the process to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// The other critical-path roles pinned to this role's CPU (comma-separated, e.g.
    /// `controller:FL,controller:FR`): the role spins instead of yielding while it knows none of
    /// them has work before its sample comes.
    #[arg(long, value_delimiter = ',', value_parser = stepping_role)]
    pub mates: Vec<Role>,
    /// Longest wait for one sample while stepping (ms).
    #[arg(long, default_value_t = SAMPLE_TIMEOUT_MS)]
    pub sample_timeout_ms: u64,
    /// Longest wait for the supervisor's start and finish (ms).
    #[arg(long, default_value_t = CONTROL_TIMEOUT_MS)]
    pub control_timeout_ms: u64,
    /// How long a live controller may hold the bus back before it counts as stalled (us).
    #[arg(long, default_value_t = crate::DEFAULT_STALL.as_micros() as u64)]
    pub stall_us: u64,
    /// The recording file (logger role).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Also stream to a Rerun viewer (logger role).
    #[arg(long)]
    pub viewer: bool,
    /// The supervisor that spawned this role: the role ends when it dies (the logger closes its
    /// recording first). Not given to roles started by hand.
    #[arg(long)]
    pub supervisor_pid: Option<i32>,
}

impl RoleArgs {
    /// The arguments of `role` of run `run_id` reading `scenario`, with every option at its
    /// default; the supervisor sets what it chooses.
    pub fn of(role: Role, run_id: u64, scenario: &std::path::Path) -> Self {
        Self {
            name: role.command().to_string(),
            corner: match role {
                Role::Controller(c) => Some(c),
                _ => None,
            },
            run_id: format!("{run_id:016x}"),
            scenario: scenario.to_path_buf(),
            controller: None,
            wait: WaitStrategy::Hybrid,
            cpu: None,
            mates: Vec::new(),
            sample_timeout_ms: SAMPLE_TIMEOUT_MS,
            control_timeout_ms: CONTROL_TIMEOUT_MS,
            stall_us: crate::DEFAULT_STALL.as_micros() as u64,
            record: None,
            viewer: false,
            supervisor_pid: None,
        }
    }

    /// The command line that starts this role: `role NAME` and every option, so that parsing
    /// it gives these arguments back.
    pub(crate) fn to_args(&self) -> Vec<String> {
        let mut args = vec!["role".to_string(), self.name.clone()];
        let mut opt = |name: &str, value: String| args.extend([format!("--{name}"), value]);
        if let Some(c) = self.corner {
            opt("corner", c.name().to_string());
        }
        if let Some(k) = self.controller {
            opt("controller", k.name().to_string());
        }
        opt("run-id", self.run_id.clone());
        opt("scenario", self.scenario.display().to_string());
        opt("wait", self.wait.name().to_string());
        opt("sample-timeout-ms", self.sample_timeout_ms.to_string());
        opt("control-timeout-ms", self.control_timeout_ms.to_string());
        opt("stall-us", self.stall_us.to_string());
        if let Some(file) = &self.record {
            opt("record", file.display().to_string());
        }
        if let Some(cpu) = self.cpu {
            opt("cpu", cpu.to_string());
        }
        if !self.mates.is_empty() {
            let names: Vec<String> = self.mates.iter().map(Role::to_string).collect();
            opt("mates", names.join(","));
        }
        if let Some(pid) = self.supervisor_pid {
            opt("supervisor-pid", pid.to_string());
        }
        if self.viewer {
            args.push("--viewer".to_string());
        }
        args
    }
}

/// Makes the kernel end this role when its supervisor dies, even by SIGKILL: SIGKILL, or SIGTERM
/// for the logger, which then closes its recording. A supervisor already gone ends it at once.
fn follow_supervisor(role: Role, pid: i32) -> anyhow::Result<()> {
    use nix::sys::signal::Signal;
    let signal = if role == Role::Logger {
        Signal::SIGTERM
    } else {
        Signal::SIGKILL
    };
    nix::sys::prctl::set_pdeathsig(signal).context("cannot follow the supervisor")?;
    if nix::unistd::getppid().as_raw() != pid {
        bail!("the supervisor (pid {pid}) is gone");
    }
    Ok(())
}

/// Runs one role to the end of the run.
pub fn run(a: &RoleArgs) -> anyhow::Result<()> {
    let role = match (a.name.as_str(), a.corner) {
        ("controller", Some(c)) => Role::Controller(c),
        ("controller", None) => bail!("the controller role needs --corner FL|FR|RL|RR"),
        (name, _) => name.parse().map_err(anyhow::Error::msg)?,
    };
    let run_id = u64::from_str_radix(&a.run_id, 16)
        .with_context(|| format!("--run-id `{}` is not hex", a.run_id))?;
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .try_init();
    let span = tracing::info_span!("role", %role, run_id = %a.run_id);
    let _guard = span.enter();
    if let Some(pid) = a.supervisor_pid {
        follow_supervisor(role, pid)?;
    }
    if let Some(cpu) = a.cpu {
        let mut set = nix::sched::CpuSet::new();
        set.set(cpu).with_context(|| format!("--cpu {cpu}"))?;
        nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set)
            .with_context(|| format!("cannot pin to cpu {cpu}"))?;
    }
    let loaded = input::load(&a.scenario, &[], None)?;
    let s = &loaded.scenario;
    let kind = a.controller;
    let ctx = RoleContext {
        run_id,
        config: bus::run_config(&bus::run_prefix(run_id))?,
        wait: a.wait,
        sample_timeout: Duration::from_millis(a.sample_timeout_ms),
        control_timeout: Duration::from_millis(a.control_timeout_ms),
        stall: Duration::from_micros(a.stall_us.max(1)),
        mates: a.mates.clone(),
        scenario_hash: s.fingerprint(kind),
    };
    let (steps, dt) = (s.steps(), s.dt_s);
    let schedule = s.fault_schedule();
    tracing::info!(steps, wait = a.wait.name(), cpu = ?a.cpu, mates = ?a.mates, "starting");
    let report = match role {
        Role::Road => {
            let build = |progress: &mut dyn FnMut(f64)| {
                input::road_with_progress(&loaded, progress).map_err(anyhow::Error::from)
            };
            emsus_roles::road::run(&ctx, build, dt, &schedule, steps)?
        }
        Role::Sensor => {
            let build = |progress: &mut dyn FnMut(f64)| {
                input::road_with_progress(&loaded, progress).map_err(anyhow::Error::from)
            };
            emsus_roles::sensor::run(&ctx, build, s)?
        }
        Role::Plant => {
            let task = emsus_plant::PlantTask::new(&s.vehicle, steps, dt, run_id);
            emsus_roles::plant::run(&ctx, task, &schedule, steps)?
        }
        Role::Controller(c) => {
            // An FMU unpacks into the run directory (the folder of the run's scenario.toml),
            // one folder per corner: the four processes unpack side by side.
            let run_dir = a.scenario.parent().unwrap_or(std::path::Path::new("."));
            emsus_controller::fmu::unpack_into(&run_dir.join("fmu").join(c.to_string()));
            let mut task = emsus_controller::ControllerTask::new(c, kind, s, run_id)?;
            // The oracle reads the road ahead as well: it builds the run's road as the road
            // role does (not realisable anyway).
            if task.reads_road_ahead() {
                let road = input::road_with_progress(&loaded, &mut |_| {})?;
                task = task.with_road_ahead(|t| road.heights_m(t), s);
            }
            // What its look-ahead did, for the run's summary.
            let report = |t: &emsus_controller::ControllerTask| match t.look_ahead_report() {
                Some(r) => crate::look::write(run_dir, c, &r).map_err(|e| format!("{e:#}")),
                None => Ok(()),
            };
            emsus_roles::controller::run(&ctx, task, &schedule, steps, report)?
        }
        Role::Actuator => {
            let task = emsus_actuator::ActuatorTask::new(s, run_id);
            emsus_roles::actuator::run(&ctx, task, &schedule, steps)?
        }
        Role::Logger => {
            // SIGTERM (from the supervisor) or Ctrl-C: close the recording, then exit.
            let stop = crate::interrupt_flag()?;
            let sinks = emsus_logger::Sinks {
                file: a.record.clone(),
                viewer: a.viewer,
            };
            let label = s.controller.label(kind);
            let info = emsus_run::simulate::run_info_as(s, kind, &label, &a.run_id);
            let sensor = s.controller.reads_sensor(kind);
            emsus_roles::logger::run(&ctx, &sinks, &info, (&schedule, steps, sensor), &stop)?
        }
    };
    tracing::info!(rejected = report.rejected, "done");
    Ok(())
}
