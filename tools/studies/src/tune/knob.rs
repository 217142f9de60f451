//! What `emsus tune` searches: a number of the controller-parameter table with tuning bounds, or
//! a scalar Float64 parameter of a controller FMU (`parameters.NAME`) within its `min` and `max`.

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
}

/// The prefix of an FMU's parameters on the command line.
const FMU_PREFIX: &str = "parameters.";

impl Knob {
    /// Its bounds.
    pub(crate) fn bounds(&self) -> (f64, f64) {
        match self {
            Knob::Table(p) => p.tune.unwrap_or((f64::NAN, f64::NAN)),
            Knob::Fmu { bounds, .. } => *bounds,
        }
    }

    /// Its value in `c`, where it has one.
    pub(crate) fn value(&self, c: &ControllerParams) -> Option<f64> {
        match self {
            Knob::Table(p) => p.number(c),
            Knob::Fmu { start, .. } => Some(*start),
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
        let p = tunable().find(|t| t.key == key).ok_or_else(|| {
            let names: Vec<&str> = tunable().map(|t| t.key).collect();
            format!(
                "--params: `{key}` is not a tunable controller key; expected some of {} (or \
                 {FMU_PREFIX}NAME, a parameter of a controller FMU with min and max)",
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
