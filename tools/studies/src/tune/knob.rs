//! What `emsus tune` searches: a number of the controller-parameter table with tuning bounds, a
//! scalar Float64 parameter of a controller FMU (`parameters.NAME`) within its `min` and `max`,
//! or a number of a Python controller's params within bounds given (`params.NAME=LO..HI`).

use emsus_types::scenario::{ControllerKind, ControllerParams, Param};

use super::tunable;

/// One searched parameter.
#[derive(Clone)]
pub(crate) enum Knob {
    /// A key of the parameter table.
    Table(&'static Param),
    /// A parameter of the FMU: its name, bounds and start.
    Fmu {
        name: String,
        bounds: (f64, f64),
        start: f64,
    },
    /// A number of a Python controller's params: its name, bounds and start.
    Python {
        name: String,
        bounds: (f64, f64),
        start: f64,
    },
}

/// The prefix of a Python controller's params on the command line.
const PYTHON_PREFIX: &str = "params.";

/// The prefix of an FMU's parameters on the command line.
const FMU_PREFIX: &str = "parameters.";

impl Knob {
    /// Its bounds.
    pub(crate) fn bounds(&self) -> (f64, f64) {
        match self {
            Knob::Table(p) => p.tune.unwrap_or((f64::NAN, f64::NAN)),
            Knob::Fmu { bounds, .. } | Knob::Python { bounds, .. } => *bounds,
        }
    }

    /// Its value in `c`, where it has one.
    pub(crate) fn value(&self, c: &ControllerParams) -> Option<f64> {
        match self {
            Knob::Table(p) => p.number(c),
            Knob::Fmu { start, .. } | Knob::Python { start, .. } => Some(*start),
        }
    }

    /// Sets it to `v` in `c`.
    pub(crate) fn set(&self, c: &mut ControllerParams, v: f64) {
        match self {
            Knob::Table(p) => {
                p.set(c, v);
            }
            Knob::Fmu { name, .. } => {
                c.parameters
                    .get_or_insert_with(Default::default)
                    .insert(name.clone(), toml::Value::Float(v));
            }
            Knob::Python { name, .. } => {
                c.params
                    .get_or_insert_with(Default::default)
                    .insert(name.clone(), toml::Value::Float(v));
            }
        }
    }
}

/// The knobs of `keys` for `kind`, whose controller (at one corner) is `own`; an error naming
/// what cannot be searched.
pub(crate) fn knobs(
    keys: &[String],
    kind: ControllerKind,
    own: &ControllerParams,
) -> Result<Vec<Knob>, String> {
    let mut out = Vec::new();
    for (i, key) in keys.iter().enumerate() {
        if keys[..i].contains(key) {
            return Err(format!("--params: `{key}` is given twice"));
        }
        if let Some(name) = key.strip_prefix(FMU_PREFIX) {
            if kind != ControllerKind::Fmu {
                return Err(format!(
                    "--params: `{key}` is a parameter of a controller FMU; --controller is {}",
                    kind.name()
                ));
            }
            let (lo, hi, start) = emsus_controller::fmu::tunable(own, name)
                .map_err(|e| format!("--params: `{key}`: {e}"))?;
            out.push(Knob::Fmu {
                name: name.to_string(),
                bounds: (lo, hi),
                start,
            });
            continue;
        }
        if let Some(spec) = key.strip_prefix(PYTHON_PREFIX) {
            out.push(python(key, spec, kind, own)?);
            continue;
        }
        let p = tunable().find(|t| t.key == key).ok_or_else(|| {
            let names: Vec<&str> = tunable().map(|t| t.key).collect();
            format!(
                "--params: `{key}` is not a tunable controller key; expected some of {} (or \
                 {FMU_PREFIX}NAME, a parameter of a controller FMU with min and max, or \
                 {PYTHON_PREFIX}NAME=LO..HI, a number of a Python controller's params)",
                names.join(", ")
            )
        })?;
        if !p.applies_to(kind) {
            let fits: Vec<&str> = tunable()
                .filter(|t| t.applies_to(kind))
                .map(|t| t.key)
                .collect();
            return Err(format!(
                "--params: `{}` does not apply to --controller {}; its tunable keys are {}",
                p.key,
                kind.name(),
                if fits.is_empty() {
                    match kind {
                        ControllerKind::Fmu => format!("{FMU_PREFIX}NAME (the FMU's)"),
                        _ => "none".to_string(),
                    }
                } else {
                    fits.join(", ")
                }
            ));
        }
        out.push(Knob::Table(p));
    }
    Ok(out)
}

/// The knob of `params.NAME=LO..HI` (`spec` after the prefix) for a Python controller: it starts
/// at the params' value when that is a number within the bounds, else at their middle.
fn python(
    key: &str,
    spec: &str,
    kind: ControllerKind,
    own: &ControllerParams,
) -> Result<Knob, String> {
    if kind != ControllerKind::Python {
        return Err(format!(
            "--params: `{key}` is a number of a Python controller's params; --controller is {}",
            kind.name()
        ));
    }
    let bad = || {
        format!("--params: `{key}`: expected {PYTHON_PREFIX}NAME=LO..HI, LO < HI finite numbers")
    };
    let (name, range) = spec.split_once('=').ok_or_else(bad)?;
    let (lo, hi) = range.split_once("..").ok_or_else(bad)?;
    let (lo, hi): (f64, f64) = (
        lo.trim().parse().map_err(|_| bad())?,
        hi.trim().parse().map_err(|_| bad())?,
    );
    if name.is_empty() || !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(bad());
    }
    let value = own.params.as_ref().and_then(|t| match t.get(name) {
        Some(toml::Value::Float(v)) => Some(*v),
        Some(toml::Value::Integer(v)) => Some(*v as f64),
        _ => None,
    });
    let start = value
        .filter(|v| (lo..=hi).contains(v))
        .unwrap_or(0.5 * (lo + hi));
    Ok(Knob::Python {
        name: name.to_string(),
        bounds: (lo, hi),
        start,
    })
}

/// The name of the parameter of a `--params` key, its bounds left off (`params.NAME=LO..HI`).
pub(crate) fn label(key: &str) -> &str {
    key.split_once('=').map_or(key, |(name, _)| name)
}
