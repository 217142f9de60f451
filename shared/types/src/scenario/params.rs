//! The one table of controller parameters: every key under `[controller]` (but `kind` and the
//! corner tables) with the kinds it applies to, its unit, its default, its range and, for the
//! numbers `emsus tune` may search, its bounds. Validation, the accessors' defaults, the tuner and
//! the docs all read it, so a key is added in one place.

use super::controller::{ControllerKind, ControllerParams, PreviewSource};
use crate::Corner;
use crate::problems::Problems;

use ControllerKind::*;

/// What values a number may take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Range {
    /// Finite and 0 or greater.
    NonNegative,
    /// Finite and greater than 0.
    Positive,
}

/// How a parameter is stored.
#[derive(Clone, Copy)]
pub enum Value {
    /// A number: where it is, and its value when the scenario does not set it.
    Number {
        /// The field.
        slot: fn(&mut ControllerParams) -> &mut Option<f64>,
        /// The field, read.
        get: fn(&ControllerParams) -> Option<f64>,
        /// The default (it may depend on the kind or on other keys).
        default: fn(&ControllerParams) -> f64,
        /// Its range, checked on the value in effect (given or default).
        range: Range,
    },
    /// Anything else (a table name, an array, a flag, a path): whether the scenario sets it.
    Other {
        /// Whether the key is given.
        is_set: fn(&ControllerParams) -> bool,
    },
}

/// Whether a key given for a kind it does not apply to is refused by the table's generic rule
/// ("does not apply to kind = ...") or by a rule of its own (`preview`, `preview_source`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Check {
    /// The table's rule.
    Kinds,
    /// A rule of its own, in `ControllerParams::validate`.
    Own,
}

/// One parameter.
#[derive(Clone, Copy)]
pub struct Param {
    /// The key under `[controller]` (or `[controller.FL]` ...).
    pub key: &'static str,
    /// The kinds it applies to.
    pub kinds: &'static [ControllerKind],
    /// Its unit (empty for a name, a flag or a path).
    pub unit: &'static str,
    /// Its default as the docs give it.
    pub default_text: &'static str,
    /// How it is stored, and its range when a number.
    pub value: Value,
    /// The bounds `emsus tune` searches it within, for the numbers it may search.
    pub tune: Option<(f64, f64)>,
    /// Which rule refuses it for another kind.
    pub check: Check,
}

impl Param {
    /// Whether the scenario sets it in `c`.
    pub fn is_set(&self, c: &ControllerParams) -> bool {
        match self.value {
            Value::Number { get, .. } => get(c).is_some(),
            Value::Other { is_set } => is_set(c),
        }
    }

    /// Whether it applies to `kind`.
    pub fn applies_to(&self, kind: ControllerKind) -> bool {
        self.kinds.contains(&kind)
    }

    /// Its value in `c` (the default when unset); `None` unless it is a number.
    pub fn number(&self, c: &ControllerParams) -> Option<f64> {
        match self.value {
            Value::Number { get, default, .. } => Some(get(c).unwrap_or_else(|| default(c))),
            Value::Other { .. } => None,
        }
    }

    /// Sets it in `c` to `v`; `false` unless it is a number.
    pub fn set(&self, c: &mut ControllerParams, v: f64) -> bool {
        match self.value {
            Value::Number { slot, .. } => {
                *slot(c) = Some(v);
                true
            }
            Value::Other { .. } => false,
        }
    }

    /// The parameter of `key`.
    pub fn find(key: &str) -> Option<&'static Param> {
        PARAMS.iter().find(|p| p.key == key)
    }
}

macro_rules! number {
    ($key:ident, $kinds:expr, $unit:expr, $text:expr, $default:expr, $range:ident, $tune:expr) => {
        Param {
            key: stringify!($key),
            kinds: $kinds,
            unit: $unit,
            default_text: $text,
            value: Value::Number {
                slot: |c| &mut c.$key,
                get: |c| c.$key,
                default: $default,
                range: Range::$range,
            },
            tune: $tune,
            check: Check::Kinds,
        }
    };
}

macro_rules! other {
    ($key:ident, $kinds:expr, $text:expr, $check:ident) => {
        Param {
            key: stringify!($key),
            kinds: $kinds,
            unit: "",
            default_text: $text,
            value: Value::Other {
                is_set: |c| c.$key.is_some(),
            },
            tune: None,
            check: Check::$check,
        }
    };
}

const PID_LIKE: &[ControllerKind] = &[Pid, FuzzyPid];
const LQR_LIKE: &[ControllerKind] = &[Lqr, LqrPreview, Oracle];

/// Every controller parameter, in the order the docs list them.
pub const PARAMS: [Param; 23] = [
    number!(
        kp,
        PID_LIKE,
        "A per m/s^2",
        "1",
        |_| 1.0,
        NonNegative,
        Some((0.0, 10.0))
    ),
    number!(
        ki,
        PID_LIKE,
        "A per m/s",
        "20",
        |_| 20.0,
        NonNegative,
        Some((0.0, 100.0))
    ),
    number!(
        kd,
        PID_LIKE,
        "A per m/s^3",
        "0.01",
        |_| 0.01,
        NonNegative,
        Some((0.0, 0.1))
    ),
    number!(integral_leak_s, PID_LIKE, "s", "1", |_| 1.0, Positive, None),
    number!(
        derivative_filter_s,
        PID_LIKE,
        "s",
        "0.005",
        |_| 0.005,
        NonNegative,
        None
    ),
    other!(rules, &[FuzzyPid], "`paper-c` (or `paper-bump`)", Kinds),
    number!(
        e_scale,
        &[FuzzyPid],
        "per m/s^2",
        "1",
        |_| 1.0,
        Positive,
        Some((0.05, 10.0))
    ),
    number!(
        ec_scale,
        &[FuzzyPid],
        "per m/s^3",
        "0.02",
        |_| 0.02,
        Positive,
        Some((0.001, 0.5))
    ),
    other!(gain_weights, &[FuzzyPid], "[kp/6, ki/6, kd/6]", Kinds),
    number!(
        skyhook_n_s_per_m,
        &[Skyhook, SkyhookGroundhook],
        "N s/m",
        "2500",
        |_| 2500.0,
        NonNegative,
        Some((0.0, 10_000.0))
    ),
    number!(
        groundhook_n_s_per_m,
        &[SkyhookGroundhook],
        "N s/m",
        "250",
        |_| 250.0,
        NonNegative,
        Some((0.0, 5_000.0))
    ),
    number!(
        q_body_acc,
        LQR_LIKE,
        "per (m/s^2)^2",
        "1",
        |_| 1.0,
        NonNegative,
        Some((0.01, 100.0))
    ),
    number!(
        q_deflection,
        LQR_LIKE,
        "per m^2",
        "1000",
        |_| 1000.0,
        NonNegative,
        Some((0.0, 1e5))
    ),
    number!(
        q_tyre_load,
        LQR_LIKE,
        "per N^2",
        "1e-7",
        |_| 1e-7,
        NonNegative,
        Some((0.0, 1e-5))
    ),
    number!(
        r_current,
        LQR_LIKE,
        "per A^2",
        "0.05 (the oracle's 0.005)",
        // The oracle's four actuators share the heave, so each current costs less.
        |c| if c.kind == Oracle { 0.005 } else { 0.05 },
        Positive,
        Some((1e-4, 1.0))
    ),
    other!(
        preview,
        &[Lqr, LqrPreview],
        "false (lqr), true (lqr-preview)",
        Own
    ),
    other!(
        preview_source,
        &[Lqr, LqrPreview],
        "`estimate` (or `road`: not realisable; `sensor`: the look-ahead sensor)",
        Own
    ),
    other!(
        script,
        &[Python],
        "required: a path relative to the scenario",
        Kinds
    ),
    other!(
        class,
        &[Python],
        "the script's one class with a `step`",
        Kinds
    ),
    other!(params, &[Python], "`{}` (a table handed to `reset`)", Kinds),
    other!(
        fmu,
        &[Fmu],
        "required: a path relative to the scenario",
        Kinds
    ),
    other!(
        variables,
        &[Fmu],
        "`{}` (each quantity by its own name)",
        Kinds
    ),
    other!(
        parameters,
        &[Fmu],
        "`{}` (the FMU's own start values)",
        Kinds
    ),
];

/// The table as Markdown, for the docs (`docs/controllers.md` holds this text; a test checks it).
pub fn markdown() -> String {
    let mut out = String::from(
        "| key | kinds | unit | default | range | tuning bounds |\n|---|---|---|---|---|---|\n",
    );
    for p in &PARAMS {
        let kinds: Vec<String> = p.kinds.iter().map(|k| format!("`{}`", k.name())).collect();
        let range = match p.value {
            Value::Number {
                range: Range::NonNegative,
                ..
            } => ">= 0",
            Value::Number {
                range: Range::Positive,
                ..
            } => "> 0",
            Value::Other { .. } => "",
        };
        let tune = p
            .tune
            .map_or(String::new(), |(lo, hi)| format!("{lo} to {hi}"));
        out += &format!(
            "| `{}` | {} | {} | {} | {range} | {tune} |\n",
            p.key,
            kinds.join(", "),
            p.unit,
            p.default_text
        );
    }
    out
}

/// A controller table's checks, driven by the table above.
impl ControllerParams {
    pub(crate) fn validate(&self, p: &mut Problems) {
        self.validate_at(p, "controller");
        for rear in [Corner::RearLeft, Corner::RearRight] {
            let front = rear.same_track();
            // With the sensor a rear corner reads the sensor, not its front's stream.
            // A front that reads the sensor publishes no road preview for it.
            let publishes = {
                let f = self.at(front, None);
                f.preview() && f.preview_source() != PreviewSource::Sensor
            };
            if self.rear_previews(rear, None)
                && !self.at(rear, None).reads_sensor_at(rear)
                && !publishes
            {
                let at = match self.corner_table(rear) {
                    Some(_) => format!("controller.{rear}.preview"),
                    None => "controller.preview".into(),
                };
                p.add(
                    &at,
                    format!(
                        "needs the front corner on its track ({front}) to have the preview too \
                         (an lqr with preview = true, or lqr-preview, from its estimate or the \
                         road, not the sensor): that corner publishes the road {rear} previews"
                    ),
                );
            }
        }
        for (c, t) in Corner::ALL.iter().map(|&c| (c, self.corner_table(c))) {
            let Some(t) = t else { continue };
            let prefix = format!("controller.{c}");
            t.validate_at(p, &prefix);
            for inner in Corner::ALL {
                if t.corner_table(inner).is_some() {
                    p.add(
                        &format!("{prefix}.{inner}"),
                        "a corner's controller cannot have corner tables of its own".into(),
                    );
                }
            }
        }
    }

    fn validate_at(&self, p: &mut Problems, at: &str) {
        use ControllerKind::*;
        let key = |k: &str| format!("{at}.{k}");
        let kind = self.kind.name();
        for param in &PARAMS {
            if param.check == Check::Kinds && param.is_set(self) && !param.applies_to(self.kind) {
                p.add(
                    &key(param.key),
                    format!("does not apply to kind = \"{kind}\"; remove it"),
                );
            }
        }
        match (self.kind, self.preview) {
            (Lqr, _) | (LqrPreview, None | Some(true)) => {}
            (LqrPreview, Some(false)) => p.add(
                &key("preview"),
                "kind = \"lqr-preview\" is lqr with preview = true; use kind = \"lqr\" for none"
                    .into(),
            ),
            _ => p.not_for(&key("preview"), &self.preview, kind),
        }
        let sensor = self.kind == Lqr && self.preview_source == Some(PreviewSource::Sensor);
        if !self.preview() && !sensor && self.preview_source.is_some() {
            p.add(
                &key("preview_source"),
                "applies only to a preview (kind = \"lqr\" with preview = true, or \"lqr-preview\"), \
                 or as \"sensor\" to kind = \"lqr\"; remove it"
                    .into(),
            );
        }
        if self.kind == Fmu && self.fmu.is_none() {
            p.add(
                &key("fmu"),
                "is required with kind = \"fmu\": the controller's FMU file, relative to the scenario"
                    .into(),
            );
        }
        if self.kind == Python {
            if self.script.is_none() {
                p.add(
                    &key("script"),
                    "is required with kind = \"python\": the controller's Python file, relative to the scenario".into(),
                );
            }
            if let Some(c) = &self.class
                && (c.is_empty() || !c.chars().all(|ch| ch.is_alphanumeric() || ch == '_'))
            {
                p.add(
                    &key("class"),
                    format!("must be a Python class name, got `{c}`"),
                );
            }
        }
        for param in &PARAMS {
            if let (Value::Number { range, .. }, Some(v)) = (param.value, param.number(self)) {
                match range {
                    Range::NonNegative => p.non_negative(&key(param.key), v),
                    Range::Positive => p.positive(&key(param.key), v),
                }
            }
        }
        // Only weights the user wrote: the default ones follow kp, ki, kd, already checked.
        for w in self.gain_weights.iter().flatten() {
            p.non_negative(&key("gain_weights"), *w);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_of_a_controller_table_is_in_the_parameter_table() {
        // Serialise a table with every key set and compare its keys with the table's.
        let full = ControllerParams::every_key_set();
        let text = toml::to_string(&full).expect("serialises");
        let table: toml::Table = text.parse().expect("parses");
        let mut keys: Vec<&str> = table
            .keys()
            .map(String::as_str)
            .filter(|k| *k != "kind")
            .collect();
        keys.sort_unstable();
        let mut ours: Vec<&str> = PARAMS.iter().map(|p| p.key).collect();
        ours.sort_unstable();
        assert_eq!(keys, ours);
    }

    #[test]
    fn every_tunable_number_has_its_default_inside_its_bounds() {
        let c = ControllerParams::default();
        for p in PARAMS.iter().filter(|p| p.tune.is_some()) {
            let (lo, hi) = p.tune.expect("filtered");
            let v = p.number(&c).expect("a tunable is a number");
            assert!(lo <= v && v <= hi, "{}: {v} outside [{lo}, {hi}]", p.key);
        }
    }
}
