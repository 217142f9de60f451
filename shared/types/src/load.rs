//! Loading a scenario file: TOML into the typed [`Scenario`], `--set KEY=VALUE` overrides, and
//! diagnostics that name the file, the line and the key of every problem.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::Corner;
use crate::problems::Problem;
use crate::scenario::{ControllerKind, PARAMS, RoadKind, Scenario};

mod every;

/// One located problem of a scenario.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Diagnostic {
    /// The scenario file.
    pub file: PathBuf,
    /// 1-based line of the offending key or value, where it can be found.
    pub line: Option<usize>,
    /// Dotted key path (`vehicle.body_mass_kg`, `fault[0].kind`), where there is one.
    pub key: Option<String>,
    /// What is wrong and what was expected.
    pub message: String,
    /// The `--set KEY=VALUE` override the value came from, when it did (then no line).
    pub set: Option<String>,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(set) = &self.set {
            write!(f, "--set {set} (over {})", self.file.display())?;
        } else {
            write!(f, "{}", self.file.display())?;
        }
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        match &self.key {
            Some(key) => write!(f, ": `{key}` {}", self.message),
            None => write!(f, ": {}", self.message),
        }
    }
}

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read at all.
    #[error("cannot read scenario file {}: {source}", path.display())]
    Read {
        /// The file that was asked for.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A `--set KEY=VALUE` override is malformed.
    #[error("--set `{assignment}`: {message}")]
    Override {
        /// The override as given.
        assignment: String,
        /// What is wrong with it.
        message: String,
    },
    /// The file was read but is not a valid scenario; every problem found.
    #[error("{}", display_all(diagnostics))]
    Invalid {
        /// Every problem, in file order where known.
        diagnostics: Vec<Diagnostic>,
    },
}

fn display_all(diagnostics: &[Diagnostic]) -> String {
    let lines: Vec<String> = diagnostics.iter().map(|d| format!("error: {d}")).collect();
    lines.join("\n")
}

/// A parsed and validated scenario with where it came from.
#[derive(Debug, Clone)]
pub struct LoadedScenario {
    /// The scenario, with relative paths already resolved against the file's folder.
    pub scenario: Scenario,
    /// The file it was read from.
    pub path: PathBuf,
    /// Where its keys are: the file's text and the overrides.
    places: Places,
}

impl LoadedScenario {
    /// A diagnostic for a key of this scenario, located at its line when the key is in the file,
    /// or at its override.
    pub fn diagnostic(&self, key: &str, message: impl Into<String>) -> Diagnostic {
        self.places
            .diagnostic(Some(key.to_string()), None, message.into())
    }
}

/// Where the keys of a scenario come from: the file's own text (its lines) and the `--set`
/// overrides (key, assignment as given), which replace the file's value of their key.
#[derive(Debug, Clone)]
struct Places {
    file: PathBuf,
    text: String,
    overrides: Vec<(String, String)>,
}

impl Places {
    /// The override that set `key` or a table above it, if one did.
    fn override_of(&self, key: &str) -> Option<&str> {
        self.overrides
            .iter()
            .rev()
            .find(|(k, _)| {
                key == k
                    || key
                        .strip_prefix(k.as_str())
                        .is_some_and(|rest| rest.starts_with('.') || rest.starts_with('['))
            })
            .map(|(_, a)| a.as_str())
    }

    /// A diagnostic for `key`: at its override if one set it, else at its line in the file (or
    /// at `line` of the file's own text when there is no key and no override at all).
    fn diagnostic(&self, key: Option<String>, line: Option<usize>, message: String) -> Diagnostic {
        let set = key
            .as_deref()
            .and_then(|k| self.override_of(k))
            .map(str::to_string);
        let line = match (&set, &key) {
            (Some(_), _) => None,
            (None, Some(k)) => line_of_key(&self.text, k),
            (None, None) if self.overrides.is_empty() => line,
            (None, None) => None,
        };
        Diagnostic {
            file: self.file.clone(),
            line,
            key,
            message,
            set,
        }
    }
}

/// Reads, overrides, parses and validates a scenario file.
///
/// `overrides` are `KEY=VALUE` strings as given to `--set`: the key is a dotted path
/// (`vehicle.body_mass_kg`), the value TOML (`1500`, `[1, 2, 3, 4]`, `"C"`) or a bare string.
pub fn load_scenario(path: &Path, overrides: &[String]) -> Result<LoadedScenario, ScenarioError> {
    load_scenario_as(path, overrides, None)
}

/// As [`load_scenario`], with every corner's controller of kind `kind` when given (as
/// `--controller` sets it); see [`parse_scenario_as`].
pub fn load_scenario_as(
    path: &Path,
    overrides: &[String],
    kind: Option<ControllerKind>,
) -> Result<LoadedScenario, ScenarioError> {
    let text = read_text_file(path, MAX_SCENARIO_BYTES).map_err(|source| ScenarioError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_scenario_as(path, &text, overrides, kind)
}

/// The largest scenario file read (bytes): far beyond any real one, so that a wrong path (a device,
/// a huge file) fails at once instead of filling memory.
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// The largest profile file read (bytes): 10 km at a 5 mm spacing is about 40 MB of CSV.
pub const MAX_PROFILE_BYTES: u64 = 64 << 20;

/// Reads a text file of at most `limit` bytes. Anything but a regular file (a device such as
/// `/dev/zero`, a FIFO, a directory) and a larger file are refused with an error that says so;
/// what the path names is looked at before it is opened, since opening a FIFO to read waits for a
/// writer.
pub fn read_text_file(path: &Path, limit: u64) -> std::io::Result<String> {
    use std::io::Read as _;
    let invalid = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
    let not_regular = || {
        invalid("not a regular file (a device, a pipe or a directory); expected a text file".into())
    };
    if !std::fs::metadata(path)?.is_file() {
        return Err(not_regular());
    }
    let file = std::fs::File::open(path)?;
    let meta = file.metadata()?;
    // What was opened is looked at again: the path may have changed in between.
    if !meta.is_file() {
        return Err(not_regular());
    }
    if meta.len() > limit {
        return Err(invalid(format!(
            "the file has {} bytes, more than the {limit} bytes allowed",
            meta.len()
        )));
    }
    let mut text = String::new();
    // A file that grows while it is read stops at the limit too.
    file.take(limit + 1).read_to_string(&mut text)?;
    if text.len() as u64 > limit {
        return Err(invalid(format!(
            "the file grew beyond the {limit} bytes allowed while it was read"
        )));
    }
    Ok(text)
}

/// As [`load_scenario`], from text already read; `path` names the file in diagnostics and is the
/// base of relative paths.
pub fn parse_scenario(
    path: &Path,
    text: &str,
    overrides: &[String],
) -> Result<LoadedScenario, ScenarioError> {
    parse_scenario_as(path, text, overrides, None)
}

/// As [`parse_scenario`], the controller's kind decided first: `kind` at every corner when given
/// (the corners' own tables give way to it), else an override's `controller.kind`, else the
/// file's. The file's controller keys that do not apply to that kind are set aside (kept in the
/// file for the kinds they apply to), and then the overrides are applied and checked against it:
/// an override of a key that applies works, any other is an error naming it.
pub fn parse_scenario_as(
    path: &Path,
    text: &str,
    overrides: &[String],
    kind: Option<ControllerKind>,
) -> Result<LoadedScenario, ScenarioError> {
    let places = Places {
        file: path.to_path_buf(),
        text: text.to_string(),
        overrides: overrides
            .iter()
            .filter_map(|a| {
                let (k, _) = a.split_once('=')?;
                Some((k.trim().to_string(), a.clone()))
            })
            .collect(),
    };
    let at = |line: Option<usize>, key: Option<String>, message: String| {
        places.diagnostic(key, line, message)
    };
    if text.trim().is_empty() {
        return Err(ScenarioError::Invalid {
            diagnostics: vec![at(
                Some(1),
                None,
                "the file is empty; a scenario needs at least name, duration_s, speed_kmh and a [road] table"
                    .into(),
            )],
        });
    }
    let edited = apply_overrides(path, text, overrides, kind)?;
    // Every problem in one pass: what serde finds (each key it stops at taken out in turn), then,
    // when only unknown keys were taken out, the scenario's own checks.
    let reading = every::read(&edited);
    let mut diagnostics: Vec<Diagnostic> = reading
        .found
        .into_iter()
        .map(|f| at(f.line, f.key, f.message))
        .collect();
    let mut scenario = match reading.scenario {
        Some(s) if diagnostics.is_empty() || reading.only_unknown => s,
        _ => return Err(ScenarioError::Invalid { diagnostics }),
    };
    diagnostics.extend(
        scenario
            .validate()
            .into_iter()
            .map(|Problem { key, message }| at(None, Some(key), message)),
    );
    if !diagnostics.is_empty() {
        // File order; problems without a line (defaults) last, stable otherwise.
        diagnostics.sort_by_key(|d| d.line.unwrap_or(usize::MAX));
        return Err(ScenarioError::Invalid { diagnostics });
    }
    if scenario.road.kind == RoadKind::Profile
        && let Some(file) = &scenario.road.file
        && file.is_relative()
    {
        let base = path.parent().unwrap_or(Path::new("."));
        scenario.road.file = Some(base.join(file));
    }
    scenario
        .controller
        .resolve_paths(path.parent().unwrap_or(Path::new(".")));
    Ok(LoadedScenario {
        scenario,
        path: path.to_path_buf(),
        places,
    })
}

/// The kind an override sets (`controller.kind=lqr`), the last one if several do.
fn override_kind(overrides: &[String]) -> Option<ControllerKind> {
    overrides.iter().rev().find_map(|a| {
        let (k, v) = a.split_once('=')?;
        (k.trim() == "controller.kind").then(|| v.trim().trim_matches('"').parse().ok())?
    })
}

/// Sets the controller table's kind to `kind` and sets aside the file's keys that apply to the
/// file's own kind but not to `kind` (a key the file's kind does not take stays, and is checked);
/// with `every_corner`, the corners' own tables too (`--controller` runs one kind everywhere).
fn apply_kind(doc: &mut toml_edit::DocumentMut, kind: ControllerKind, every_corner: bool) {
    let table = doc
        .as_table_mut()
        .entry("controller")
        .or_insert_with(|| toml_edit::Item::Table(toml_edit::Table::new()));
    let Some(table) = table.as_table_like_mut() else {
        return;
    };
    let own: ControllerKind = table
        .get("kind")
        .and_then(|k| k.as_str())
        .and_then(|k| k.parse().ok())
        .unwrap_or_default();
    table.insert("kind", toml_edit::value(kind.name()));
    for p in PARAMS
        .iter()
        .filter(|p| p.applies_to(own) && !p.applies_to(kind))
    {
        table.remove(p.key);
    }
    if kind == ControllerKind::LqrPreview {
        // The kind is lqr with the preview on: the file's `preview` says nothing more.
        table.remove("preview");
    }
    if every_corner {
        for c in Corner::ALL {
            table.remove(c.name());
        }
    }
}

fn apply_overrides(
    path: &Path,
    text: &str,
    overrides: &[String],
    kind: Option<ControllerKind>,
) -> Result<String, ScenarioError> {
    let effective = kind
        .map(|k| (k, true))
        .or(override_kind(overrides).map(|k| (k, false)));
    if overrides.is_empty() && effective.is_none() {
        return Ok(text.to_string());
    }
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e: toml_edit::TomlError| {
        let line = e.span().map(|s| line_of_offset(text, s.start));
        ScenarioError::Invalid {
            diagnostics: vec![Diagnostic {
                file: path.to_path_buf(),
                line,
                key: None,
                message: e.message().to_string(),
                set: None,
            }],
        }
    })?;
    if let Some((k, every_corner)) = effective {
        apply_kind(&mut doc, k, every_corner);
    }
    for assignment in overrides {
        let bad = |message: &str| ScenarioError::Override {
            assignment: assignment.clone(),
            message: message.to_string(),
        };
        let (key, value) = assignment
            .split_once('=')
            .ok_or_else(|| bad("expected KEY=VALUE, for example vehicle.body_mass_kg=1500"))?;
        let parts: Vec<&str> = key.trim().split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(bad("the key must be a dotted path such as road.class"));
        }
        let value = value.trim();
        let value: toml_edit::Value = value
            .parse()
            .unwrap_or_else(|_| toml_edit::Value::from(value));
        let (last, tables) = parts.split_last().ok_or_else(|| bad("empty key"))?;
        let mut table = doc.as_table_mut();
        for part in tables {
            let item = table
                .entry(part)
                .or_insert_with(|| toml_edit::Item::Table(toml_edit::Table::new()));
            table = item
                .as_table_mut()
                .ok_or_else(|| bad(&format!("`{part}` is not a table")))?;
        }
        table.insert(last, toml_edit::Item::Value(value));
    }
    Ok(doc.to_string())
}

fn line_of_offset(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// Splits `fault[1].at_s` into segments `fault`, `[1]`, `at_s`.
enum Segment<'a> {
    Key(&'a str),
    Index(usize),
}

fn segments(key: &str) -> Vec<Segment<'_>> {
    let mut out = Vec::new();
    for part in key.split('.') {
        match part.split_once('[') {
            Some((name, rest)) => {
                out.push(Segment::Key(name));
                if let Ok(i) = rest.trim_end_matches(']').parse() {
                    out.push(Segment::Index(i));
                }
            }
            None => out.push(Segment::Key(part)),
        }
    }
    out
}

/// The line of a dotted key in the text, or of the nearest enclosing table that is there.
fn line_of_key(text: &str, key: &str) -> Option<usize> {
    let root = DeTable::parse(text).ok()?;
    let mut span: Option<Range<usize>> = None;
    let mut value: Option<&DeValue> = None;
    let mut table: &DeTable = root.get_ref();
    for seg in segments(key) {
        let next: Option<&Spanned<DeValue>> = match (seg, value) {
            (Segment::Key(k), _) => {
                let found = table.iter().find(|(name, _)| name.get_ref() == k);
                if let Some((name, _)) = found {
                    span = Some(name.span());
                }
                found.map(|(_, v)| v)
            }
            (Segment::Index(i), Some(DeValue::Array(a))) => a.get(i),
            (Segment::Index(_), _) => None,
        };
        let Some(next) = next else { break };
        if !matches!(next.get_ref(), DeValue::Table(_) | DeValue::Array(_)) {
            span = Some(next.span());
        }
        value = Some(next.get_ref());
        if let DeValue::Table(t) = next.get_ref() {
            table = t;
        }
        if let (DeValue::Table(_), true) = (next.get_ref(), span.is_none()) {
            span = Some(next.span());
        }
    }
    span.map(|s| line_of_offset(text, s.start))
}

/// The dotted key path whose key or value covers `span` (the deepest one), if any.
fn key_at_offset(text: &str, span: Range<usize>) -> Option<String> {
    let root = DeTable::parse(text).ok()?;
    find_in_table(root.get_ref(), span.start)
}

fn covers(s: &Range<usize>, offset: usize) -> bool {
    s.start <= offset && offset < s.end.max(s.start + 1)
}

/// Depth-first: a header table's span is its header only, so every entry is searched.
fn find_in_table(table: &DeTable, offset: usize) -> Option<String> {
    for (name, value) in table.iter() {
        let here = name.get_ref().to_string();
        if let Some(inner) = find_in_value(value.get_ref(), offset) {
            return Some(if inner.starts_with('[') {
                format!("{here}{inner}")
            } else {
                format!("{here}.{inner}")
            });
        }
        if covers(&name.span(), offset) || covers(&value.span(), offset) {
            return Some(here);
        }
    }
    None
}

fn find_in_value(value: &DeValue, offset: usize) -> Option<String> {
    match value {
        DeValue::Table(t) => find_in_table(t, offset),
        DeValue::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(i, item)| match item.get_ref() {
                DeValue::Table(t) => find_in_table(t, offset).map(|inner| format!("[{i}].{inner}")),
                _ => None,
            }),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
name = "t"
duration_s = 1.0
speed_kmh = 20

[vehicle]
body_mass_kg = 1836

[road]
kind = "flat"

[[fault]]
at_s = 0.5
target = "actuator:FL"
kind = "open-circuit"
"#;

    fn errors(text: &str) -> Vec<Diagnostic> {
        match parse_scenario(Path::new("s.toml"), text, &[]) {
            Err(ScenarioError::Invalid { diagnostics }) => diagnostics,
            other => panic!("expected invalid, got {other:?}"),
        }
    }

    #[test]
    fn a_good_scenario_loads_with_defaults() {
        let s = parse_scenario(Path::new("s.toml"), GOOD, &[]).expect("valid");
        assert_eq!(s.scenario.dt_s, 0.001);
        assert_eq!(s.scenario.vehicle.tyre_n_per_m, [230_000.0; 4]);
        assert_eq!(s.scenario.steps(), 1000);
    }

    #[test]
    fn unknown_keys_are_named_with_their_line() {
        let text = GOOD.replace("body_mass_kg = 1836", "body_mas_kg = 1836");
        let d = errors(&text);
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].line, Some(7));
        assert_eq!(d[0].key.as_deref(), Some("vehicle.body_mas_kg"));
        assert!(d[0].message.contains("unknown field"), "{}", d[0].message);
    }

    #[test]
    fn validation_reports_every_problem_at_its_line() {
        let text = GOOD
            .replace("body_mass_kg = 1836", "body_mass_kg = -1")
            .replace("at_s = 0.5", "at_s = 5.0");
        let d = errors(&text);
        assert_eq!(d.len(), 2, "{d:?}");
        assert_eq!(d[0].key.as_deref(), Some("vehicle.body_mass_kg"));
        assert_eq!(d[0].line, Some(7));
        assert_eq!(d[1].key.as_deref(), Some("fault[0].at_s"));
        assert_eq!(d[1].line, Some(13));
    }

    fn errors_with(text: &str, overrides: &[&str]) -> Vec<Diagnostic> {
        let overrides: Vec<String> = overrides.iter().map(|o| o.to_string()).collect();
        match parse_scenario(Path::new("s.toml"), text, &overrides) {
            Err(ScenarioError::Invalid { diagnostics }) => diagnostics,
            other => panic!("expected invalid, got {other:?}"),
        }
    }

    #[test]
    fn a_bad_override_is_named_instead_of_a_line_and_file_keys_keep_their_own_lines() {
        for (set, key) in [
            ("vehicle.body_mass_kg=-1", "vehicle.body_mass_kg"),
            ("bogus=1", "bogus"),
            ("road.kind=nowhere", "road.kind"),
            ("seed=\"x\"", "seed"),
        ] {
            let d = errors_with(GOOD, &[set]);
            assert_eq!(d.len(), 1, "{set}: {d:?}");
            assert_eq!(d[0].key.as_deref(), Some(key), "{set}");
            assert_eq!(d[0].line, None, "{set}");
            let text = d[0].to_string();
            assert!(
                text.starts_with(&format!("--set {set} (over s.toml): ")),
                "{text}"
            );
        }
        // A problem in the file itself, after overrides that add keys (and lines) above it,
        // is at its line of the file.
        let text = GOOD.replace("at_s = 0.5", "at_s = 5.0");
        let d = errors_with(
            &text,
            &["seed=3", "vehicle.tyre_n_per_m=[1e5, 1e5, 1e5, 1e5]"],
        );
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!((d[0].line, d[0].set.as_deref()), (Some(13), None));
    }

    #[test]
    fn overrides_replace_and_add_keys() {
        let s = parse_scenario(
            Path::new("s.toml"),
            GOOD,
            &["vehicle.body_mass_kg=1500".into(), "seed=7".into()],
        )
        .expect("valid");
        assert_eq!(s.scenario.vehicle.body_mass_kg, 1500.0);
        assert_eq!(s.scenario.seed, 7);
        let bad = parse_scenario(Path::new("s.toml"), GOOD, &["seed".into()]);
        assert!(matches!(bad, Err(ScenarioError::Override { .. })));
    }
}
