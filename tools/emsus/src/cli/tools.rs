//! The small commands: validate, clean, modes, fuzzy-surface and the magnet tools.

use std::path::Path;

use super::{MagnetCommand, SurfaceTable};
use emsus_controller::fuzzy;
use emsus_run::input::{self, InputError};

pub fn magnet(m: MagnetCommand) -> anyhow::Result<()> {
    let bad = |msg: String| anyhow::Error::from(InputError(format!("error: {msg}")));
    let text = match m {
        MagnetCommand::Field {
            csv,
            remanence_t,
            radius_mm,
            points,
        } => {
            if !(remanence_t.is_finite() && remanence_t > 0.0) {
                return Err(bad(format!(
                    "--remanence-t must be a positive number of tesla, got {remanence_t}"
                )));
            }
            let m = emsus_studies::magnet::array(remanence_t, radius_mm);
            let (small, _) = m.small;
            let (large, _) = m.large;
            if !(m.radius_m.is_finite() && m.radius_m > small && m.radius_m < large) {
                return Err(bad(format!(
                    "--radius-mm must lie between the layers' centre lines, {:.1} and {:.1} mm",
                    small * 1e3,
                    large * 1e3
                )));
            }
            if points < 2 {
                return Err(bad(format!("--points must be at least 2, got {points}")));
            }
            emsus_studies::magnet::field(&m, points, csv)
        }
        MagnetCommand::Force { csv, scenario } => {
            let params = match scenario {
                Some(path) => input::load(&path, &[], None)?.scenario.actuator,
                None => emsus_types::scenario::ActuatorParams::default(),
            };
            emsus_studies::magnet::force(&params, csv)
        }
        MagnetCommand::Orthogonal => emsus_studies::magnet::orthogonal_table(),
    };
    print!("{text}");
    Ok(())
}

pub fn clean() -> anyhow::Result<()> {
    let cleaned = emsus_supervisor::clean::clean_dead_runs();
    let mut dead = 0;
    for (prefix, c) in &cleaned {
        dead += c.dead_nodes;
        let left = emsus_supervisor::clean::resources_of(prefix);
        println!(
            "{prefix}: {} dead node(s) cleaned, {} alive, {} file(s) of processes gone removed, \
             {} file(s) left{}",
            c.dead_nodes,
            c.alive_nodes,
            c.removed_files,
            left.len(),
            c.failed
                .as_ref()
                .map_or(String::new(), |e| format!(" ({e})"))
        );
    }
    println!("{} run(s) seen, {dead} dead node(s) cleaned", cleaned.len());
    Ok(())
}

pub fn layout(json: bool) -> anyhow::Result<()> {
    if json {
        let doc = emsus_supervisor::protocol::document();
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    let types = emsus_types::layout::all();
    for t in &types {
        println!(
            "{} ({}): {} bytes, align {}",
            t.rust, t.type_name, t.size, t.align
        );
        for f in &t.fields {
            println!(
                "  {:>4} {:<20} {} ({} bytes)",
                f.offset, f.name, f.ty, f.size
            );
        }
    }
    let protocol = emsus_supervisor::protocol::protocol();
    println!("services (name, max buffer, publishers, subscribers):");
    if let Some(services) = protocol["services"].as_object() {
        for (key, s) in services {
            println!(
                "  {key:<16} {:<32} {:>5} {:>3} {:>3}",
                s["name"].as_str().unwrap_or_default(),
                s["max_buffer"],
                s["max_publishers"],
                s["max_subscribers"]
            );
        }
    }
    let inputs: Vec<String> = emsus_controller::fmu::MEASUREMENTS
        .iter()
        .map(|(name, unit, _)| format!("{name} ({unit})"))
        .collect();
    let (output, unit, _) = emsus_controller::fmu::COMMAND;
    println!(
        "a controller's quantities (a controller FMU's variables): {} -> {output} ({unit})",
        inputs.join(", ")
    );
    println!("the rest of the protocol (codes, waits, the drop hash, the replay format): --json");
    Ok(())
}

pub fn validate(path: &Path, set: &[String]) -> anyhow::Result<()> {
    let loaded = input::load(path, set, None)?;
    input::check_road(&loaded)?;
    emsus_supervisor::python::check_scripts(&loaded, None)?;
    emsus_supervisor::fmu::check_fmus(&loaded, None)?;
    let s = &loaded.scenario;
    println!(
        "ok: {} ({}: {} steps of {} s, road {}, controller {}, {} fault{})",
        path.display(),
        s.name,
        s.steps(),
        s.dt_s,
        s.road.kind.name(),
        s.controller.label(None),
        s.faults.len(),
        if s.faults.len() == 1 { "" } else { "s" }
    );
    Ok(())
}

pub fn fuzzy_surface(table: SurfaceTable, points: Option<&Path>, step: f64) -> anyhow::Result<()> {
    let rules = table.rules();
    let pts: Vec<(f64, f64)> = match points {
        Some(path) => read_points(path)?,
        None => {
            // Intervals along each axis of the universe [-3, 3]: 1 to MAX_INTERVALS.
            let n = (6.0 / step).round();
            if !(step.is_finite() && step > 0.0 && (1.0..=MAX_INTERVALS).contains(&n)) {
                return Err(InputError(format!(
                    "error: --step must be a number from {} to 6 (2 to {} points along each axis \
                     of [-3, 3]), got {step}",
                    6.0 / MAX_INTERVALS,
                    MAX_INTERVALS + 1.0
                ))
                .into());
            }
            let n = n as i64;
            let axis: Vec<f64> = (0..=n).map(|i| -3.0 + 6.0 * i as f64 / n as f64).collect();
            axis.iter()
                .flat_map(|&e| axis.iter().map(move |&ec| (e, ec)))
                .collect()
        }
    };
    let mut out = String::from("e,ec,u\n");
    for (e, ec) in pts {
        out.push_str(&format!(
            "{e:.6},{ec:.6},{:.6}\n",
            fuzzy::infer(rules, e, ec)
        ));
    }
    print!("{out}");
    Ok(())
}

/// The most intervals `fuzzy-surface --step` makes along each axis: 2001 x 2001 points.
const MAX_INTERVALS: f64 = 2000.0;

/// The largest points file `fuzzy-surface --points` reads (bytes): a million points and more.
const MAX_POINTS_BYTES: u64 = 64 << 20;

fn read_points(path: &Path) -> anyhow::Result<Vec<(f64, f64)>> {
    let text = emsus_types::load::read_text_file(path, MAX_POINTS_BYTES).map_err(|e| {
        InputError(format!(
            "error: cannot read points file {}: {e}",
            path.display()
        ))
    })?;
    let mut pts = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || (i == 0 && line.starts_with(|c: char| c.is_ascii_alphabetic())) {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Option<Vec<f64>> = fields
            .iter()
            .take(2)
            .map(|f| f.parse::<f64>().ok().filter(|x| x.is_finite()))
            .collect();
        match parsed {
            Some(v) if v.len() == 2 => pts.push((v[0], v[1])),
            _ => {
                return Err(InputError(format!(
                    "error: {}:{}: expected two finite numbers `e,ec`, found `{line}`",
                    path.display(),
                    i + 1
                ))
                .into());
            }
        }
    }
    Ok(pts)
}

pub fn modes(scenario: Option<&Path>) -> anyhow::Result<()> {
    let vehicle = match scenario {
        Some(path) => input::load(path, &[], None)?.scenario.vehicle,
        None => emsus_types::scenario::VehicleParams::default(),
    };
    println!("{:<12} {:>10}", "mode", "f (Hz)");
    for m in emsus_plant::natural_modes(&vehicle) {
        println!("{:<12} {:>10.3}", format!("{:?}", m.shape), m.frequency_hz);
    }
    Ok(())
}
