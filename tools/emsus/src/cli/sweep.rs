//! `emsus sweep SWEEP.toml`: the runs of a sweep in process on a pool of workers, resumable, and
//! its tables (see `crate::sweep`).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context as _;

use super::Interrupted;
use crate::sweep::{self, Sweep};

/// Arguments of `emsus sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// The sweep file.
    pub sweep: PathBuf,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    pub workers: Option<usize>,
    /// The sweep directory (default runs/<sweep file name>-sweep); a sweep resumes in it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Start again: remove the results in the directory (needed when they are of another version
    /// of the sweep file).
    #[arg(long)]
    pub restart: bool,
}

pub fn run(a: &SweepArgs) -> anyhow::Result<()> {
    let sweep = Sweep::read(&a.sweep)?;
    let dir = a.out.clone().unwrap_or_else(|| {
        let stem = a
            .sweep
            .file_stem()
            .map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from("runs").join(format!("{stem}-sweep"))
    });
    // Every run is checked (in `execute`) before the directory is claimed and the first starts.
    for run in &sweep.runs {
        let (loaded, _) = sweep.load(run)?;
        crate::input::check_road(&loaded)?;
    }
    sweep::claim_dir(&sweep, &dir, a.restart)?;
    let workers = a
        .workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let bar = indicatif::ProgressBar::new(sweep.runs.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {per_sec}, {eta} left")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let stop = crate::supervisor::interrupt_flag()?;
    let start = Instant::now();
    let results = sweep::execute(&sweep, &dir, workers, &stop, &bar)?;
    bar.finish_and_clear();
    let Some(results) = results else {
        eprintln!(
            "interrupted: the finished runs are kept in {}; run the sweep again to go on",
            dir.display()
        );
        return Err(Interrupted.into());
    };
    let wall = start.elapsed().as_secs_f64();
    let write = |name: &str, text: String| {
        let path = dir.join(name);
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))
    };
    write("runs.csv", sweep::runs_csv(&sweep, &results))?;
    write("summary.csv", sweep::summary_csv(&sweep, &results))?;
    let table = sweep::table(&sweep, &results);
    write("summary.txt", table.clone())?;
    print!("{table}");
    println!(
        "{} runs on {workers} worker{} in {wall:.2} s; wrote {}",
        results.len(),
        if workers == 1 { "" } else { "s" },
        dir.display()
    );
    Ok(())
}
