//! One run launched from a [`RunPlan`] (every input checked, every default chosen, nothing written
//! yet: the command line resolves its arguments into one): in process or over the bus, with the
//! run directory, its files and the printed table.

use std::path::PathBuf;
use std::time::Instant;

use emsus_road::Road;
use emsus_types::columns::StepRow;
use emsus_types::events::Event;
use emsus_types::faults::{Fault, Watcher};
use emsus_types::scenario::ControllerKind;
use emsus_types::{Corner, Health, LoadedScenario, Role, health};

use crate as supervisor;
use crate::Collector as _;
use crate::{CommandCounts, Summary};
use emsus_run::Interrupted;
use emsus_run::input::InputError;
use emsus_run::logging::init_logging;
use emsus_run::metrics::MetricsAccumulator;
use emsus_run::output::{self, CsvWriter};
use emsus_run::runner::Simulation;
use emsus_run::simulate::{RECORDING, run_info_as};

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

/// Runs a plan: writes the run directory, prints the table.
pub fn execute(mut plan: RunPlan) -> anyhow::Result<()> {
    let s = &plan.loaded.scenario;
    let label = plan.label.clone();
    let reads = emsus_run::input::files_read(&plan.loaded);
    let dir = output::run_dir(plan.out.as_deref(), plan.force, &s.name, "", &reads)?;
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
            let info = run_info_as(s, plan.controller, &label, "in-process");
            Some(emsus_run::simulate::start_recording(&sinks, &info, s.dt_s)?)
        }
        false => None,
    };
    let mut outputs = Outputs {
        dt_s: s.dt_s,
        series: emsus_run::psd::Series::new(s.dt_s, s.steps() as usize + 1),
        watcher: Watcher::new(&plan.schedule),
        // Metrics before the first fault and from it on, to see what it did.
        split: plan.schedule.iter().map(|f| f.start_step).min(),
        manual_faults_possible: !in_process,
        before: MetricsAccumulator::new(s.dt_s),
        after: MetricsAccumulator::new(s.dt_s),
        all: MetricsAccumulator::new(s.dt_s),
        csv,
        inputs: Some(emsus_run::replay::Writer::create(&dir)?),
        commands: Default::default(),
        writer,
        write_error: None,
        diverged: None,
    };
    let interrupt = supervisor::interrupt_flag()?;
    let (rows, wall_s, mut bus, preview, failed, look_ahead) = match &plan.runner {
        Runner::InProcess(road) => {
            tracing::info!(dir = %dir.display(), "in-process run");
            // As a bus run has it: the resolved scenario, for `emsus replay` of this run.
            supervisor::write_resolved_scenario(s, &dir.join("scenario.toml"))?;
            emsus_controller::fmu::unpack_into(&dir.join("fmu"));
            // The scenario's Python controllers, if any: a process of theirs, stepped by pipe.
            let mut python = crate::python::InProcess::start(&plan.loaded, plan.controller)?;
            let start = Instant::now();
            let corners = python
                .as_ref()
                .map_or([false; 4], emsus_run::simulate::External::corners);
            let sim = Simulation::with_external(s, road, plan.controller, corners)
                .map_err(|e| InputError(format!("error: {e}")))?;
            let commands = |k, state: &_, out: &mut _| match python.as_mut() {
                Some(p) => emsus_run::simulate::External::commands(p, k, state, out),
                None => Ok(()),
            };
            // What the sensor hands the controllers, drawn in the recording.
            let looks = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
            let sensed = looks.clone();
            let sim = sim.on_look_ahead(move |l| sensed.borrow_mut().push(*l));
            let report = sim.run_with(&interrupt, commands, |row| {
                outputs.row(row);
                for l in looks.borrow_mut().drain(..) {
                    outputs.sensed(&l);
                }
            })?;
            let (rows, preview, failed) = (report.rows, report.preview, report.failed);
            let look_ahead = report.look_ahead;
            // A controller that failed, as a lost role over the bus: its corner passive from there.
            let failed: Vec<String> = Corner::ALL
                .iter()
                .zip(failed)
                .filter_map(|(c, f)| f.map(|(k, why)| format!("controller:{c} at step {k}: {why}")))
                .collect();
            // The rows from the one that diverged on are not outputs.
            let rows = outputs
                .diverged
                .as_ref()
                .map_or(rows, |(k, _)| rows.min(*k));
            let wall_s = start.elapsed().as_secs_f64();
            (rows, wall_s, None, preview, failed, look_ahead)
        }
        Runner::Bus(opts) => {
            tracing::info!(dir = %dir.display(), wait = opts.wait.name(), "multi-process run");
            let report = supervisor::run(s, &dir, opts, &interrupt, &mut outputs)?;
            let preview = report.preview;
            (
                report.rows,
                report.stepping_s,
                Some(report),
                preview,
                Vec::new(),
                supervisor::look::read(&dir),
            )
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
        diverged,
        ..
    } = outputs;
    let diverged = diverged.map(|(_, why)| why);
    if let Some(e) = write_error {
        if let Some(w) = inputs {
            w.abandon();
        }
        if let Some(w) = csv {
            w.abandon();
        }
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
        None => rows < s.steps() + 1 && diverged.is_none(),
    };
    let mut faults = watcher.records().to_vec();
    supervisor::look::note(&mut faults, &look_ahead, s.dt_s);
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
        diverged: diverged.clone(),
        faults_not_applied: not_applied,
        faults,
        metrics_before_fault: split.map(|_| before.finish()),
        metrics_after_fault: split.map(|_| after.finish()),
        metrics: all.finish(),
        commands: Corner::ALL
            .iter()
            .zip(commands)
            .map(|(c, n)| (c.name(), n))
            .collect(),
        preview,
        look_ahead: supervisor::look::by_corner(&look_ahead),
        bus,
        recording,
    };
    output::write_json(&dir.join("summary.json"), &summary)?;
    let spectra = emsus_run::psd::write(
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
    print!(
        "{}",
        output::faults_table(
            &summary.faults,
            s.dt_s,
            summary.metrics_before_fault.as_ref(),
            summary.metrics_after_fault.as_ref()
        )
    );
    let mut unplanned = lost_without_fault(&summary);
    unplanned.extend(failed);
    if !unplanned.is_empty() {
        println!("lost without a fault of the run (its corner passive from there):");
        for l in &unplanned {
            println!("  {l}");
        }
    }
    println!("{spectra}");
    println!("wrote {}", dir.display());
    tracing::info!(
        steps = summary.steps,
        wall_s = summary.wall_s,
        interrupted,
        "done"
    );
    if let (None, Some(d)) = (&summary.bus, &diverged) {
        return Err(anyhow::anyhow!(
            "{d}\nthe run stopped there: its outputs hold every step before it"
        ));
    }
    if let Some(failure) = summary.bus.as_ref().and_then(|b| b.failure.clone()) {
        return Err(anyhow::anyhow!(
            "{failure}\nthe run stopped after step {}: its outputs hold every step up to there",
            summary.steps
        ));
    }
    if interrupted {
        return Err(Interrupted.into());
    }
    if !unplanned.is_empty() {
        return Err(anyhow::anyhow!(
            "the run lost {} without a fault of its own: {}\nthe run failed; its outputs hold \
             every step",
            if unplanned.len() == 1 {
                "a role"
            } else {
                "roles"
            },
            unplanned.join("; ")
        ));
    }
    Ok(())
}

/// The roles of the car (controllers, the actuator) the run lost that no fault of it, scheduled or
/// by hand, ended: each with the step it was seen gone at and how it ended. A lost logger costs
/// the recording only, and is a warning.
fn lost_without_fault(s: &Summary) -> Vec<String> {
    let Some(bus) = &s.bus else {
        return Vec::new();
    };
    let by_fault = |role: &str| {
        s.faults
            .iter()
            .any(|f| f.target == format!("process:{role}") && matches!(f.kind, "kill" | "stop"))
    };
    bus.lost_roles
        .iter()
        .filter(|(role, _)| **role != Role::Logger.to_string() && !by_fault(role))
        .map(|(role, step)| {
            let how = bus.lost_role_ends.get(role).map_or("", String::as_str);
            format!("{role} at step {step}: {how}")
        })
        .collect()
}

/// Where the rows of a run go: the metrics (before and after the first fault too), the fault
/// watcher, the CSV and, in process, the recording.
struct Outputs {
    dt_s: f64,
    /// The signals' spectra, estimated as the rows come.
    series: emsus_run::psd::Series,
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
    inputs: Option<emsus_run::replay::Writer>,
    /// Per corner, the steps whose command was invalid and missing (zero current there).
    commands: [CommandCounts; 4],
    writer: Option<emsus_logger::Writer>,
    /// The first write that failed; nothing more is written after it.
    write_error: Option<anyhow::Error>,
    /// The step of the first row with a quantity that was not a finite number, and what it was:
    /// the outputs end before it.
    diverged: Option<(u64, String)>,
}

impl Outputs {
    /// Draws a look-ahead sample in the recording.
    fn sensed(&mut self, sample: &emsus_types::samples::LookAhead) {
        if let Some(w) = self.writer.as_mut()
            && self.write_error.is_none()
            && let Err(err) = w.sensed(0, sample)
        {
            self.write_error = Some(anyhow::Error::from(err));
        }
    }
}

impl supervisor::Collector for Outputs {
    fn row(&mut self, row: &StepRow) {
        // In process (the bus refuses a state that is not finite, and its plant says why): the
        // outputs hold every finite step.
        if self.diverged.is_some() {
            return;
        }
        if let Some(why) = emsus_types::columns::divergence(row) {
            self.diverged = Some((row.k, why));
            return;
        }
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
