//! The car's `modelDescription.xml`, FMI 2.0 and FMI 3.0.

use std::fmt::Write as _;

use emsus_types::Scenario;

use crate::{Causality, MODEL_IDENTIFIER, Source, Variable, parameter_value, variables};

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The FMI 2.0 `modelDescription.xml` of the car of `s` (with its controllers baked in, when
/// `with_controller`).
pub fn model_description(s: &Scenario, with_controller: bool, guid: &str, version: &str) -> String {
    let vars = variables(with_controller);
    let mut x = String::new();
    let _ = writeln!(x, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(
        x,
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"{}\" guid=\"{guid}\" \
         description=\"{}\" generationTool=\"emsus {version}\" \
         variableNamingConvention=\"structured\" numberOfEventIndicators=\"0\">",
        xml_escape(&format!("emsus car: {}", s.name)),
        xml_escape(&about(s, with_controller)),
    );
    let _ = writeln!(
        x,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" \
         canHandleVariableCommunicationStepSize=\"false\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"true\" \
         canGetAndSetFMUstate=\"false\" canSerializeFMUstate=\"false\"/>"
    );
    let _ = writeln!(x, "  <UnitDefinitions>");
    for u in units(&vars) {
        let _ = writeln!(x, "    <Unit name=\"{}\"/>", xml_escape(u));
    }
    let _ = writeln!(x, "  </UnitDefinitions>");
    let _ = writeln!(
        x,
        "  <DefaultExperiment startTime=\"0\" stopTime=\"{}\" stepSize=\"{}\"/>",
        s.steps() as f64 * s.dt_s,
        s.dt_s
    );
    let _ = writeln!(x, "  <ModelVariables>");
    for v in &vars {
        let (causality, variability, initial) = match v.causality {
            Causality::Output => ("output", "continuous", ""),
            Causality::Input => ("input", "continuous", ""),
            Causality::Parameter => ("parameter", "fixed", " initial=\"exact\""),
        };
        let unit = if v.unit.is_empty() {
            String::new()
        } else {
            format!(" unit=\"{}\"", xml_escape(v.unit))
        };
        let _ = writeln!(
            x,
            "    <ScalarVariable name=\"{}\" valueReference=\"{}\" causality=\"{causality}\" \
             variability=\"{variability}\"{initial} description=\"{}\">",
            xml_escape(&v.name),
            v.vr,
            xml_escape(&v.description)
        );
        let element = match (v.causality, v.source) {
            (_, Source::Seed) => format!("<Integer start=\"{}\"/>", s.seed),
            (Causality::Input, _) => format!("<Real{unit} start=\"0\"/>"),
            (Causality::Parameter, src) => format!(
                "<Real{unit} start=\"{:?}\"/>",
                parameter_value(s, src).unwrap_or(0.0)
            ),
            _ => format!("<Real{unit}/>"),
        };
        let _ = writeln!(x, "      {element}\n    </ScalarVariable>");
    }
    let _ = writeln!(x, "  </ModelVariables>\n  <ModelStructure>\n    <Outputs>");
    let outputs: Vec<&Variable> = vars
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .collect();
    // Indices are 1-based positions in ModelVariables; no output depends on an input of the
    // same instant.
    for v in &outputs {
        let _ = writeln!(
            x,
            "      <Unknown index=\"{}\" dependencies=\"\"/>",
            v.vr + 1
        );
    }
    let _ = writeln!(x, "    </Outputs>\n    <InitialUnknowns>");
    for v in &outputs {
        let _ = writeln!(
            x,
            "      <Unknown index=\"{}\" dependencies=\"\"/>",
            v.vr + 1
        );
    }
    let _ = writeln!(
        x,
        "    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>"
    );
    x
}

/// What the model description says the car is.
fn about(s: &Scenario, with_controller: bool) -> String {
    format!(
        "The 7-DOF car of emsus with four electromagnetic actuators on scenario {} ({} km/h, \
         road {:?}), stepped at {} s {}",
        s.name,
        s.speed_kmh,
        s.road.kind,
        s.dt_s,
        if with_controller {
            format!("with its {} controllers", s.controller.label(None))
        } else {
            "by the four current commands".to_string()
        }
    )
}

/// The units of `vars`, each once.
fn units(vars: &[Variable]) -> Vec<&'static str> {
    let mut units: Vec<&str> = vars
        .iter()
        .map(|v| v.unit)
        .filter(|u| !u.is_empty())
        .collect();
    units.sort_unstable();
    units.dedup();
    units
}

/// The value reference of the FMI 3 independent variable `time` (after every other).
pub fn time_reference(with_controller: bool) -> u32 {
    variables(with_controller).len() as u32
}

/// The FMI 3.0 `modelDescription.xml` of the car of `s` (with its controllers baked in, when
/// `with_controller`): the FMI 2.0 one's variables, value references and start values, as
/// `Float64` (the seed `UInt64`), with the independent variable `time`.
pub fn model_description3(
    s: &Scenario,
    with_controller: bool,
    token: &str,
    version: &str,
) -> String {
    let vars = variables(with_controller);
    let mut x = String::new();
    let _ = writeln!(x, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(
        x,
        "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"{}\" instantiationToken=\"{token}\" \
         description=\"{}\" generationTool=\"emsus {version}\" \
         variableNamingConvention=\"structured\">",
        xml_escape(&format!("emsus car: {}", s.name)),
        xml_escape(&about(s, with_controller)),
    );
    let _ = writeln!(
        x,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" \
         canHandleVariableCommunicationStepSize=\"false\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUState=\"false\" \
         canSerializeFMUState=\"false\" fixedInternalStepSize=\"{}\" hasEventMode=\"false\"/>",
        s.dt_s
    );
    let _ = writeln!(x, "  <UnitDefinitions>");
    for u in units(&vars) {
        let _ = writeln!(x, "    <Unit name=\"{}\"/>", xml_escape(u));
    }
    let _ = writeln!(x, "  </UnitDefinitions>");
    let _ = writeln!(
        x,
        "  <DefaultExperiment startTime=\"0\" stopTime=\"{}\" stepSize=\"{}\"/>",
        s.steps() as f64 * s.dt_s,
        s.dt_s
    );
    let _ = writeln!(x, "  <ModelVariables>");
    let _ = writeln!(
        x,
        "    <Float64 name=\"time\" valueReference=\"{}\" causality=\"independent\" \
         variability=\"continuous\" description=\"Simulation time\"/>",
        vars.len()
    );
    for v in &vars {
        let unit = if v.unit.is_empty() {
            String::new()
        } else {
            format!(" unit=\"{}\"", xml_escape(v.unit))
        };
        let (element, attributes) = match (v.causality, v.source) {
            (_, Source::Seed) => (
                "UInt64",
                format!(
                    "causality=\"parameter\" variability=\"fixed\" start=\"{}\"",
                    s.seed
                ),
            ),
            (Causality::Input, _) => (
                "Float64",
                format!("causality=\"input\" variability=\"continuous\"{unit} start=\"0\""),
            ),
            (Causality::Parameter, src) => (
                "Float64",
                format!(
                    "causality=\"parameter\" variability=\"fixed\"{unit} start=\"{:?}\"",
                    parameter_value(s, src).unwrap_or(0.0)
                ),
            ),
            (Causality::Output, _) => (
                "Float64",
                format!("causality=\"output\" variability=\"continuous\"{unit}"),
            ),
        };
        let _ = writeln!(
            x,
            "    <{element} name=\"{}\" valueReference=\"{}\" {attributes} description=\"{}\"/>",
            xml_escape(&v.name),
            v.vr,
            xml_escape(&v.description)
        );
    }
    let _ = writeln!(x, "  </ModelVariables>\n  <ModelStructure>");
    let outputs: Vec<&Variable> = vars
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .collect();
    // No output depends on an input of the same instant.
    for kind in ["Output", "InitialUnknown"] {
        for v in &outputs {
            let _ = writeln!(
                x,
                "    <{kind} valueReference=\"{}\" dependencies=\"\"/>",
                v.vr
            );
        }
    }
    let _ = writeln!(x, "  </ModelStructure>\n</fmiModelDescription>");
    x
}
