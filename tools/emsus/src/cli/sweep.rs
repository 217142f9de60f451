//! `emsus sweep SWEEP.toml`: the runs of a sweep in process on a pool of workers, resumable, and
//! its tables (see `crate::sweep`); `--task I --of N` runs one share of them (a cluster's array
//! task), `emsus sweep collect DIR` makes the tables of what the shares wrote.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context as _, bail};

use emsus_run::Interrupted;
use emsus_run::input::InputError;
use emsus_studies::sweep::{self, Results, Share, Sweep};

/// Arguments of `emsus sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// The sweep file; or `collect`, followed by a sweep directory.
    pub sweep: PathBuf,
    /// After `collect`: the sweep directory.
    pub dir: Option<PathBuf>,
    /// Worker threads (default: the machine's cores; with --slurm, each array task's, default 1,
    /// and the CPUs it asks for).
    #[arg(long, value_parser = at_least_one)]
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
    #[arg(long, requires = "of", conflicts_with = "slurm")]
    pub task: Option<usize>,
    /// The number of tasks (with --task).
    #[arg(long, requires = "task", value_parser = at_least_one)]
    pub of: Option<usize>,
    /// Also write each run's recording, `recordings/NNNNNN.rrd` in the sweep directory (a few MB per
    /// run of 5 s: mind the disk for a large sweep).
    #[arg(long)]
    pub record: bool,
    /// Write `slurm.sbatch` into the sweep directory: a job array whose task I runs
    /// `emsus sweep SWEEP.toml --task I --of N` (and, with --submit, submit it).
    #[arg(long)]
    pub slurm: bool,
    /// The array's tasks (with --slurm; default 4).
    #[arg(long, requires = "slurm", value_parser = at_least_one)]
    pub tasks: Option<usize>,
    /// The Slurm partition (with --slurm).
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
    /// The time limit of each task, as sbatch takes it (with --slurm).
    #[arg(long, requires = "slurm")]
    pub time: Option<String>,
    /// Submit the array with sbatch (with --slurm).
    #[arg(long, requires = "slurm")]
    pub submit: bool,
    /// Wait for the array and collect its tables (with --submit).
    #[arg(long, requires = "submit")]
    pub wait: bool,
    /// Submit only the tasks whose runs are missing (with --submit).
    #[arg(long, requires = "submit")]
    pub missing: bool,
}

/// A count of workers or tasks: a whole number, 1 or more (0 would run nothing, or be taken as 1).
fn at_least_one(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("expected a whole number of at least 1, got `{s}`")),
    }
}

fn write_tables(sweep: &Sweep, dir: &Path, results: &Results) -> anyhow::Result<String> {
    let write = |name: &str, text: String| {
        let path = dir.join(name);
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))
    };
    let runs = dir.join("runs.csv");
    std::fs::File::create(&runs)
        .map(std::io::BufWriter::new)
        .and_then(|mut w| {
            sweep::write_runs_csv(sweep, results, &mut w)?;
            std::io::Write::flush(&mut w)
        })
        .with_context(|| format!("cannot write {}", runs.display()))?;
    write("summary.csv", sweep::summary_csv(sweep, results))?;
    let mut table = sweep::table(sweep, results);
    write("summary.txt", table.clone())?;
    if let Some((csv, changes)) = sweep::changes(sweep, results) {
        write("changes.csv", csv)?;
        write("changes.txt", changes.clone())?;
        table = format!("{table}\n{changes}");
    }
    sweep::plot(sweep, results, &dir.join("plot.png"))?;
    Ok(table)
}

/// The file that records the array's number of tasks (for `collect` to name the failed tasks).
const TASKS_FILE: &str = "slurm.tasks";

/// `--slurm`: writes `slurm.sbatch`; with `--submit`, submits it (`--missing`: only the tasks with
/// missing runs), and with `--wait` waits for the array and collects.
fn slurm(a: &SweepArgs, sweep: &Sweep, dir: &Path) -> anyhow::Result<()> {
    let tasks = a.tasks.unwrap_or(4);
    let workers = a.workers.unwrap_or(1);
    if a.missing && a.restart {
        bail!(InputError(
            "error: --missing keeps what is done; it cannot be combined with --restart".into()
        ));
    }
    // The array's tasks share the directory; the submitting process holds it only meanwhile.
    let _held = sweep::claim_dir(sweep, dir, a.restart, true)?;
    let dir =
        std::fs::canonicalize(dir).with_context(|| format!("cannot resolve {}", dir.display()))?;
    let file = std::fs::canonicalize(&sweep.file)
        .with_context(|| format!("cannot resolve {}", sweep.file.display()))?;
    let exe = std::env::current_exe().context("cannot find the emsus executable")?;
    let logs = dir.join("slurm");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let (_, missing) = sweep::collect(sweep, &dir)?;
    let wanted: Vec<usize> = if a.missing {
        let mut t: Vec<usize> = missing.iter().map(|i| i % tasks).collect();
        t.sort_unstable();
        t.dedup();
        t
    } else {
        (0..tasks).collect()
    };
    if wanted.is_empty() {
        println!("no run is missing in {}", dir.display());
        return if a.wait { collect(&dir) } else { Ok(()) };
    }
    let array = wanted
        .iter()
        .map(|t| t.to_string())
        .collect::<Vec<_>>()
        .join(",");
    let mut script = String::from("#!/bin/bash\n");
    script += &format!("#SBATCH --job-name=emsus-sweep\n#SBATCH --array={array}\n");
    script += &format!(
        "#SBATCH --output={}/task-%a.log\n#SBATCH --cpus-per-task={workers}\n",
        logs.display()
    );
    if let Some(p) = &a.partition {
        script += &format!("#SBATCH --partition={p}\n");
    }
    if let Some(t) = &a.time {
        script += &format!("#SBATCH --time={t}\n");
    }
    script += &format!(
        "# Task I runs the sweep's runs i with i mod {tasks} = I; `emsus sweep collect {}` makes the tables.\n\
         exec {} sweep {} --task \"$SLURM_ARRAY_TASK_ID\" --of {tasks} --out {} --workers {workers}{}\n",
        dir.display(),
        exe.display(),
        file.display(),
        dir.display(),
        if a.record { " --record" } else { "" }
    );
    let path = dir.join("slurm.sbatch");
    std::fs::write(&path, script).with_context(|| format!("cannot write {}", path.display()))?;
    std::fs::write(dir.join(TASKS_FILE), format!("{tasks}\n"))
        .with_context(|| format!("cannot write {}", dir.display()))?;
    println!(
        "wrote {} ({} task{} of {tasks})",
        path.display(),
        wanted.len(),
        if wanted.len() == 1 { "" } else { "s" }
    );
    if !a.submit {
        return Ok(());
    }
    let out = std::process::Command::new("sbatch")
        .arg("--parsable")
        .arg(&path)
        .output()
        .context(
            "cannot run sbatch (is Slurm installed and SLURM_CONF set? tools/slurm-local.sh start)",
        )?;
    if !out.status.success() {
        bail!(
            "sbatch failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let job = String::from_utf8_lossy(&out.stdout)
        .trim()
        .split(';')
        .next()
        .unwrap_or_default()
        .to_string();
    println!("submitted job array {job}");
    if !a.wait {
        return Ok(());
    }
    // Until the array has left the queue (squeue is asked five times a second: sbatch --wait
    // looks only every ten seconds, which was most of a small sweep's time).
    let stop = emsus_supervisor::interrupt_flag()?;
    loop {
        let q = std::process::Command::new("squeue")
            .args(["-h", "-o", "%i", "-j", &job])
            .output()
            .context("cannot run squeue")?;
        let listed = String::from_utf8_lossy(&q.stdout);
        if q.status.success() && listed.trim().is_empty() {
            break;
        }
        if !q.status.success() && String::from_utf8_lossy(&q.stderr).contains("Invalid job id") {
            break;
        }
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            eprintln!(
                "interrupted: job array {job} goes on; `emsus sweep collect {}` when it is done",
                dir.display()
            );
            return Err(Interrupted.into());
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    collect(&dir)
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
        if let Some(tasks) = std::fs::read_to_string(dir.join(TASKS_FILE))
            .ok()
            .and_then(|t| t.trim().parse::<usize>().ok())
        {
            let mut failed: Vec<usize> = missing.iter().map(|i| i % tasks.max(1)).collect();
            failed.sort_unstable();
            failed.dedup();
            for t in failed {
                eprintln!(
                    "task {t} of {tasks} did not finish its runs: {}",
                    dir.join("slurm").join(format!("task-{t}.log")).display()
                );
            }
            eprintln!(
                "`emsus sweep SWEEP.toml --slurm --tasks {tasks} --submit --missing` resubmits them"
            );
        }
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
    // Every run is checked before the directory is claimed and the first starts; a Python
    // controller (its script, class and params) once.
    let mut scripts = std::collections::HashSet::new();
    for run in &sweep.runs {
        let (loaded, kind) = sweep.load(run)?;
        emsus_run::input::check_road(&loaded)?;
        emsus_supervisor::fmu::check_fmus(&loaded, kind)?;
        let doc = emsus_run::python_corner::run_doc(&loaded.scenario, kind);
        let python: Vec<_> = doc["corners"]
            .as_array()
            .into_iter()
            .flatten()
            .filter(|c| c["kind"] == "python")
            .map(|c| {
                (
                    c["script"].to_string(),
                    c["class"].to_string(),
                    c["params"].to_string(),
                )
            })
            .collect();
        if !python.is_empty() && scripts.insert(python) {
            emsus_supervisor::python::check_scripts(&loaded, kind)?;
        }
    }
    if a.slurm {
        return slurm(a, &sweep, &dir);
    }
    let _held = sweep::claim_dir(&sweep, &dir, a.restart, share == Share::ALL)?;
    // The runs' controller FMUs unpack once, inside the sweep's directory.
    emsus_controller::fmu::unpack_into(&dir.join("fmu"));
    let workers = a
        .workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let bar = indicatif::ProgressBar::new(sweep.runs.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {per_sec}, {eta} left")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let stop = emsus_supervisor::interrupt_flag()?;
    let start = Instant::now();
    let results = sweep::execute(&sweep, &dir, workers, share, a.record, &stop, &bar)?;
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
