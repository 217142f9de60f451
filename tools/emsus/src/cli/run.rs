//! `emsus run`: the raw arguments are first resolved into a [`RunPlan`] (every input checked,
//! every default chosen, nothing written yet), which [`execute`] then carries out.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use emsus_bus::columns::StepRow;
use emsus_bus::events::Event;
use emsus_bus::faults::{Fault, Kind, Target, Watcher};
use emsus_bus::scenario::ControllerKind;
use emsus_bus::{Corner, Health, LoadedScenario, health};
use emsus_road::Road;

use super::{Interrupted, RECORDING, RunArgs, init_logging, run_info};
use crate::input::{self, InputError};
use crate::metrics::MetricsAccumulator;
use crate::output::{self, CommandCounts, CsvWriter, Summary};
use crate::runner::Simulation;
use crate::supervisor::{self, Collector as _};

/// Where a run steps.
pub enum Runner {
    /// In this process, on its road.
    InProcess(Box<Road>),
    /// One process per role, with these options.
    Bus(Box<supervisor::Options>),
}

/// A validated `emsus run`.
pub struct RunPlan {
    /// The scenario with overrides and seed applied.
    pub loaded: LoadedScenario,
    /// The scenario file as given.
    pub scenario_file: PathBuf,
    /// The controller at every corner (`--controller`), else the scenario's own per corner.
    pub controller: Option<ControllerKind>,
    /// The controllers' name (one kind, or each corner's).
    pub label: String,
    /// Where it steps.
    pub runner: Runner,
    /// The run directory, if given.
    pub out: Option<PathBuf>,
    /// Empty an existing run directory first.
    pub force: bool,
    /// Write `timeseries.csv`.
    pub csv: bool,
    /// Write `recording.rrd` into the run directory.
    pub record: bool,
    /// Also stream the run to a Rerun viewer.
    pub viewer: bool,
    /// The fault schedule.
    pub schedule: Vec<Fault>,
    /// Indices of faults this runner does not apply.
    pub not_applied: Vec<usize>,
}

fn bad(message: String) -> anyhow::Error {
    InputError(format!("error: {message}")).into()
}

impl RunPlan {
    /// Checks the arguments and the scenario (its profile file too) and chooses every default.
    pub fn resolve(a: &RunArgs) -> anyhow::Result<Self> {
        if let Some(ms) = a.stall_ms
            && !(ms.is_finite() && ms > 0.0)
        {
            return Err(bad(format!(
                "--stall-ms must be a positive number of milliseconds, got {ms}"
            )));
        }
        if a.in_process {
            let bus_only = [
                ("--external", !a.external.is_empty()),
                ("--realtime", a.realtime),
            ];
            if let Some((flag, _)) = bus_only.iter().find(|(_, given)| *given) {
                return Err(bad(format!(
                    "{flag} applies to a run over the bus; it cannot be combined with --in-process"
                )));
            }
        }
        let mut loaded = input::load(&a.scenario, &a.set, a.seed)?;
        let controller =
            crate::python::apply_script(&mut loaded, a.controller, a.controller_script.as_deref())?;
        let s = &loaded.scenario;
        let label = s.controller.label(controller);
        if a.in_process
            && let Some(c) = emsus_bus::Corner::ALL
                .into_iter()
                .find(|&c| !s.controller.at(c, controller).kind.is_builtin())
        {
            return Err(bad(format!(
                "the {c} controller is a Python script, which runs as a process of its own on the \
                 bus; drop --in-process"
            )));
        }
        if !a.in_process {
            crate::python::check_scripts(&loaded, controller)?;
            // Each built-in corner controller is designed here once before its process is
            // spawned, so that one which cannot be (an LQR's Riccati equation, a preview at a
            // speed that leaves it no step) is an input error, not a lost role.
            for c in emsus_bus::Corner::ALL {
                if s.controller.at(c, controller).kind.is_builtin() {
                    emsus_controller::ControllerTask::new(c, controller, s, 0)
                        .map_err(|e| bad(format!("{e}")))?;
                }
            }
        }
        let schedule = s.fault_schedule();
        let not_applied = schedule
            .iter()
            .filter(|f| !applied(f, a.in_process))
            .map(|f| f.index)
            .collect();
        // Every input problem (the profile file too) is found before anything is written; the
        // road itself is built where it steps: here in process, else in the road role.
        let runner = if a.in_process {
            Runner::InProcess(Box::new(input::road(&loaded)?))
        } else {
            input::check_road(&loaded)?;
            let ready_s =
                a.ready_timeout_s
                    .unwrap_or(if a.external.is_empty() { 10.0 } else { 300.0 });
            Runner::Bus(Box::new(supervisor::Options {
                wait: a.wait.unwrap_or(supervisor::default_wait(a.realtime)),
                realtime: a.realtime,
                external: a.external.clone(),
                ready_timeout: Duration::from_secs_f64(ready_s.max(0.1)),
                // Longer than any stop fault, so that the roles wait out a stopped one.
                sample_timeout: Duration::from_secs(10) + longest_stop(&schedule, s.dt_s),
                stall: supervisor::stall_limit(a.stall_ms, a.realtime, s.dt_s),
                progress: true,
                controller,
                pin: !a.no_pin,
                // The run directory is made in `execute`, which sets the recording's sinks.
                record: emsus_logger::Sinks::default(),
            }))
        };
        Ok(Self {
            scenario_file: a.scenario.clone(),
            controller,
            label,
            runner,
            out: a.out.clone(),
            force: a.force,
            csv: a.csv,
            record: !a.no_record,
            viewer: a.viewer,
            schedule,
            not_applied,
            loaded,
        })
    }
}

/// Runs a plan: writes the run directory, prints the table.
pub fn execute(mut plan: RunPlan) -> anyhow::Result<()> {
    let s = &plan.loaded.scenario;
    let label = plan.label.clone();
    let dir = output::run_dir(plan.out.as_deref(), plan.force, &s.name, "")?;
    init_logging(Some(&dir))?;
    let span = tracing::info_span!("run", scenario = %s.name, seed = s.seed, controller = %label);
    let _guard = span.enter();
    let not_applied = plan.not_applied.clone();
    if !not_applied.is_empty() {
        eprintln!(
            "warning: faults {not_applied:?} are validated but this version does not apply their \
             kind yet, or not in process (process faults and stream delays need the bus)"
        );
    }
    let sinks = emsus_logger::Sinks {
        file: plan.record.then(|| dir.join(RECORDING)),
        viewer: plan.viewer,
    };
    if let Runner::Bus(opts) = &mut plan.runner {
        opts.record = sinks.clone();
    }
    let csv = if plan.csv {
        Some(CsvWriter::create(&dir)?)
    } else {
        None
    };
    // In process the rows go straight to a writer thread; over the bus the logger role records.
    let in_process = matches!(plan.runner, Runner::InProcess(_));
    let writer = match in_process && (sinks.file.is_some() || sinks.viewer) {
        true => {
            let info = run_info(s, &label, "in-process");
            Some(super::start_recording(&sinks, &info, s.dt_s)?)
        }
        false => None,
    };
    let mut outputs = Outputs {
        dt_s: s.dt_s,
        series: crate::psd::Series::new(s.dt_s, s.steps() as usize + 1),
        watcher: Watcher::new(&plan.schedule),
        // Metrics before the first fault and from it on, to see what it did.
        split: plan.schedule.iter().map(|f| f.start_step).min(),
        manual_faults_possible: !in_process,
        before: MetricsAccumulator::new(s.dt_s),
        after: MetricsAccumulator::new(s.dt_s),
        all: MetricsAccumulator::new(s.dt_s),
        csv,
        inputs: Some(crate::replay::Writer::create(&dir)?),
        commands: Default::default(),
        writer,
        write_error: None,
    };
    let interrupt = supervisor::interrupt_flag()?;
    let (rows, wall_s, mut bus, preview) = match &plan.runner {
        Runner::InProcess(road) => {
            tracing::info!(dir = %dir.display(), "in-process run");
            // As a bus run has it: the resolved scenario, for `emsus replay` of this run.
            supervisor::write_resolved_scenario(s, &dir.join("scenario.toml"))?;
            let start = Instant::now();
            let sim = Simulation::new(s, road, plan.controller)
                .map_err(|e| InputError(format!("error: {e}")))?;
            let (rows, preview) = sim.run_reporting(&interrupt, |row| outputs.row(row));
            (rows, start.elapsed().as_secs_f64(), None, preview)
        }
        Runner::Bus(opts) => {
            tracing::info!(dir = %dir.display(), wait = opts.wait.name(), "multi-process run");
            let report = supervisor::run(s, &dir, opts, &interrupt, &mut outputs)?;
            let preview = report.preview;
            (report.rows, report.stepping_s, Some(report), preview)
        }
    };
    let preview = preview.iter().any(Option::is_some).then(|| {
        Corner::ALL
            .iter()
            .zip(preview)
            .filter_map(|(c, p)| Some((c.name(), p?)))
            .collect()
    });
    let steps = rows.saturating_sub(1);
    let Outputs {
        series,
        watcher,
        split,
        before,
        after,
        all,
        csv,
        inputs,
        commands,
        mut writer,
        write_error,
        ..
    } = outputs;
    if let Some(e) = write_error {
        return Err(e);
    }
    if let Some(w) = inputs {
        w.finish()?;
    }
    if let Some(w) = csv {
        w.finish()?;
    }
    let recording = match writer.take() {
        Some(mut w) => {
            w.log(0, &Event::run_end(rows, s.steps()), s.dt_s)?;
            let r = w.finish()?;
            Some(supervisor::RecordingReport {
                file: sinks.file.as_ref().map(|f| f.display().to_string()),
                complete: r.frames == rows,
                closed: true,
                logger_died: false,
                frames: r.frames,
                dropped: 0,
                finish_s: r.finish_s,
                bytes: r.bytes,
            })
        }
        None => bus.as_mut().and_then(|b| b.recording.take()),
    };
    let interrupted = match &bus {
        Some(b) => b.interrupted,
        None => rows < s.steps() + 1,
    };
    let summary = Summary {
        scenario: s.name.clone(),
        scenario_file: plan.scenario_file.display().to_string(),
        seed: s.seed,
        controller: label.clone(),
        emsus_version: env!("CARGO_PKG_VERSION"),
        mode: if in_process {
            "in-process"
        } else {
            "multi-process"
        },
        steps,
        dt_s: s.dt_s,
        duration_s: s.duration_s,
        wall_s,
        steps_per_s: steps as f64 / wall_s.max(1e-9),
        interrupted,
        faults_not_applied: not_applied,
        faults: watcher.records().to_vec(),
        metrics_before_fault: split.map(|_| before.finish()),
        metrics_after_fault: split.map(|_| after.finish()),
        metrics: all.finish(),
        commands: Corner::ALL
            .iter()
            .zip(commands)
            .map(|(c, n)| (c.name(), n))
            .collect(),
        preview,
        bus,
        recording,
    };
    output::write_json(&dir.join("summary.json"), &summary)?;
    let spectra = crate::psd::write(
        &dir,
        &series.spectra(),
        None,
        &emsus_plant::natural_modes(&s.vehicle),
        &format!("{} ({label})", s.name),
    )?;
    println!(
        "{} ({}, seed {}, {} steps of {} s, {}, {:.0} steps/s{})",
        s.name,
        label,
        s.seed,
        summary.steps,
        s.dt_s,
        summary.mode,
        summary.steps_per_s,
        if interrupted { ", interrupted" } else { "" }
    );
    if let Some(rt) = summary.bus.as_ref().and_then(|b| b.realtime.as_ref()) {
        println!(
            "real time: {} missed deadlines, step latency p99 {:.1} us, max {:.1} us",
            rt.deadline_misses,
            rt.latency_p99_s * 1e6,
            rt.latency_max_s * 1e6
        );
    }
    print!("{}", output::metrics_table(&summary.metrics));
    println!("{spectra}");
    println!("wrote {}", dir.display());
    tracing::info!(
        steps = summary.steps,
        wall_s = summary.wall_s,
        interrupted,
        "done"
    );
    if let Some(failure) = summary.bus.as_ref().and_then(|b| b.failure.clone()) {
        return Err(anyhow::anyhow!(
            "{failure}\nthe run stopped after step {}: its outputs hold every step up to there",
            summary.steps
        ));
    }
    if interrupted {
        return Err(Interrupted.into());
    }
    Ok(())
}

/// Where the rows of a run go: the metrics (before and after the first fault too), the fault
/// watcher, the CSV and, in process, the recording.
struct Outputs {
    dt_s: f64,
    /// The signals' spectra, estimated as the rows come.
    series: crate::psd::Series,
    watcher: Watcher,
    /// The first step of the first fault, scheduled or injected by hand.
    split: Option<u64>,
    /// A bus run: `emsus fault` may inject a fault into it.
    manual_faults_possible: bool,
    before: MetricsAccumulator,
    after: MetricsAccumulator,
    all: MetricsAccumulator,
    csv: Option<CsvWriter>,
    /// What the controllers were given, for `emsus replay`.
    inputs: Option<crate::replay::Writer>,
    /// Per corner, the steps whose command was invalid and missing (zero current there).
    commands: [CommandCounts; 4],
    writer: Option<emsus_logger::Writer>,
    /// The first write that failed; nothing more is written after it.
    write_error: Option<anyhow::Error>,
}

impl supervisor::Collector for Outputs {
    fn row(&mut self, row: &StepRow) {
        self.all.add(row);
        self.series.add(row);
        // Over the bus the rows before any fault go to `before` too: a fault injected by hand
        // may come later (in process none can, and the work is saved).
        match self.split {
            Some(at) if row.k >= at => self.after.add(row),
            Some(_) => self.before.add(row),
            None if self.manual_faults_possible => self.before.add(row),
            None => {}
        }
        for e in self.watcher.step(row.k, &health::of_sample(row.output)) {
            tracing::info!(step = row.k, "{}", e.text);
            if e.kind.is_fault() {
                eprintln!("{}", e.text);
            }
            if let Some(w) = self.writer.as_mut()
                && self.write_error.is_none()
                && let Err(err) = w.log(0, &e, self.dt_s)
            {
                self.write_error = Some(anyhow::Error::from(err));
            }
        }
        if let Some(w) = self.csv.as_mut()
            && self.write_error.is_none()
            && let Err(e) = w.write(row)
        {
            self.write_error = Some(e.context("timeseries.csv"));
        }
        if let Some(w) = self.inputs.as_mut()
            && self.write_error.is_none()
            && let Err(e) = w.write(row)
        {
            self.write_error = Some(e);
        }
        for (n, c) in self.commands.iter_mut().zip(&row.output.corners) {
            n.invalid += u64::from(c.health == Health::CommandInvalid.code());
            n.missing += u64::from(c.health == Health::CommandMissing.code());
        }
        if let Some(w) = self.writer.as_mut()
            && self.write_error.is_none()
            && let Err(e) = w.frame(0, emsus_logger::Frame::of(row), false)
        {
            self.write_error = Some(anyhow::Error::from(e));
        }
    }

    fn manual_fault(&mut self, fault: &Fault) {
        self.watcher.add_manual(fault);
        // Every row so far came before it.
        self.split = Some(
            self.split
                .map_or(fault.start_step, |s| s.min(fault.start_step)),
        );
    }
}

/// The longest `stop` fault of a schedule, in wall time.
fn longest_stop(schedule: &[Fault], dt_s: f64) -> Duration {
    schedule
        .iter()
        .filter(|f| f.kind == Kind::Stop)
        .map(|f| supervisor::stop_duration(f, dt_s))
        .max()
        .unwrap_or_default()
}

/// Whether this version applies a fault's kind (in process there are no processes to kill).
fn applied(f: &Fault, in_process: bool) -> bool {
    match (f.target, f.kind) {
        (Target::Actuator(_) | Target::Controller(_), _) => true,
        (Target::Process(_), Kind::Kill | Kind::Stop) => !in_process,
        (Target::Stream(_), Kind::Delay(_)) => !in_process,
        // Applied by the receiver, the same way in both runners.
        (Target::Stream(_), Kind::Drop(_)) => true,
        _ => false,
    }
}
