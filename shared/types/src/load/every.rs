//! Every problem of a scenario's text in one pass. serde stops at its first (an unknown key, a
//! value of the wrong type), so each one found is noted, its key taken out of the text, and the
//! text read again, until it reads or a problem cannot be taken out (a syntax error, a missing
//! table).

use toml_edit::{DocumentMut, Item, TableLike, Value};

use super::{Segment, key_at_offset, line_of_offset, segments};
use crate::Scenario;

/// A problem found while reading the text into a [`Scenario`].
pub(super) struct Found {
    /// The line of the text, where the key is not known.
    pub(super) line: Option<usize>,
    /// The dotted key, where known.
    pub(super) key: Option<String>,
    /// What is wrong and what was expected (with the nearest expected name of a misspelled one).
    pub(super) message: String,
}

/// What reading the text gave.
pub(super) struct Reading {
    /// The scenario, once the keys with problems were taken out.
    pub(super) scenario: Option<Scenario>,
    /// Every problem found, in the order found.
    pub(super) found: Vec<Found>,
    /// Only unknown keys were taken out: the scenario is the file's less keys that mean nothing,
    /// so its own checks still say something true.
    pub(super) only_unknown: bool,
}

/// More problems than any file has by mistake; a file of nothing but wrong keys stops here.
const MOST_PROBLEMS: usize = 100;

/// Reads `text` into a scenario, collecting every problem serde finds.
pub(super) fn read(text: &str) -> Reading {
    let mut reading = Reading {
        scenario: None,
        found: Vec::new(),
        only_unknown: true,
    };
    let mut current = text.to_string();
    let mut doc: Option<DocumentMut> = None;
    let mut removed: Vec<String> = Vec::new();
    while reading.found.len() < MOST_PROBLEMS {
        let e = match toml::from_str::<Scenario>(&current) {
            Ok(s) => {
                reading.scenario = Some(s);
                return reading;
            }
            Err(e) => e,
        };
        let message = e.message().trim().to_string();
        if let Some(field) = missing_field(&message)
            && removed
                .iter()
                .any(|k| k == field || k.ends_with(&format!(".{field}")))
        {
            // Missing because its wrong value was taken out: already said.
            break;
        }
        let key = e.span().and_then(|s| key_at_offset(&current, s));
        // Lines of the text as it came; once keys are taken out, only keys locate a problem.
        let line = match removed.is_empty() {
            true => e.span().map(|s| line_of_offset(&current, s.start)),
            false => None,
        };
        reading.only_unknown &= message.starts_with("unknown field");
        reading.found.push(Found {
            line,
            key: key.clone(),
            message: with_suggestion(message),
        });
        let Some(key) = key else { break };
        if doc.is_none() {
            doc = current.parse().ok();
        }
        let Some(d) = doc.as_mut() else { break };
        if !remove(d, &key) {
            break;
        }
        current = d.to_string();
        removed.push(key);
    }
    reading
}

/// The field of serde's "missing field `x`".
fn missing_field(message: &str) -> Option<&str> {
    message.strip_prefix("missing field `")?.split('`').next()
}

/// serde's message for an unknown name (`unknown field `x`, expected one of `a`, `b``, or of a
/// variant), with the expected name nearest to the one given, if one is near.
fn with_suggestion(message: String) -> String {
    let Some(rest) = message
        .strip_prefix("unknown field `")
        .or_else(|| message.strip_prefix("unknown variant `"))
    else {
        return message;
    };
    let Some((given, expected)) = rest.split_once('`') else {
        return message;
    };
    // The names between backticks after "expected".
    let names = expected.split('`').skip(1).step_by(2);
    match nearest(given, names) {
        Some(name) => format!("{message}; did you mean `{name}`?"),
        None => message,
    }
}

/// The name of `names` nearest to `given` in edits (a swap of neighbours counts as one), if it is
/// within a third of the name's length (at least one edit).
fn nearest<'a>(given: &str, names: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    let limit = (given.chars().count() / 3).max(1);
    names
        .map(|n| (strsim::damerau_levenshtein(given, n), n))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, n)| n)
}

/// Takes the dotted `key` (`fault[1].kind`) out of `doc`; false if it is not there or names an
/// element of an array (taking that out would renumber the others).
fn remove(doc: &mut DocumentMut, key: &str) -> bool {
    let segs = segments(key);
    let Some((Segment::Key(last), path)) = segs.split_last() else {
        return false;
    };
    let mut table: &mut dyn TableLike = doc.as_table_mut();
    let mut i = 0;
    while i < path.len() {
        let Segment::Key(k) = &path[i] else {
            return false;
        };
        let Some(item) = table.get_mut(k) else {
            return false;
        };
        let next: Option<&mut dyn TableLike> = match path.get(i + 1) {
            Some(Segment::Index(n)) => {
                i += 1;
                match item {
                    Item::ArrayOfTables(a) => a.get_mut(*n).map(|t| t as &mut dyn TableLike),
                    Item::Value(Value::Array(a)) => a
                        .get_mut(*n)
                        .and_then(Value::as_inline_table_mut)
                        .map(|t| t as &mut dyn TableLike),
                    _ => None,
                }
            }
            _ => item.as_table_like_mut(),
        };
        let Some(t) = next else {
            return false;
        };
        table = t;
        i += 1;
    }
    table.remove(last).is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_misspelled_name_gets_the_nearest_expected_one() {
        let m = "unknown field `body_mas_kg`, expected one of `body_mass_kg`, `wheelbase_m`";
        assert_eq!(
            with_suggestion(m.into()),
            format!("{m}; did you mean `body_mass_kg`?")
        );
        let m = "unknown variant `skyhok`, expected one of `passive`, `skyhook`";
        assert!(with_suggestion(m.into()).ends_with("did you mean `skyhook`?"));
        // Nothing near: no guess.
        let m = "unknown field `colour`, expected `kind` or `class`";
        assert_eq!(with_suggestion(m.into()), m);
        assert_eq!(with_suggestion("invalid type".into()), "invalid type");
    }

    #[test]
    fn keys_are_taken_out_of_tables_and_arrays_of_tables_but_never_elements() {
        let mut doc: DocumentMut = "a = 1\n[t]\nb = 2\n[[f]]\nc = 3\n[[f]]\nc = 4\nd = { e = 5 }\n"
            .parse()
            .expect("toml");
        assert!(remove(&mut doc, "t.b"));
        assert!(remove(&mut doc, "f[1].c"));
        assert!(remove(&mut doc, "f[1].d.e"));
        assert!(!remove(&mut doc, "f[0]"));
        assert!(!remove(&mut doc, "t.nothing"));
        assert!(remove(&mut doc, "a"));
        assert_eq!(doc.to_string(), "[t]\n[[f]]\nc = 3\n[[f]]\nd = {}\n");
    }
}
