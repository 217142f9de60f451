//! What a run's controllers were given, recorded for replay (`controller_inputs.bin` in the run
//! directory), which `emsus replay` feeds back to a controller.
//!
//! The file: the magic `emsus-ci` and a version (u32) and the record size (u32), then one record
//! per collected step, little-endian: the step (u64), per corner FL FR RL RR the four measured
//! quantities a controller sees (body acceleration, body velocity, deflection, deflection rate;
//! f64), then per corner the command the actuator acted on (f64; NaN where none came). 168 bytes
//! a step, 10 MB a simulated minute at 1 kHz.

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

use anyhow::Context as _;
use emsus_types::columns::StepRow;
use emsus_types::samples::{PlantCorner, PlantState};

use crate::input::InputError;
use crate::whole::{Records, Stream};

/// The file's name in a run directory.
pub const FILE: &str = "controller_inputs.bin";
/// The file's first eight bytes.
pub const MAGIC: &[u8; 8] = b"emsus-ci";
/// The format's version.
pub const VERSION: u32 = 1;

/// The header's bytes: the magic, the version and the record size.
pub const HEADER: usize = 16;
/// Bytes of one record.
pub const RECORD: usize = 8 + 16 * 8 + 4 * 8;

/// One step as the controllers saw it and the actuator answered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record {
    /// The step.
    pub step: u64,
    /// Per corner: body acceleration, body velocity, deflection, deflection rate.
    pub measured: [[f64; 4]; 4],
    /// Per corner: the command the actuator acted on (NaN: none came).
    pub command_a: [f64; 4],
}

impl Record {
    /// The record of a collected row.
    pub fn of(row: &StepRow) -> Self {
        let measured = row.state.corners.map(|c| {
            [
                c.body_acc_m_per_s2,
                c.body_m_per_s,
                c.deflection_m,
                c.deflection_m_per_s,
            ]
        });
        Self {
            step: row.k,
            measured,
            command_a: row.output.corners.map(|c| c.command_a),
        }
    }

    fn bytes(&self) -> [u8; RECORD] {
        // Fixed-size chunks, not a chained iterator: a record a step, 20 values each.
        let put = |out: &mut [u8], values: &[f64]| {
            for (o, v) in out.chunks_exact_mut(8).zip(values) {
                o.copy_from_slice(&v.to_le_bytes());
            }
        };
        let mut b = [0u8; RECORD];
        let (step, values) = b.split_at_mut(8);
        step.copy_from_slice(&self.step.to_le_bytes());
        let measured = self.measured.as_flattened();
        let (m, commands) = values.split_at_mut(8 * measured.len());
        put(m, measured);
        put(commands, &self.command_a);
        b
    }

    fn from_bytes(b: &[u8]) -> Self {
        let f = |i: usize| {
            let mut x = [0u8; 8];
            x.copy_from_slice(&b[8 + 8 * i..16 + 8 * i]);
            f64::from_le_bytes(x)
        };
        let mut step = [0u8; 8];
        step.copy_from_slice(&b[..8]);
        Self {
            step: u64::from_le_bytes(step),
            measured: std::array::from_fn(|c| std::array::from_fn(|q| f(4 * c + q))),
            command_a: std::array::from_fn(|c| f(16 + c)),
        }
    }

    /// The plant state a controller task reads these measurements from.
    pub fn state(&self) -> PlantState {
        PlantState {
            step: self.step,
            corners: self.measured.map(|m| PlantCorner {
                body_acc_m_per_s2: m[0],
                body_m_per_s: m[1],
                deflection_m: m[2],
                deflection_m_per_s: m[3],
                ..PlantCorner::default()
            }),
            ..PlantState::default()
        }
    }
}

/// Writes the records of a run as its rows come (see [`crate::whole`]).
pub struct Writer {
    out: Stream,
}

impl Writer {
    /// Creates `dir/controller_inputs.bin`.
    pub fn create(dir: &Path) -> anyhow::Result<Self> {
        let records = Records::Fixed {
            header: HEADER as u64,
            size: RECORD as u64,
        };
        let mut out = Stream::create(&dir.join(FILE), records, 1 << 16)?;
        let mut head = Vec::with_capacity(HEADER);
        head.extend_from_slice(MAGIC);
        head.extend_from_slice(&VERSION.to_le_bytes());
        head.extend_from_slice(&(RECORD as u32).to_le_bytes());
        out.write(&head)?;
        Ok(Self { out })
    }

    /// Appends the record of a row.
    pub fn write(&mut self, row: &StepRow) -> anyhow::Result<()> {
        self.out.write(&Record::of(row).bytes())
    }

    /// Flushes the file and gives it its name.
    pub fn finish(self) -> anyhow::Result<()> {
        self.out.finish()
    }

    /// Leaves the file unfinished, ending on a whole record (another output failed).
    pub fn abandon(self) {
        self.out.abandon();
    }
}

/// Reads every record of a run directory's file.
pub fn read(dir: &Path) -> anyhow::Result<Vec<Record>> {
    let path = dir.join(FILE);
    let bad = |m: String| InputError(format!("error: {}: {m}", path.display()));
    let file = File::open(&path).map_err(|e| {
        bad(format!(
            "{e}; a run directory of this emsus holds it (runs made before replay existed do not)"
        ))
    })?;
    let mut r = BufReader::new(file);
    let mut head = [0u8; HEADER];
    r.read_exact(&mut head)
        .map_err(|e| bad(format!("not a controller-inputs file: {e}")))?;
    if &head[..8] != MAGIC {
        return Err(bad("not a controller-inputs file (wrong magic)".into()).into());
    }
    let version = u32::from_le_bytes([head[8], head[9], head[10], head[11]]);
    let size = u32::from_le_bytes([head[12], head[13], head[14], head[15]]) as usize;
    if version != VERSION || size != RECORD {
        return Err(bad(format!(
            "version {version} with {size}-byte records; this emsus reads version {VERSION}, {RECORD} bytes"
        ))
        .into());
    }
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes)
        .with_context(|| format!("cannot read {}", path.display()))?;
    Ok(bytes.chunks_exact(RECORD).map(Record::from_bytes).collect())
}
