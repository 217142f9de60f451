//! Writing a recording: frames are gathered into columns and sent a few thousand rows at a time
//! (`send_columns`), with a default blueprint, recording properties and a text log of events.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rerun::{RecordingStream, RecordingStreamBuilder, TimeColumn};

use crate::scene::{CAR, CarView, Scene};
use crate::series::{EVENTS, Entity, Frame, PASSIVE, SERIES, entities};

pub use crate::blueprint::{KEY, Layout, blueprint, key};

/// Entity path of a comparison's frequency picture (its `psd.png`).
pub const SPECTRA: &str = "spectra";

/// Rows per `send_columns` call.
pub const BATCH_ROWS: usize = 2048;

/// Poses of the car in 3D per `send_columns` call.
pub const DRAWN_BATCH: usize = 64;

/// What can go wrong while recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The Rerun SDK failed.
    #[error("recording {path}: {source}")]
    Rerun {
        /// The recording file (or `viewer`).
        path: String,
        /// The SDK's error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// Where a recording goes.
#[derive(Debug, Clone, Default)]
pub struct Sinks {
    /// The `.rrd` file, if any.
    pub file: Option<PathBuf>,
    /// Also stream to a Rerun viewer: connect to a running one or spawn `rerun` from PATH.
    pub viewer: bool,
}

/// Properties written into the recording.
#[derive(Debug, Clone)]
pub struct RunInfo {
    /// Recording name shown in the viewer.
    pub name: String,
    /// Scenario name.
    pub scenario: String,
    /// Seed of the road.
    pub seed: u64,
    /// Run id (hex).
    pub run_id: String,
    /// Time step (s).
    pub dt_s: f64,
    /// The car in 3D, if the recording shows it.
    pub car: Option<CarView>,
}

pub use emsus_types::events::Level;

/// The columns of one run not yet sent.
struct Pending {
    prefix: String,
    steps: Vec<i64>,
    times: Vec<f64>,
    values: Vec<Vec<f64>>,
    rows: u64,
    /// The car in 3D.
    scene: Option<Scene>,
    /// Its poses not yet sent.
    drawn: Vec<(crate::scene::Pose, crate::scene::Shapes)>,
}

impl Pending {
    fn new(prefix: &str, scene: Option<Scene>) -> Self {
        Self {
            scene,
            drawn: Vec::new(),
            prefix: prefix.to_string(),
            steps: Vec::with_capacity(BATCH_ROWS),
            times: Vec::with_capacity(BATCH_ROWS),
            values: (0..SERIES)
                .map(|_| Vec::with_capacity(BATCH_ROWS))
                .collect(),
            rows: 0,
        }
    }

    fn path(&self, rest: &str) -> String {
        if self.prefix.is_empty() {
            rest.to_string()
        } else {
            format!("{}/{rest}", self.prefix)
        }
    }
}

/// What a finished recording reports.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RecordingReport {
    /// Frames written, all runs together.
    pub frames: u64,
    /// From the call to [`Recorder::finish`] to a complete file (s).
    pub finish_s: f64,
    /// Size of the file (bytes), 0 without one.
    pub bytes: u64,
}

/// A recording of one run, or of several side by side (`passive/...`, `active/...`).
pub struct Recorder {
    rec: RecordingStream,
    runs: Vec<Pending>,
    entities: Vec<Entity>,
    file: Option<PathBuf>,
}

fn rerun_err(
    path: &Option<PathBuf>,
) -> impl Fn(Box<dyn std::error::Error + Send + Sync>) -> RecordError + '_ {
    move |source| RecordError::Rerun {
        path: path
            .as_ref()
            .map_or_else(|| "viewer".to_string(), |p| p.display().to_string()),
        source,
    }
}

impl Recorder {
    /// Opens the sinks and writes the properties, the blueprint and the series' names for the
    /// runs under `prefixes` (`[""]` for a single run at the root).
    pub fn create(sinks: &Sinks, info: &RunInfo, prefixes: &[&str]) -> Result<Self, RecordError> {
        let err = rerun_err(&sinks.file);
        let mut targets: Vec<Box<dyn rerun::sink::LogSink>> = Vec::new();
        if let Some(path) = &sinks.file {
            let sink = rerun::sink::FileSink::new(path).map_err(|e| err(Box::new(e)))?;
            targets.push(Box::new(sink));
        }
        if sinks.viewer {
            match viewer_sink() {
                Ok(sink) => targets.push(sink),
                Err(e) => tracing::warn!("no Rerun viewer: {e}; recording to the file only"),
            }
        }
        let rec = RecordingStreamBuilder::new("emsus")
            .recording_name(info.name.clone())
            .set_sinks(targets)
            .map_err(|e| err(Box::new(e)))?;
        blueprint(prefixes, info.car.as_ref())
            .send(&rec)
            .map_err(&err)?;
        let text = key(prefixes.len() > 1, info.car.as_ref());
        rec.log_static(KEY, &rerun::TextDocument::from_markdown(text))
            .map_err(|e| err(Box::new(e)))?;
        let props = rerun::AnyValues::default()
            .with_component::<rerun::components::Text>("scenario", [info.scenario.as_str()])
            .with_component::<rerun::components::Text>("seed", [info.seed.to_string()])
            .with_component::<rerun::components::Text>("run_id", [info.run_id.as_str()])
            .with_component::<rerun::components::Text>("dt_s", [info.dt_s.to_string()])
            .with_component::<rerun::components::Text>(
                "emsus_version",
                [env!("CARGO_PKG_VERSION")],
            );
        rec.send_property("emsus", &props)
            .map_err(|e| err(Box::new(e)))?;
        let entities = entities();
        let runs: Vec<Pending> = prefixes
            .iter()
            .enumerate()
            .map(|(i, p)| Pending::new(p, info.car.map(|car| Scene::new(car, i))))
            .collect();
        if let Some(car) = &info.car {
            rec.log_static("/", &rerun::ViewCoordinates::FLU())
                .map_err(|e| err(Box::new(e)))?;
            for run in &runs {
                let label = if run.prefix.is_empty() {
                    "car"
                } else {
                    &run.prefix
                };
                let passive = run.prefix == PASSIVE;
                crate::scene::log_static(&rec, &run.path(CAR), label, passive, car)
                    .map_err(|e| err(Box::new(e)))?;
            }
        }
        for run in &runs {
            for e in &entities {
                let names = e.series.iter().map(|s| {
                    if run.prefix.is_empty() {
                        s.name.clone()
                    } else {
                        format!("{} {}", run.prefix, s.name)
                    }
                });
                let colours = e.series.iter().map(|s| {
                    let [r, g, b] = crate::series::colour(&run.prefix, s);
                    rerun::components::Color::from_rgb(r, g, b)
                });
                rec.log_static(
                    run.path(&e.path),
                    &rerun::SeriesLines::new()
                        .with_names(names)
                        .with_colors(colours),
                )
                .map_err(|e| err(Box::new(e)))?;
            }
        }
        Ok(Self {
            rec,
            runs,
            entities,
            file: sinks.file.clone(),
        })
    }

    /// Adds the frame of one step of run `run` (an index into the prefixes).
    pub fn push(&mut self, run: usize, frame: &Frame) -> Result<(), RecordError> {
        let p = &mut self.runs[run];
        p.steps.push(frame.step as i64);
        p.times.push(frame.t_s);
        for (column, v) in p.values.iter_mut().zip(frame.values) {
            column.push(v);
        }
        p.rows += 1;
        if let Some(scene) = &mut p.scene {
            let poses = scene.push(frame);
            self.draw(run, poses)?;
        }
        if self.runs[run].steps.len() >= BATCH_ROWS {
            self.send(run)?;
        }
        Ok(())
    }

    /// Keeps the car's poses of run `run` for the next batch; sends them when there are enough.
    fn draw(
        &mut self,
        run: usize,
        poses: Vec<(crate::scene::Pose, crate::scene::Shapes)>,
    ) -> Result<(), RecordError> {
        let p = &mut self.runs[run];
        p.drawn.extend(poses);
        if p.drawn.len() >= DRAWN_BATCH {
            self.send_drawn(run)?;
        }
        Ok(())
    }

    fn send_drawn(&mut self, run: usize) -> Result<(), RecordError> {
        let p = &mut self.runs[run];
        crate::scene::send(&self.rec, &p.path(CAR), &p.drawn)
            .map_err(|e| rerun_err(&self.file)(e))?;
        p.drawn.clear();
        Ok(())
    }

    /// Logs an event at step `step` of run `run`.
    pub fn event(
        &mut self,
        run: usize,
        step: u64,
        t_s: f64,
        level: Level,
        text: &str,
    ) -> Result<(), RecordError> {
        let path = self.runs[run].path(EVENTS);
        self.rec.set_time_sequence("step", step as i64);
        self.rec
            .set_time("sim_time", std::time::Duration::from_secs_f64(t_s.max(0.0)));
        let level = match level {
            Level::Info => rerun::TextLogLevel::INFO,
            Level::Warn => rerun::TextLogLevel::WARN,
        };
        self.rec
            .log(path, &rerun::TextLog::new(text).with_level(level))
            .map_err(|e| rerun_err(&self.file)(Box::new(e)))
    }

    /// Draws the points of a look-ahead frame of run `run` in its 3D view (`car/sensed`), where
    /// the car is at the step it arrived; nothing without a frame or a 3D view.
    pub fn sensed(
        &mut self,
        run: usize,
        sample: &emsus_types::samples::LookAhead,
    ) -> Result<(), RecordError> {
        let Some(view) = self.runs[run].scene.as_ref().map(|s| *s.view()) else {
            return Ok(());
        };
        if !sample.has_frame() {
            return Ok(());
        }
        let moved_m =
            (sample.step as i64 - sample.frame_step) as f64 * view.speed_m_per_s * view.dt_s;
        let points = view.sensed_points(run, sample, moved_m);
        let path = self.runs[run].path(&format!("{CAR}/sensed"));
        self.rec.set_time_sequence("step", sample.step as i64);
        self.rec.set_time(
            "sim_time",
            std::time::Duration::from_secs_f64(sample.step as f64 * view.dt_s),
        );
        let [r, g, b] = crate::scene::SENSED;
        self.rec
            .log(
                path.as_str(),
                &rerun::Points3D::new(points)
                    .with_radii([0.02])
                    .with_colors([rerun::Color::from_rgb(r, g, b)]),
            )
            .map_err(|e| rerun_err(&self.file)(Box::new(e)))
    }

    /// Logs a PNG image once (static) at `path`, e.g. [`SPECTRA`].
    pub fn image(&mut self, path: &str, png: Vec<u8>) -> Result<(), RecordError> {
        self.rec
            .log_static(path, &rerun::EncodedImage::from_file_contents(png))
            .map_err(|e| rerun_err(&self.file)(Box::new(e)))
    }

    fn send(&mut self, run: usize) -> Result<(), RecordError> {
        let p = &mut self.runs[run];
        if p.steps.is_empty() {
            return Ok(());
        }
        let indexes = [
            TimeColumn::new_sequence("step", p.steps.drain(..)),
            TimeColumn::new_duration_secs("sim_time", p.times.drain(..)),
        ];
        let rows = indexes[0].num_rows();
        let mut first = 0;
        for e in &self.entities {
            // Row-major: the entity's scalars of one row, then of the next.
            let n = e.series.len();
            let columns = &p.values[first..first + n];
            let flat = (0..rows).flat_map(|r| columns.iter().map(move |c| c[r]));
            let batch = rerun::Scalars::update_fields()
                .with_scalars(flat)
                .columns(std::iter::repeat_n(n, rows))
                .map_err(|e| rerun_err(&self.file)(Box::new(e)))?;
            self.rec
                .send_columns(p.path(&e.path), indexes.clone(), batch)
                .map_err(|e| rerun_err(&self.file)(Box::new(e)))?;
            first += n;
        }
        for column in &mut p.values {
            column.clear();
        }
        Ok(())
    }

    /// Frames added so far, all runs together.
    pub fn frames(&self) -> u64 {
        self.runs.iter().map(|r| r.rows).sum()
    }

    /// Sends what is pending and closes the recording: the file is complete when this returns.
    pub fn finish(mut self) -> Result<RecordingReport, RecordError> {
        let start = Instant::now();
        for run in 0..self.runs.len() {
            self.send(run)?;
            if let Some(scene) = &mut self.runs[run].scene {
                let poses = scene.finish();
                self.draw(run, poses)?;
                self.send_drawn(run)?;
            }
        }
        let frames = self.frames();
        let err = rerun_err(&self.file);
        self.rec.flush_blocking().map_err(|e| err(Box::new(e)))?;
        let file = self.file.clone();
        drop(self.rec);
        Ok(RecordingReport {
            frames,
            finish_s: start.elapsed().as_secs_f64(),
            bytes: file
                .as_deref()
                .and_then(|p: &Path| std::fs::metadata(p).ok())
                .map_or(0, |m| m.len()),
        })
    }
}

/// A sink to a Rerun viewer: one already listening on the default port, else one spawned from
/// PATH (`rerun`, from `pip install rerun-sdk==0.36.3`).
fn viewer_sink() -> Result<Box<dyn rerun::sink::LogSink>, Box<dyn std::error::Error + Send + Sync>>
{
    let opts = rerun::SpawnOptions::default();
    rerun::spawn(&opts)?;
    let uri = format!("rerun+http://{}/proxy", opts.connect_addr()).parse()?;
    Ok(Box::new(rerun::sink::GrpcSink::new(uri)))
}
