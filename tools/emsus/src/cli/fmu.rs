//! `emsus fmu export SCENARIO --out car.fmu`: the car of a scenario (its road, the plant and the
//! four actuators) as an FMI 2.0 or 3.0 co-simulation FMU for Linux x86_64, whose binary is emsus's own
//! model code (the `emsus-car-fmu` library built beside the emsus binary).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use emsus_run::input::InputError;

/// `emsus fmu ...`.
#[derive(Debug, clap::Subcommand)]
pub enum FmuCommand {
    /// Export the car of a scenario (road, plant, actuators; inputs: the four current commands)
    /// as an FMI 2.0 or 3.0 co-simulation FMU for Linux x86_64.
    Export(ExportArgs),
    /// Instantiate and initialise the FMU of a controller table once, then free it (the check
    /// `emsus run` makes of a controller FMU, in a process of its own).
    #[command(hide = true)]
    Probe {
        /// The controller table (TOML).
        #[arg(long)]
        controller: PathBuf,
        /// Where to unpack the FMU.
        #[arg(long)]
        unpack: PathBuf,
    },
}

/// What to export.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The scenario file.
    pub scenario: PathBuf,
    /// The FMU to write (`.fmu`).
    #[arg(long)]
    pub out: PathBuf,
    /// The FMI version: 2 or 3.
    #[arg(long, default_value_t = 2)]
    pub fmi: u8,
    /// Bake the scenario's built-in controllers in: the FMU is the whole active car, with no
    /// inputs.
    #[arg(long)]
    pub with_controller: bool,
    /// Override a key before validation, e.g. `--set seed=3`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// The environment variable naming the car FMU's shared library (default: beside the binary).
const LIBRARY_VAR: &str = "EMSUS_CAR_FMU_LIBRARY";

/// Where the car FMU's shared library is: `EMSUS_CAR_FMU_LIBRARY`, else beside this binary.
fn library() -> anyhow::Result<PathBuf> {
    if let Some(p) = std::env::var_os(LIBRARY_VAR) {
        return Ok(PathBuf::from(p));
    }
    let exe = std::env::current_exe().context("cannot find the emsus binary")?;
    let beside = exe
        .parent()
        .map(|d| d.join("libemsus_car_fmu.so"))
        .unwrap_or_default();
    if beside.is_file() {
        return Ok(beside);
    }
    anyhow::bail!(
        "the car FMU's library is not at {} (build it with `cargo build --release`, which builds \
         it beside emsus, or name it with {LIBRARY_VAR})",
        beside.display()
    )
}

/// A GUID for the FMU from the scenario's fingerprint, whether its controllers are in, and
/// emsus's version.
fn guid(s: &emsus_types::Scenario, with_controller: bool) -> String {
    let a = s.fingerprint(None) ^ u64::from(with_controller);
    let b = emsus_types::scenario::fnv1a(
        &[env!("CARGO_PKG_VERSION").as_bytes(), &a.to_le_bytes()].concat(),
    );
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

/// Runs `emsus fmu ...`.
pub fn run(c: &FmuCommand) -> anyhow::Result<()> {
    match c {
        FmuCommand::Export(a) => export(a),
        FmuCommand::Probe { controller, unpack } => {
            emsus_supervisor::fmu::probe(controller, unpack)
        }
    }
}

fn export(a: &ExportArgs) -> anyhow::Result<()> {
    if a.fmi != 2 && a.fmi != 3 {
        return Err(InputError(format!(
            "error: --fmi {}: emsus exports FMI 2.0 (--fmi 2) and FMI 3.0 (--fmi 3) co-simulation \
             FMUs",
            a.fmi
        ))
        .into());
    }
    let loaded = emsus_run::input::load(&a.scenario, &a.set, None)?;
    emsus_run::input::check_road(&loaded)?;
    let mut s = loaded.scenario.clone();
    if !a.with_controller {
        // The controller is the importer's: the FMU's scenario has none.
        s.controller = Default::default();
    }
    let mut profile = None;
    if let Some(file) = s.road.file.take() {
        let text =
            std::fs::read(&file).with_context(|| format!("cannot read {}", file.display()))?;
        profile = Some(text);
        s.road.file = Some(PathBuf::from("profile.csv"));
    }
    if a.with_controller {
        // Built here once, so that a controller the FMU cannot run is refused now, by name.
        let road = emsus_run::input::road(&loaded)?;
        emsus_car::baked_controllers(&loaded.scenario, &road).map_err(|e| {
            InputError(format!(
                "error: --with-controller: {}: {e}; an FMU bakes in built-in controllers only",
                a.scenario.display()
            ))
        })?;
    }
    let toml = toml::to_string(&s).context("cannot write the scenario as TOML")?;
    let guid = guid(&s, a.with_controller);
    let version = env!("CARGO_PKG_VERSION");
    let (description, platform) = match a.fmi {
        3 => (
            emsus_car::model_description3(&s, a.with_controller, &guid, version),
            "x86_64-linux",
        ),
        _ => (
            emsus_car::model_description(&s, a.with_controller, &guid, version),
            "linux64",
        ),
    };
    let lib = library()?;
    let binary = std::fs::read(&lib).with_context(|| format!("cannot read {}", lib.display()))?;
    let mut files: Vec<(String, Vec<u8>)> = vec![
        ("modelDescription.xml".into(), description.into_bytes()),
        (
            format!("binaries/{platform}/{}.so", emsus_car::MODEL_IDENTIFIER),
            binary,
        ),
        ("resources/scenario.toml".into(), toml.into_bytes()),
        ("resources/guid".into(), format!("{guid}\n").into_bytes()),
    ];
    if let Some(p) = profile {
        files.push(("resources/profile.csv".into(), p));
    }
    if a.with_controller {
        files.push(("resources/with-controller".into(), b"\n".to_vec()));
    }
    write_zip(&a.out, &files)?;
    println!(
        "wrote {} (FMI {}.0 co-simulation, {platform}; {} steps of {} s; {})",
        a.out.display(),
        a.fmi,
        s.steps(),
        s.dt_s,
        if a.with_controller {
            format!(
                "its {} controllers baked in, no inputs",
                s.controller.label(None)
            )
        } else {
            "inputs current_command_fl .. _rr in A".to_string()
        }
    );
    Ok(())
}

/// Writes `files` into the zip `out`, whole or not at all.
fn write_zip(out: &Path, files: &[(String, Vec<u8>)]) -> anyhow::Result<()> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    {
        let mut zip = zip::ZipWriter::new(&mut bytes);
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored)
            .unix_permissions(0o644);
        for (name, data) in files {
            zip.start_file(name.as_str(), options)
                .and_then(|()| zip.write_all(data).map_err(Into::into))
                .with_context(|| format!("cannot add {name} to {}", out.display()))?;
        }
        zip.finish()
            .with_context(|| format!("cannot write {}", out.display()))?;
    }
    emsus_run::whole::write(out, &bytes.into_inner())
}
