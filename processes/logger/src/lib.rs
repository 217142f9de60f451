//! The Rerun logger: records every run to `recording.rrd` (Rerun 0.36), with a default layout,
//! and reads recordings back. It is the only crate of the workspace that depends on `rerun`, so
//! that no other part pays for that dependency tree. It knows nothing of the bus: the logger role
//! (`emsus_roles::logger`) feeds it from there, the in-process runner directly.
//!
//! - [`series`]: what is recorded, by entity path, unit and `timeseries.csv` column.
//! - [`recorder`]: the writer (columns sent in batches, blueprint, properties, events).
//! - [`writer`]: the bounded channel and thread in front of the recorder.
//! - [`scene`]: the car in 3D (body, wheels, road, actuator forces).
//! - [`read`]: decoding a recording, also one cut short.

pub mod blueprint;
pub mod read;
pub mod recorder;
pub mod scene;
pub mod series;
pub mod writer;

pub use read::{Recording, read};
pub use recorder::{Level, Recorder, RecordingReport, RunInfo, SPECTRA, Sinks};
pub use scene::CarView;
pub use series::{Frame, Series, series};
pub use writer::{Item, Writer};
