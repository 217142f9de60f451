//! `modelDescription.xml` of FMI 2.0 and FMI 3.0, as far as a co-simulation master needs it.

use std::fmt;

use crate::Error;

/// The FMI version of an FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Version {
    /// FMI 2.0.
    Fmi2,
    /// FMI 3.0.
    Fmi3,
}

impl fmt::Display for Version {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Version::Fmi2 => "2.0",
            Version::Fmi3 => "3.0",
        })
    }
}

/// A variable's causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// A parameter (its start value can be set before initialisation).
    Parameter,
    /// FMI 3: a parameter that sets the size of arrays.
    StructuralParameter,
    /// Calculated from parameters.
    CalculatedParameter,
    /// An input.
    Input,
    /// An output.
    Output,
    /// Internal.
    Local,
    /// The independent variable (time).
    Independent,
}

impl Causality {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "parameter" => Self::Parameter,
            "structuralParameter" => Self::StructuralParameter,
            "calculatedParameter" => Self::CalculatedParameter,
            "input" => Self::Input,
            "output" => Self::Output,
            "local" => Self::Local,
            "independent" => Self::Independent,
            _ => return None,
        })
    }

    /// Its name in the model description.
    pub fn name(self) -> &'static str {
        match self {
            Self::Parameter => "parameter",
            Self::StructuralParameter => "structuralParameter",
            Self::CalculatedParameter => "calculatedParameter",
            Self::Input => "input",
            Self::Output => "output",
            Self::Local => "local",
            Self::Independent => "independent",
        }
    }
}

/// The type of a variable, as far as emsus reads and writes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Type {
    /// FMI 2 `Real`, FMI 3 `Float64`.
    Float64,
    /// FMI 2 `Integer`, FMI 3 `Int32`.
    Int32,
    /// FMI 3 `UInt64` (the Reference FMUs' structural parameters).
    UInt64,
    /// `Boolean`.
    Boolean,
    /// Any other type (named), which emsus neither reads nor writes.
    Other(&'static str),
}

impl Type {
    /// Its name in the model description of `version`.
    pub fn name(self, version: Version) -> &'static str {
        match (self, version) {
            (Type::Float64, Version::Fmi2) => "Real",
            (Type::Float64, Version::Fmi3) => "Float64",
            (Type::Int32, Version::Fmi2) => "Integer",
            (Type::Int32, Version::Fmi3) => "Int32",
            (Type::UInt64, _) => "UInt64",
            (Type::Boolean, _) => "Boolean",
            (Type::Other(n), _) => n,
        }
    }
}

/// One model variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Its name.
    pub name: String,
    /// Its value reference.
    pub value_reference: u32,
    /// Its causality (default `local`).
    pub causality: Causality,
    /// Its variability as written (`continuous` if not).
    pub variability: String,
    /// Its type.
    pub ty: Type,
    /// Its start values (one for a scalar, the array's values in order for an array).
    pub start: Vec<f64>,
    /// Its unit, if it has one.
    pub unit: Option<String>,
    /// Its `min` and `max`, where given (numbers).
    pub min: Option<f64>,
    /// See `min`.
    pub max: Option<f64>,
    /// FMI 3 arrays: each dimension, a fixed size or the value reference of the structural
    /// parameter that sets it.
    pub dimensions: Vec<Dimension>,
}

/// One dimension of an FMI 3 array variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dimension {
    /// A fixed size.
    Fixed(u64),
    /// The size is the value of this structural parameter.
    Parameter(u32),
}

/// The co-simulation interface of an FMU.
#[derive(Debug, Clone, PartialEq)]
pub struct CoSimulation {
    /// The name of its shared library (without the platform's suffix).
    pub model_identifier: String,
    /// Whether only one instance may live in a process.
    pub only_once_per_process: bool,
}

/// The parts of `modelDescription.xml` emsus uses.
#[derive(Debug, Clone, PartialEq)]
pub struct Description {
    /// The FMI version.
    pub version: Version,
    /// The model's name.
    pub model_name: String,
    /// FMI 2 `guid`, FMI 3 `instantiationToken`.
    pub token: String,
    /// The co-simulation interface, if it has one.
    pub co_simulation: Option<CoSimulation>,
    /// Whether it has a model-exchange interface.
    pub model_exchange: bool,
    /// `DefaultExperiment`'s step size, if given.
    pub default_step: Option<f64>,
    /// `DefaultExperiment`'s stop time, if given.
    pub default_stop: Option<f64>,
    /// Every model variable, in file order.
    pub variables: Vec<Variable>,
}

const FMI2_TYPES: [&str; 5] = ["Real", "Integer", "Boolean", "String", "Enumeration"];
const FMI3_TYPES: [&str; 15] = [
    "Float64",
    "Float32",
    "Int8",
    "UInt8",
    "Int16",
    "UInt16",
    "Int32",
    "UInt32",
    "Int64",
    "UInt64",
    "Boolean",
    "String",
    "Binary",
    "Enumeration",
    "Clock",
];

impl Description {
    /// Parses the text of a `modelDescription.xml` (`file` names it in errors).
    pub fn parse(text: &str, file: &str) -> Result<Self, Error> {
        let bad = |what: String| Error::Description {
            file: file.to_string(),
            what,
        };
        let doc = roxmltree::Document::parse(text).map_err(|e| bad(format!("not XML: {e}")))?;
        let root = doc.root_element();
        if root.tag_name().name() != "fmiModelDescription" {
            return Err(bad(format!(
                "its root element is <{}>, not <fmiModelDescription>: not an FMI model description",
                root.tag_name().name()
            )));
        }
        let version = match root.attribute("fmiVersion") {
            Some(v) if v.starts_with("2.") => Version::Fmi2,
            Some(v) if v.starts_with("3.") => Version::Fmi3,
            Some(v) => {
                return Err(bad(format!(
                    "fmiVersion = \"{v}\": emsus reads FMI 2.0 and 3.0"
                )));
            }
            None => return Err(bad("<fmiModelDescription> has no fmiVersion".into())),
        };
        let token_key = match version {
            Version::Fmi2 => "guid",
            Version::Fmi3 => "instantiationToken",
        };
        let token = root
            .attribute(token_key)
            .ok_or_else(|| bad(format!("<fmiModelDescription> has no {token_key}")))?
            .to_string();
        let child = |name: &str| root.children().find(|n| n.has_tag_name(name));
        let co_simulation = match child("CoSimulation") {
            Some(cs) => Some(CoSimulation {
                model_identifier: cs
                    .attribute("modelIdentifier")
                    .filter(|id| is_identifier(id))
                    .ok_or_else(|| {
                        bad("<CoSimulation> has no modelIdentifier that names a file".into())
                    })?
                    .to_string(),
                only_once_per_process: cs.attribute("canBeInstantiatedOnlyOncePerProcess")
                    == Some("true"),
            }),
            None => None,
        };
        let experiment = child("DefaultExperiment");
        let number = |key: &str| {
            experiment
                .and_then(|e| e.attribute(key))
                .and_then(|v| v.parse::<f64>().ok())
        };
        let variables = match child("ModelVariables") {
            Some(vars) => vars
                .children()
                .filter(|n| n.is_element())
                .map(|n| variable(n, version, &bad))
                .collect::<Result<Vec<_>, _>>()?,
            None => Vec::new(),
        };
        Ok(Self {
            version,
            model_name: root.attribute("modelName").unwrap_or_default().to_string(),
            token,
            co_simulation,
            model_exchange: child("ModelExchange").is_some(),
            default_step: number("stepSize"),
            default_stop: number("stopTime"),
            variables,
        })
    }

    /// The variable named `name`.
    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The variable of value reference `vr` and type `ty`.
    pub fn by_reference(&self, vr: u32, ty: Type) -> Option<&Variable> {
        self.variables
            .iter()
            .find(|v| v.value_reference == vr && v.ty == ty)
    }

    /// The folder of the platform's binaries: `linux64` (FMI 2), `x86_64-linux` (FMI 3).
    pub fn platform_folder(&self) -> &'static str {
        match self.version {
            Version::Fmi2 => "linux64",
            Version::Fmi3 => "x86_64-linux",
        }
    }
}

/// Whether `id` can name a file in `binaries/` (no path separators, no `..`).
fn is_identifier(id: &str) -> bool {
    !id.is_empty()
        && id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
        && !id.contains("..")
}

fn variable(
    n: roxmltree::Node,
    version: Version,
    bad: &dyn Fn(String) -> Error,
) -> Result<Variable, Error> {
    let name = n
        .attribute("name")
        .ok_or_else(|| bad(format!("a <{}> has no name", n.tag_name().name())))?
        .to_string();
    let at = |what: &str| bad(format!("variable `{name}`: {what}"));
    let value_reference = n
        .attribute("valueReference")
        .and_then(|v| v.parse::<u32>().ok())
        .ok_or_else(|| at("has no valueReference that is a number"))?;
    let causality = match n.attribute("causality") {
        None => Causality::Local,
        Some(c) => Causality::parse(c).ok_or_else(|| at(&format!("causality \"{c}\"")))?,
    };
    // FMI 2: <ScalarVariable> holds one type element; FMI 3: the element is the type.
    let (typed, type_name) = match version {
        Version::Fmi2 => {
            if n.tag_name().name() != "ScalarVariable" {
                return Err(at(&format!(
                    "<{}> in FMI 2.0's <ModelVariables>",
                    n.tag_name().name()
                )));
            }
            let t = n
                .children()
                .find(|c| c.is_element())
                .ok_or_else(|| at("<ScalarVariable> has no type element"))?;
            (t, t.tag_name().name())
        }
        Version::Fmi3 => (n, n.tag_name().name()),
    };
    let known: &[&'static str] = match version {
        Version::Fmi2 => &FMI2_TYPES,
        Version::Fmi3 => &FMI3_TYPES,
    };
    let ty = match (type_name, version) {
        ("Real", Version::Fmi2) | ("Float64", Version::Fmi3) => Type::Float64,
        ("Integer", Version::Fmi2) | ("Int32", Version::Fmi3) => Type::Int32,
        ("UInt64", Version::Fmi3) => Type::UInt64,
        ("Boolean", _) => Type::Boolean,
        (other, _) => Type::Other(
            known
                .iter()
                .find(|k| **k == other)
                .ok_or_else(|| at(&format!("unknown type <{other}>")))?,
        ),
    };
    let start = match typed.attribute("start") {
        None => Vec::new(),
        Some(s) if ty == Type::Boolean => s
            .split_whitespace()
            .map(|b| match b {
                "true" | "1" => Ok(1.0),
                "false" | "0" => Ok(0.0),
                _ => Err(at(&format!("start \"{s}\" is not a Boolean"))),
            })
            .collect::<Result<_, _>>()?,
        Some(_) if matches!(ty, Type::Other(_)) => Vec::new(),
        Some(s) => s
            .split_whitespace()
            .map(|x| x.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| at(&format!("start \"{s}\" is not a number")))?,
    };
    let dimensions = typed
        .children()
        .filter(|c| c.has_tag_name("Dimension"))
        .map(|d| {
            if let Some(s) = d.attribute("start").and_then(|s| s.parse().ok()) {
                Ok(Dimension::Fixed(s))
            } else if let Some(vr) = d.attribute("valueReference").and_then(|s| s.parse().ok()) {
                Ok(Dimension::Parameter(vr))
            } else {
                Err(at("a <Dimension> has neither start nor valueReference"))
            }
        })
        .collect::<Result<_, _>>()?;
    Ok(Variable {
        name,
        value_reference,
        causality,
        variability: n
            .attribute("variability")
            .unwrap_or("continuous")
            .to_string(),
        ty,
        start,
        unit: typed.attribute("unit").map(str::to_string),
        min: typed.attribute("min").and_then(|x| x.parse().ok()),
        max: typed.attribute("max").and_then(|x| x.parse().ok()),
        dimensions,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_fmi2_description_gives_its_variables() {
        let xml = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{g}">
  <CoSimulation modelIdentifier="M"/>
  <DefaultExperiment stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="3" causality="input"><Real start="1.5" unit="m"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="4" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="s" valueReference="0" causality="parameter" variability="fixed"><String start="x"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;
        let d = Description::parse(xml, "m.fmu").expect("parses");
        assert_eq!(d.version, Version::Fmi2);
        assert_eq!(d.token, "{g}");
        assert_eq!(d.default_step, Some(0.001));
        let u = d.variable("u").expect("u");
        assert_eq!(
            (u.value_reference, u.causality, u.ty, u.start.as_slice()),
            (3, Causality::Input, Type::Float64, &[1.5][..])
        );
        assert_eq!(u.unit.as_deref(), Some("m"));
        assert_eq!(d.variable("s").map(|v| v.ty), Some(Type::Other("String")));
        assert!(!d.model_exchange);
    }

    #[test]
    fn what_is_not_fmi_is_refused_naming_the_file() {
        for (xml, says) in [
            ("not xml <", "not XML"),
            ("<html/>", "not an FMI model description"),
            (
                r#"<fmiModelDescription fmiVersion="1.0" guid="g"/>"#,
                "emsus reads FMI 2.0 and 3.0",
            ),
            (
                r#"<fmiModelDescription fmiVersion="2.0" guid="g"><CoSimulation modelIdentifier="../x"/></fmiModelDescription>"#,
                "modelIdentifier",
            ),
        ] {
            let e = Description::parse(xml, "c.fmu").expect_err(xml).to_string();
            assert!(e.contains("c.fmu") && e.contains(says), "{e}");
        }
    }
}
