//! Which FMU variable is which of emsus's quantities, and the FMU's parameters, checked against
//! its model description.

use std::collections::HashMap;

use emsus_fmi_import::{Causality, Dimension, Fmu, Type, Variable, Version};
use emsus_types::scenario::ControllerParams;

use super::{COMMAND, MEASUREMENTS};

/// Where an emsus quantity is in the FMU: a variable, and the element of an array (0 for a
/// scalar).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Slot {
    pub(super) vr: u32,
    pub(super) element: usize,
    pub(super) len: usize,
}

/// A parameter's value as the FMU's type takes it.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Value {
    Float64(Vec<f64>),
    Int32(i32),
    UInt64(u64),
}

/// A controller FMU checked against the scenario: every variable found, of the right causality
/// and type, every parameter of the FMU's type.
#[derive(Debug, Clone)]
pub struct Binding {
    /// The FMU.
    pub fmu: Fmu,
    /// Each input variable of the FMU: its value reference and start values, and which
    /// measurement goes into which element.
    pub(super) inputs: Vec<Input>,
    pub(super) output: Slot,
    pub(super) structural: Vec<(u32, u64)>,
    pub(super) parameters: Vec<(u32, Value)>,
}

/// An input variable of the FMU: its value reference, its start values, and which measurement
/// (index in [`MEASUREMENTS`]) goes into which element.
pub(super) type Input = (u32, Vec<f64>, Vec<(usize, usize)>);

/// A problem of a controller FMU: the scenario key, what is wrong.
pub type Problem = (String, String);

/// `word` with its indefinite article.
fn article(word: &str) -> String {
    match word.starts_with(['a', 'e', 'i', 'o', 'u']) {
        true => format!("an {word}"),
        false => format!("a {word}"),
    }
}

/// `NAME` or `NAME[i]` (1-based, as Modelica and Simulink count).
fn element(s: &str) -> Result<(&str, Option<usize>), String> {
    let Some(open) = s.find('[') else {
        return Ok((s, None));
    };
    let i = s[open..]
        .strip_prefix('[')
        .and_then(|r| r.strip_suffix(']'))
        .and_then(|i| i.parse::<usize>().ok())
        .filter(|&i| i >= 1)
        .ok_or_else(|| format!("`{s}` is not NAME or NAME[i] with i from 1"))?;
    Ok((&s[..open], Some(i - 1)))
}

/// The number of values of `v`, its dimensions sized by `sizes` (the structural parameters): 1
/// for a scalar (the product of no dimensions).
fn size_of(v: &Variable, sizes: &HashMap<u32, u64>) -> usize {
    v.dimensions
        .iter()
        .map(|d| match d {
            Dimension::Fixed(n) => *n as usize,
            Dimension::Parameter(vr) => sizes.get(vr).copied().unwrap_or(0) as usize,
        })
        .product()
}

/// Checks the FMU of `p` (at scenario key `at`, `controller` or `controller.FL`) against its
/// model description, and what the scenario says of its variables and parameters.
pub fn bind(p: &ControllerParams, at: &str) -> Result<Binding, Vec<Problem>> {
    let key = |k: &str| format!("{at}.{k}");
    let path = p.fmu.clone().unwrap_or_default();
    let fmu = Fmu::open(&path).map_err(|e| vec![(key("fmu"), e.to_string())])?;
    fmu.binary_entry()
        .map_err(|e| vec![(key("fmu"), e.to_string())])?;
    let d = &fmu.description;
    let shown = path.display();
    let mut problems = Vec::new();
    let mut problem = |k: String, m: String| problems.push((k, m));
    // Parameters first: the structural ones size the arrays.
    let mut sizes: HashMap<u32, u64> = d
        .variables
        .iter()
        .filter(|v| v.causality == Causality::StructuralParameter)
        .map(|v| {
            (
                v.value_reference,
                v.start.first().copied().unwrap_or(0.0) as u64,
            )
        })
        .collect();
    let (mut structural, mut parameters) = (Vec::new(), Vec::new());
    let given = p.parameters.clone().unwrap_or_default();
    let mut ordered: Vec<(&String, &toml::Value)> = given.iter().collect();
    // Structural parameters before the arrays they size.
    ordered.sort_by_key(|(name, _)| {
        d.variable(name)
            .is_none_or(|v| v.causality != Causality::StructuralParameter)
    });
    for (name, value) in ordered {
        let k = key(&format!("parameters.{name}"));
        let Some(v) = d.variable(name) else {
            problem(k, format!("{shown} has no variable `{name}`"));
            continue;
        };
        if !matches!(
            v.causality,
            Causality::Parameter | Causality::StructuralParameter
        ) || !matches!(v.variability.as_str(), "fixed" | "tunable")
        {
            problem(
                k,
                format!(
                    "`{name}` in {shown} is {} ({}), not a fixed or tunable parameter",
                    article(v.causality.name()),
                    v.variability
                ),
            );
            continue;
        }
        match parameter(v, value, &sizes) {
            Ok(Value::UInt64(n)) if v.causality == Causality::StructuralParameter => {
                sizes.insert(v.value_reference, n);
                structural.push((v.value_reference, n));
            }
            Ok(x) => parameters.push((v.value_reference, x)),
            Err(m) => problem(k, format!("`{name}` in {shown}: {m}")),
        }
    }
    let variables = p.variables.clone().unwrap_or_default();
    let known: Vec<&str> = MEASUREMENTS
        .iter()
        .map(|m| m.0)
        .chain([COMMAND.0])
        .collect();
    for k in variables.keys().filter(|k| !known.contains(&k.as_str())) {
        problem(
            key(&format!("variables.{k}")),
            format!(
                "is not one of emsus's controller quantities; expected one of {}",
                known.join(", ")
            ),
        );
    }
    // Where each quantity goes: the named variable, of the wanted causality and type.
    let mut find = |q: &str, causality: Causality| -> Option<(Slot, bool)> {
        let explicit = variables.get(q);
        let target = explicit.map_or(q, String::as_str);
        let k = key(&format!("variables.{q}"));
        let (name, index) = match element(target) {
            Ok(x) => x,
            Err(m) => {
                problem(k, m);
                return None;
            }
        };
        let Some(v) = d.variable(name) else {
            if explicit.is_some() || causality == Causality::Output {
                let k = if explicit.is_some() { k } else { key("fmu") };
                problem(
                    k,
                    format!(
                        "{shown} has no variable `{name}` (for {q}; map another with \
                         [{at}.variables] {q} = \"NAME\")"
                    ),
                );
            }
            return None;
        };
        if v.causality != causality || v.ty != Type::Float64 {
            problem(
                k,
                format!(
                    "`{name}` in {shown} is {} of type {}; {q} needs {} of type {}",
                    article(v.causality.name()),
                    v.ty.name(d.version),
                    article(causality.name()),
                    Type::Float64.name(d.version)
                ),
            );
            return None;
        }
        let len = size_of(v, &sizes);
        let element = index.unwrap_or(0);
        if (index.is_some() && v.dimensions.is_empty()) || element >= len {
            problem(
                k,
                format!("`{name}` in {shown} has {len} element(s); `{target}` is not one"),
            );
            return None;
        }
        Some((
            Slot {
                vr: v.value_reference,
                element,
                len,
            },
            explicit.is_some(),
        ))
    };
    let fed: Vec<(usize, Slot)> = MEASUREMENTS
        .iter()
        .enumerate()
        .filter_map(|(i, m)| find(m.0, Causality::Input).map(|(s, _)| (i, s)))
        .collect();
    let output = find(COMMAND.0, Causality::Output).map(|(s, _)| s);
    // Every input of the FMU is fed, each element of an array.
    let mut inputs = Vec::new();
    for v in d
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Input)
    {
        let len = size_of(v, &sizes);
        let mine: Vec<(usize, usize)> = fed
            .iter()
            .filter(|(_, s)| s.vr == v.value_reference)
            .map(|(m, s)| (*m, s.element))
            .collect();
        let missing: Vec<String> = (0..len)
            .filter(|e| !mine.iter().any(|(_, got)| got == e))
            .map(|e| match v.dimensions.is_empty() {
                true => format!("`{}`", v.name),
                false => format!("`{}[{}]`", v.name, e + 1),
            })
            .collect();
        if !missing.is_empty() || v.ty != Type::Float64 {
            problem(
                key("variables"),
                format!(
                    "the input {} of {shown} ({}) is fed by none of emsus's quantities; map one \
                     of {} to it in [{at}.variables]",
                    missing.join(", "),
                    v.ty.name(d.version),
                    known[..MEASUREMENTS.len()].join(", ")
                ),
            );
        }
        let mut start = v.start.clone();
        start.resize(len, 0.0);
        inputs.push((v.value_reference, start, mine));
    }
    match (problems.is_empty(), output) {
        (true, Some(output)) => Ok(Binding {
            fmu,
            inputs,
            output,
            structural,
            parameters,
        }),
        _ => Err(problems),
    }
}

/// `value` as the type of parameter `v` takes it.
fn parameter(
    v: &Variable,
    value: &toml::Value,
    sizes: &HashMap<u32, u64>,
) -> Result<Value, String> {
    let number = |x: &toml::Value| match x {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    match v.ty {
        Type::Float64 => {
            let mut flat = Vec::new();
            fn walk(x: &toml::Value, out: &mut Vec<toml::Value>) {
                match x {
                    toml::Value::Array(a) => a.iter().for_each(|y| walk(y, out)),
                    y => out.push(y.clone()),
                }
            }
            walk(value, &mut flat);
            let xs: Option<Vec<f64>> = flat.iter().map(number).collect();
            let xs = xs.ok_or("expected a number (or an array of numbers)")?;
            let want = size_of(v, sizes);
            if xs.len() != want {
                return Err(format!(
                    "expected {want} number(s) (row by row), got {}",
                    xs.len()
                ));
            }
            Ok(Value::Float64(xs))
        }
        Type::Int32 => value
            .as_integer()
            .and_then(|i| i32::try_from(i).ok())
            .map(Value::Int32)
            .ok_or_else(|| "expected an integer (Int32)".into()),
        Type::UInt64 => value
            .as_integer()
            .and_then(|i| u64::try_from(i).ok())
            .map(Value::UInt64)
            .ok_or_else(|| "expected a whole number >= 0 (UInt64)".into()),
        t => Err(format!(
            "emsus sets parameters of type {}, {} and {}, not {}",
            Type::Float64.name(Version::Fmi3),
            Type::Int32.name(Version::Fmi3),
            Type::UInt64.name(Version::Fmi3),
            t.name(Version::Fmi3)
        )),
    }
}
