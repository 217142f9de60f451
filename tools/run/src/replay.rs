//! What a run's controllers were given, recorded for replay (`controller_inputs.bin` in the run
//! directory), which `emsus replay` feeds back to a controller.
//!
//! The file: the magic `emsus-ci`, a version (u32), the record size (u32), the fingerprint of the
//! run's `scenario.toml` (u64) and the number of records (u64; all ones until the run finished),
//! then one record per collected step, little-endian: the step (u64), per corner FL FR RL RR the
//! four measured quantities a controller sees (body acceleration, body velocity, deflection,
//! deflection rate; f64), then per corner the command the actuator acted on (f64; NaN where none
//! came). 168 bytes a step, 10 MB a simulated minute at 1 kHz.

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
pub const VERSION: u32 = 2;

/// The header's bytes: the magic, the version, the record size, the fingerprint, the count.
pub const HEADER: usize = 32;
/// Where the fingerprint and the count are in the header.
const FINGERPRINT_AT: u64 = 16;
/// The count of a file whose run has not finished.
const UNFINISHED: u64 = u64::MAX;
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

/// What each corner's controller measures of `state` (FL FR RL RR): body acceleration, body
/// velocity, deflection, deflection rate, as a record and every controller outside Rust get them.
pub fn measured(state: &PlantState) -> [[f64; 4]; 4] {
    state.corners.map(|c| {
        [
            c.body_acc_m_per_s2,
            c.body_m_per_s,
            c.deflection_m,
            c.deflection_m_per_s,
        ]
    })
}

impl Record {
    /// The record of a collected row.
    pub fn of(row: &StepRow) -> Self {
        Self {
            step: row.k,
            measured: measured(row.state),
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
    dir: std::path::PathBuf,
    records: u64,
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
        head.extend_from_slice(&0u64.to_le_bytes());
        head.extend_from_slice(&UNFINISHED.to_le_bytes());
        out.write(&head)?;
        Ok(Self {
            out,
            dir: dir.to_path_buf(),
            records: 0,
        })
    }

    /// Appends the record of a row.
    pub fn write(&mut self, row: &StepRow) -> anyhow::Result<()> {
        self.records += 1;
        self.out.write(&Record::of(row).bytes())
    }

    /// Writes the fingerprint of the run's `scenario.toml` (written by now) and the count into
    /// the header, flushes the file and gives it its name.
    pub fn finish(self) -> anyhow::Result<()> {
        let fingerprint = run_fingerprint(&self.dir)?;
        let mut tail = [0u8; 16];
        tail[..8].copy_from_slice(&fingerprint.to_le_bytes());
        tail[8..].copy_from_slice(&self.records.to_le_bytes());
        self.out.finish_with(FINGERPRINT_AT, &tail)
    }

    /// Leaves the file unfinished, ending on a whole record (another output failed).
    pub fn abandon(self) {
        self.out.abandon();
    }
}

/// The fingerprint of a run directory's `scenario.toml`, as the header of its inputs file holds it.
pub fn run_fingerprint(dir: &Path) -> anyhow::Result<u64> {
    let loaded = crate::input::load(&dir.join("scenario.toml"), &[], None)?;
    Ok(loaded.scenario.fingerprint(None))
}

/// Reads every record of a run directory's file, checking that it is whole (it holds as many
/// records as it says) and belongs to the run's `scenario.toml` (its fingerprint).
pub fn read(dir: &Path) -> anyhow::Result<Vec<Record>> {
    let path = dir.join(FILE);
    let bad = |m: String| InputError(format!("error: {}: {m}", path.display()));
    // Looked at before it is opened: opening a FIFO to read waits for a writer.
    let file = std::fs::metadata(&path)
        .and_then(|m| match m.is_file() {
            true => File::open(&path),
            false => Err(std::io::Error::other("not a regular file")),
        })
        .map_err(|e| {
            bad(format!(
                "{e}; a run directory of this emsus holds it (runs made before replay existed \
                 do not)"
            ))
        })?;
    let mut r = BufReader::new(file);
    let mut head = [0u8; HEADER];
    r.read_exact(&mut head)
        .map_err(|e| bad(format!("not a whole controller-inputs file: {e}")))?;
    if &head[..8] != MAGIC {
        return Err(bad("not a controller-inputs file (wrong magic)".into()).into());
    }
    let u32_at = |i: usize| u32::from_le_bytes([head[i], head[i + 1], head[i + 2], head[i + 3]]);
    let u64_at = |i: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&head[i..i + 8]);
        u64::from_le_bytes(b)
    };
    let (version, size) = (u32_at(8), u32_at(12) as usize);
    if version != VERSION || size != RECORD {
        return Err(bad(format!(
            "version {version} with {size}-byte records; this emsus reads version {VERSION}, \
             {RECORD} bytes (run the scenario again with this emsus)"
        ))
        .into());
    }
    let (fingerprint, count) = (u64_at(16), u64_at(24));
    if count == UNFINISHED {
        return Err(bad("its run did not finish writing it".into()).into());
    }
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let whole = (bytes.len() / RECORD) as u64;
    if whole != count || bytes.len() % RECORD != 0 {
        return Err(bad(format!(
            "it says it holds {count} steps but holds {whole}{}: it was cut or added to",
            if bytes.len() % RECORD == 0 {
                String::new()
            } else {
                format!(" and {} bytes", bytes.len() % RECORD)
            }
        ))
        .into());
    }
    if count == 0 {
        return Err(bad("it holds no step: there is nothing to replay".into()).into());
    }
    let run = run_fingerprint(dir)?;
    if run != fingerprint {
        return Err(bad(format!(
            "it belongs to another scenario than {} (fingerprint {fingerprint:016x}, the \
             scenario's is {run:016x}): the scenario was changed after the run, or the file \
             comes from another run",
            dir.join("scenario.toml").display()
        ))
        .into());
    }
    Ok(bytes.chunks_exact(RECORD).map(Record::from_bytes).collect())
}
