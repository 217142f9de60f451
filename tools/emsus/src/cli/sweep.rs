//! `emsus sweep SWEEP.toml`: the runs of a sweep in process on a pool of workers, resumable, and
//! its tables (see `crate::sweep`); `--task I --of N` runs one share of them (a cluster's array
//! task), `emsus sweep collect DIR` makes the tables of what the shares wrote.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context as _, bail};

use super::Interrupted;
use crate::input::InputError;
use crate::sweep::{self, RunResult, Share, Sweep};

/// Arguments of `emsus sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// The sweep file; or `collect`, followed by a sweep directory.
    pub sweep: PathBuf,
    /// After `collect`: the sweep directory.
    pub dir: Option<PathBuf>,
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
    /// Run only this task's share of the runs (run i is task i mod N's), e.g. one task of a
    /// cluster's job array; the tables are made by `emsus sweep collect DIR`.
    #[arg(long, requires = "of")]
    pub task: Option<usize>,
    /// The number of tasks (with --task).
    #[arg(long, requires = "task")]
    pub of: Option<usize>,
}

fn write_tables(sweep: &Sweep, dir: &Path, results: &[RunResult]) -> anyhow::Result<String> {
    let write = |name: &str, text: String| {
        let path = dir.join(name);
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))
    };
    write("runs.csv", sweep::runs_csv(sweep, results))?;
    write("summary.csv", sweep::summary_csv(sweep, results))?;
    let table = sweep::table(sweep, results);
    write("summary.txt", table.clone())?;
    Ok(table)
}

/// `emsus sweep collect DIR`: the tables of the results in DIR; exit 1 naming the missing runs.
fn collect(dir: &Path) -> anyhow::Result<()> {
    let file = std::fs::read_to_string(dir.join("sweep.file")).map_err(|e| {
        InputError(format!(
            "error: {}: not a sweep directory (no sweep.file: {e})",
            dir.display()
        ))
    })?;
    let sweep = Sweep::read(Path::new(file.trim()))?;
    let stamp = std::fs::read_to_string(dir.join("sweep.hash")).unwrap_or_default();
    if stamp.trim() != format!("{:016x}", sweep.hash) {
        bail!(InputError(format!(
            "error: {} changed since its runs in {} were made; run it again with --restart",
            file.trim(),
            dir.display()
        )));
    }
    let (results, missing) = sweep::collect(&sweep, dir)?;
    let table = write_tables(&sweep, dir, &results)?;
    print!("{table}");
    println!(
        "collected {} of {} runs into {}",
        results.len(),
        sweep.runs.len(),
        dir.display()
    );
    if !missing.is_empty() {
        let shown: Vec<String> = missing.iter().take(20).map(|i| i.to_string()).collect();
        bail!(
            "{} runs are missing (runs {}{}); run the sweep again into {} (or its tasks) to do them",
            missing.len(),
            shown.join(", "),
            if missing.len() > 20 { ", ..." } else { "" },
            dir.display()
        );
    }
    Ok(())
}

pub fn run(a: &SweepArgs) -> anyhow::Result<()> {
    if a.sweep == Path::new("collect") {
        let Some(dir) = &a.dir else {
            bail!(InputError(
                "error: `emsus sweep collect` needs the sweep directory".into()
            ));
        };
        return collect(dir);
    }
    if let Some(extra) = &a.dir {
        bail!(InputError(format!(
            "error: unexpected argument {}; `emsus sweep SWEEP.toml` takes one sweep file",
            extra.display()
        )));
    }
    let share = match (a.task, a.of) {
        (Some(task), Some(of)) if of >= 1 && task < of => Share { task, of },
        (Some(task), Some(of)) => bail!(InputError(format!(
            "error: --task {task} --of {of}: the task must be below the number of tasks"
        ))),
        _ => Share::ALL,
    };
    let sweep = Sweep::read(&a.sweep)?;
    let dir = a.out.clone().unwrap_or_else(|| {
        let stem = a
            .sweep
            .file_stem()
            .map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from("runs").join(format!("{stem}-sweep"))
    });
    // Every run is checked before the directory is claimed and the first starts.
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
    let results = sweep::execute(&sweep, &dir, workers, share, &stop, &bar)?;
    bar.finish_and_clear();
    let Some(results) = results else {
        eprintln!(
            "interrupted: the finished runs are kept in {}; run the sweep again to go on",
            dir.display()
        );
        return Err(Interrupted.into());
    };
    let wall = start.elapsed().as_secs_f64();
    let plural = if workers == 1 { "" } else { "s" };
    if share.of > 1 {
        let n = sweep.runs.iter().filter(|r| share.has(r.index)).count();
        println!(
            "task {} of {}: its {n} runs done on {workers} worker{plural} in {wall:.2} s in {}; \
             `emsus sweep collect {}` makes the tables",
            share.task,
            share.of,
            dir.display(),
            dir.display()
        );
        return Ok(());
    }
    let table = write_tables(&sweep, &dir, &results)?;
    print!("{table}");
    println!(
        "{} runs on {workers} worker{plural} in {wall:.2} s; wrote {}",
        results.len(),
        dir.display()
    );
    Ok(())
}
