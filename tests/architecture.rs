//! The layers of docs/architecture.md, checked on the crates' manifests: each crate depends only
//! on the emsus crates below it, the models never on the transport, nothing on the binary, and the
//! role adapters stay thin. The compiler then keeps every import inside these edges.

mod support;

use std::collections::BTreeMap;

use support::root;

/// Every workspace crate by its folder, with the emsus crates it may depend on.
const LAYERS: [(&str, &[&str]); 19] = [
    (
        "tools/python/core",
        &["emsus-types", "emsus-road", "emsus-run", "emsus-car"],
    ),
    ("math", &[]),
    ("fmi/import", &[]),
    ("fmi/reference-fmus", &[]),
    ("shared/types", &[]),
    ("shared/bus", &["emsus-types"]),
    ("processes/road", &["emsus-types", "emsus-math"]),
    ("processes/plant", &["emsus-types", "emsus-math"]),
    (
        "processes/controller",
        &["emsus-types", "emsus-math", "emsus-fmi-import"],
    ),
    ("processes/actuator", &["emsus-types", "emsus-math"]),
    (
        "processes/sensor",
        &["emsus-types", "emsus-math", "emsus-road"],
    ),
    ("processes/logger", &["emsus-types", "emsus-math"]),
    (
        "processes/roles",
        &[
            "emsus-types",
            "emsus-bus",
            "emsus-road",
            "emsus-plant",
            "emsus-controller",
            "emsus-actuator",
            "emsus-sensor",
            "emsus-logger",
        ],
    ),
    (
        "fmi/car",
        &[
            "emsus-types",
            "emsus-road",
            "emsus-plant",
            "emsus-actuator",
            "emsus-controller",
        ],
    ),
    ("fmi/car-fmu", &["emsus-types", "emsus-road", "emsus-car"]),
    (
        "tools/run",
        &[
            "emsus-types",
            "emsus-math",
            "emsus-road",
            "emsus-plant",
            "emsus-controller",
            "emsus-actuator",
            "emsus-sensor",
            "emsus-logger",
        ],
    ),
    (
        "tools/supervisor",
        &[
            "emsus-types",
            "emsus-bus",
            "emsus-road",
            "emsus-plant",
            "emsus-controller",
            "emsus-actuator",
            "emsus-logger",
            "emsus-roles",
            "emsus-run",
        ],
    ),
    (
        "tools/studies",
        &[
            "emsus-types",
            "emsus-math",
            "emsus-road",
            "emsus-plant",
            "emsus-controller",
            "emsus-actuator",
            "emsus-sensor",
            "emsus-logger",
            "emsus-run",
            "emsus-supervisor",
        ],
    ),
    (
        "tools/emsus",
        &[
            "emsus-types",
            "emsus-bus",
            "emsus-math",
            "emsus-road",
            "emsus-plant",
            "emsus-controller",
            "emsus-actuator",
            "emsus-logger",
            "emsus-roles",
            "emsus-run",
            "emsus-supervisor",
            "emsus-studies",
            "emsus-car",
        ],
    ),
];

/// The `[dependencies]` of a crate's manifest, by name.
fn dependencies(dir: &str) -> BTreeMap<String, toml::Value> {
    let path = root().join(dir).join("Cargo.toml");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let manifest: toml::Table = text
        .parse()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    manifest
        .get("dependencies")
        .and_then(|d| d.as_table())
        .map(|t| t.clone().into_iter().collect())
        .unwrap_or_default()
}

/// The workspace's members, from the root manifest.
fn members() -> Vec<String> {
    let text = std::fs::read_to_string(root().join("Cargo.toml")).expect("Cargo.toml reads");
    let manifest: toml::Table = text.parse().expect("Cargo.toml parses");
    manifest["workspace"]["members"]
        .as_array()
        .expect("members")
        .iter()
        .filter_map(|m| m.as_str().map(str::to_string))
        .collect()
}

#[test]
fn every_crate_depends_only_on_the_layers_below_it() {
    let layers: BTreeMap<&str, &[&str]> = LAYERS.into_iter().collect();
    let mut wrong = Vec::new();
    for member in members() {
        let allowed = layers
            .get(member.as_str())
            .unwrap_or_else(|| panic!("{member} is not in the layer table of this test"));
        for name in dependencies(&member).into_keys() {
            if name.starts_with("emsus-") && !allowed.contains(&name.as_str()) {
                wrong.push(format!("{member} depends on {name}"));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "dependencies across the layers:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn no_model_crate_brings_the_transport() {
    for dir in [
        "shared/types",
        "processes/road",
        "processes/plant",
        "processes/controller",
        "processes/actuator",
        "processes/sensor",
        "processes/logger",
        "tools/run",
    ] {
        let deps = dependencies(dir);
        for banned in ["iceoryx2", "iceoryx2-cal", "emsus-bus"] {
            assert!(!deps.contains_key(banned), "{dir} depends on {banned}");
        }
    }
    // What the samples' derive needs, and no more.
    let types = dependencies("shared/types");
    let iceoryx: Vec<&String> = types.keys().filter(|k| k.starts_with("iceoryx2")).collect();
    assert_eq!(
        iceoryx,
        ["iceoryx2-bb-derive-macros", "iceoryx2-bb-elementary-traits"]
    );
}

#[test]
fn only_the_logger_depends_on_rerun() {
    for member in members() {
        let has = dependencies(&member).contains_key("rerun");
        assert_eq!(has, member == "processes/logger", "{member}");
    }
}

#[test]
fn every_role_adapter_is_at_most_120_lines() {
    let dir = root().join("processes/roles/src");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).expect("roles/src") {
        let path = entry.expect("an entry").path();
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if [
            "road.rs",
            "plant.rs",
            "controller.rs",
            "actuator.rs",
            "logger.rs",
        ]
        .contains(&name.as_str())
        {
            seen += 1;
            let lines = std::fs::read_to_string(&path)
                .expect("reads")
                .lines()
                .count();
            assert!(lines <= 120, "{name} has {lines} lines");
        }
    }
    assert_eq!(seen, 5, "the five role adapters");
}

#[test]
fn no_source_file_outside_tests_is_over_500_lines() {
    let mut long = Vec::new();
    let mut stack = vec![
        root().join("shared"),
        root().join("processes"),
        root().join("tools"),
        root().join("math"),
    ];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).expect("a folder reads") {
            let path = entry.expect("an entry").path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let text = std::fs::read_to_string(&path).expect("reads");
                // A file's unit tests do not count.
                let code = text
                    .split("\n#[cfg(test)]\nmod tests")
                    .next()
                    .unwrap_or_default();
                let n = code.lines().count();
                if n > 500 {
                    long.push(format!("{} ({n} lines)", path.display()));
                }
            }
        }
    }
    assert!(
        long.is_empty(),
        "files over 500 lines:\n{}",
        long.join("\n")
    );
}
