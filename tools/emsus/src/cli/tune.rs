//! `emsus tune`: the command line of `emsus_studies::tune`.

use std::path::PathBuf;

use emsus_types::scenario::ControllerKind;

/// Arguments of `emsus tune`.
#[derive(Debug, clap::Args)]
pub struct TuneArgs {
    /// The scenario file.
    pub scenario: PathBuf,
    /// The controller kind to tune (every corner).
    #[arg(long)]
    pub controller: ControllerKind,
    /// The parameters to search, comma-separated keys of `[controller]` (e.g. kp,ki,kd).
    #[arg(long, value_delimiter = ',', required = true)]
    pub params: Vec<String>,
    /// Training seeds, `a..=b`.
    #[arg(long, default_value = "1..=20")]
    pub seeds: String,
    /// Held-out test seeds, `a..=b`.
    #[arg(long, default_value = "101..=150")]
    pub test_seeds: String,
    /// Tyre load and deflection RMS may exceed the passive car's by this fraction.
    #[arg(long, default_value_t = 0.0)]
    pub margin: f64,
    /// Nelder-Mead iterations.
    #[arg(long, default_value_t = 40)]
    pub iterations: u64,
    /// Override a scenario key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Output directory (default runs/<scenario>-tune-<UTC time>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Runs `emsus tune`.
pub fn run(a: &TuneArgs) -> anyhow::Result<()> {
    emsus_studies::tune::run(&emsus_studies::tune::Tune {
        scenario: a.scenario.clone(),
        controller: a.controller,
        params: a.params.clone(),
        seeds: a.seeds.clone(),
        test_seeds: a.test_seeds.clone(),
        margin: a.margin,
        iterations: a.iterations,
        set: a.set.clone(),
        out: a.out.clone(),
    })
}
