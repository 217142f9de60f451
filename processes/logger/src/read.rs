//! Reading a recording back: every scalar series and text event of the recording store, by
//! entity path, on the `step` timeline. A file cut short (a killed logger) reads up to its last
//! whole message.

use std::collections::BTreeMap;
use std::path::Path;

use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};

/// The positions (or vectors) of one row of a 3D shape entity.
pub type Positions = Vec<[f32; 3]>;

/// What a recording holds.
#[derive(Debug, Default, Clone)]
pub struct Recording {
    /// Scalars: entity path (without the leading `/`) to (step, the row's scalars), by step.
    pub scalars: BTreeMap<String, Vec<(i64, Vec<f64>)>>,
    /// Text events: entity path to (step, text), sorted by step.
    pub events: BTreeMap<String, Vec<(i64, String)>>,
    /// The same events with their level (`INFO`, `WARN`): entity path to (step, text, level).
    pub event_levels: BTreeMap<String, Vec<(i64, String, String)>>,
    /// Recording properties (`/__properties/emsus`): name to text.
    pub properties: BTreeMap<String, String>,
    /// The file ended inside a message (it was not closed).
    pub truncated: bool,
    /// The file ends with Rerun's stream footer: its writer closed it (a killed writer leaves
    /// whole messages without one).
    pub closed: bool,
    /// A blueprint is stored in the file.
    pub has_blueprint: bool,
    /// The entity paths of the blueprint store (`view/<id>`, `view/<id>/PlotLegend`, ...).
    pub blueprint_entities: std::collections::BTreeSet<String>,
    /// Entity paths that hold an encoded image (a comparison's `spectra`).
    pub images: std::collections::BTreeSet<String>,
    /// 3D shapes' positions on the `step` timeline: entity path to (step, the boxes' or
    /// cylinders' centres, or the arrows' vectors), by step.
    pub shapes: BTreeMap<String, Vec<(i64, Positions)>>,
    /// 3D shapes' colours (0xRRGGBBAA): entity path to (step, one per instance), by step.
    pub colours: BTreeMap<String, Vec<(i64, Vec<u32>)>>,
}

/// Why a recording cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file cannot be opened.
    #[error("cannot open {path}: {source}")]
    Open {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// Not a recording, or a chunk that does not decode.
    #[error("{path}: {what}")]
    Decode {
        /// The file.
        path: String,
        /// What failed.
        what: String,
    },
}

impl Recording {
    /// Frames (steps) the recording holds: the rows of its longest scalar series.
    pub fn frames(&self) -> u64 {
        self.scalars.values().map(Vec::len).max().unwrap_or(0) as u64
    }

    /// One series as (step, value) under the run prefix `prefix` (`""` for a single run);
    /// `None` when its entity is not there.
    pub fn series(&self, prefix: &str, s: &crate::Series) -> Option<Vec<(i64, f64)>> {
        let path = if prefix.is_empty() {
            s.entity.clone()
        } else {
            format!("{prefix}/{}", s.entity)
        };
        self.scalars.get(&path).map(|rows| {
            rows.iter()
                .map(|(k, v)| (*k, v.get(s.index).copied().unwrap_or(f64::NAN)))
                .collect()
        })
    }
}

/// Reads the recording store of `path`.
pub fn read(path: &Path) -> Result<Recording, ReadError> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| ReadError::Open {
        path: name.clone(),
        source,
    })?;
    let mut out = Recording::default();
    for (messages, msg) in DecoderApp::decode_lazy(std::io::BufReader::new(file)).enumerate() {
        let msg = match msg {
            Ok(m) => m,
            // Whole messages before a cut are kept; a file with none is not a recording.
            Err(e) if messages > 0 => {
                tracing::debug!("{name}: stops inside a message: {e}");
                out.truncated = true;
                break;
            }
            Err(e) => {
                return Err(ReadError::Decode {
                    path: name,
                    what: e.to_string(),
                });
            }
        };
        let LogMsg::ArrowMsg(store, arrow) = msg else {
            continue;
        };
        let chunk = Chunk::from_arrow_msg(&arrow).map_err(|e| ReadError::Decode {
            path: name.clone(),
            what: e.to_string(),
        })?;
        if store.kind() == rerun::StoreKind::Blueprint {
            out.has_blueprint = true;
            let path = chunk.entity_path().to_string();
            out.blueprint_entities
                .insert(path.trim_start_matches('/').to_string());
            continue;
        }
        add_chunk(&chunk, &mut out);
    }
    out.closed = !out.truncated && ends_with_footer(path);
    for v in out.scalars.values_mut() {
        v.sort_by_key(|(k, _)| *k);
    }
    for v in out.shapes.values_mut() {
        v.sort_by_key(|(k, _)| *k);
    }
    for v in out.colours.values_mut() {
        v.sort_by_key(|(k, _)| *k);
    }
    for v in out.events.values_mut() {
        v.sort_by_key(|(k, _)| *k);
    }
    for v in out.event_levels.values_mut() {
        v.sort_by_key(|(k, _, _)| *k);
    }
    Ok(out)
}

/// Whether the file ends with a Rerun stream footer: `FOOT` and the number of footers (u32)
/// are its last 8 bytes.
fn ends_with_footer(path: &Path) -> bool {
    use std::io::{Read as _, Seek as _, SeekFrom};
    let mut tail = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| {
            f.seek(SeekFrom::End(-8))?;
            f.read_exact(&mut tail)
        })
        .is_ok_and(|()| tail[..4] == *b"FOOT")
}

fn add_chunk(chunk: &Chunk, out: &mut Recording) {
    let entity = chunk.entity_path().to_string();
    let entity = entity.trim_start_matches('/').to_string();
    let scalars = rerun::Scalars::descriptor_scalars().component;
    let text = rerun::TextLog::descriptor_text().component;
    if entity.starts_with("__properties") {
        // Ours only: Rerun's own recording info holds non-text components (its start time).
        if entity != "__properties/emsus" {
            return;
        }
        for d in chunk.component_descriptors() {
            if let Some(v) = chunk.iter_slices::<String>(d.component).flatten().next() {
                out.properties
                    .insert(d.component.to_string(), v.to_string());
            }
        }
        return;
    }
    let blob = rerun::EncodedImage::descriptor_blob().component;
    if chunk.component_descriptors().any(|d| d.component == blob) {
        out.images.insert(entity.clone());
    }
    let steps: Vec<i64> = chunk
        .timelines()
        .get(&rerun::TimelineName::from("step"))
        .map(|t| t.times_raw().to_vec())
        .unwrap_or_default();
    if steps.is_empty() {
        return;
    }
    for d in chunk.component_descriptors() {
        let name = d.component.as_str();
        if d.archetype
            .is_some_and(|a| a.as_str().contains("SeriesLines"))
        {
            continue;
        }
        if name.ends_with(":centers") || name.ends_with(":vectors") {
            let rows = chunk
                .iter_slices::<[f32; 3]>(d.component)
                .map(|s| s.to_vec());
            out.shapes
                .entry(entity.clone())
                .or_default()
                .extend(steps.iter().copied().zip(rows));
        } else if name.ends_with(":colors") {
            let rows = chunk.iter_slices::<u32>(d.component).map(|s| s.to_vec());
            out.colours
                .entry(entity.clone())
                .or_default()
                .extend(steps.iter().copied().zip(rows));
        }
    }
    let values: Vec<Vec<f64>> = chunk
        .iter_slices::<f64>(scalars)
        .map(|s| s.to_vec())
        .collect();
    if !values.is_empty() {
        out.scalars
            .entry(entity.clone())
            .or_default()
            .extend(steps.iter().copied().zip(values));
    }
    let texts: Vec<String> = chunk
        .iter_slices::<String>(text)
        .map(|s| s.first().map(ToString::to_string).unwrap_or_default())
        .collect();
    if !texts.is_empty() {
        let level = rerun::TextLog::descriptor_level().component;
        let levels: Vec<String> = chunk
            .iter_slices::<String>(level)
            .map(|s| s.first().map(ToString::to_string).unwrap_or_default())
            .collect();
        out.event_levels.entry(entity.clone()).or_default().extend(
            steps
                .iter()
                .zip(&texts)
                .zip(levels.into_iter().chain(std::iter::repeat(String::new())))
                .map(|((k, t), l)| (*k, t.clone(), l)),
        );
        out.events
            .entry(entity)
            .or_default()
            .extend(steps.iter().copied().zip(texts));
    }
}
