//! `emsus compare`: passive against the scenario's controller on the same roads and seeds.

use anyhow::Context as _;
use emsus_types::scenario::ControllerKind;

use super::CompareArgs;
use emsus_run::input;
use emsus_run::logging::init_logging;
use emsus_run::output;
use emsus_run::simulate::{COMPARE_RUNS, RECORDING, run_info, simulate_with};
use emsus_studies::compare::Comparison;

pub fn run(a: &CompareArgs) -> anyhow::Result<()> {
    let base = input::load_as(&a.scenario, &a.set, None, a.controller)?;
    let kind = a.controller;
    let label = base.scenario.controller.label(kind);
    input::check_road(&base)?;
    emsus_supervisor::fmu::check_fmus(&base, kind)?;
    emsus_supervisor::python::check_scripts(&base, kind)?;
    let reads = emsus_run::input::files_read(&base);
    let dir = output::run_dir(
        a.out.as_deref(),
        a.force,
        &base.scenario.name,
        "-compare",
        &reads,
    )?;
    init_logging(Some(&dir))?;
    emsus_controller::fmu::unpack_into(&dir.join("fmu"));
    let seeds: Vec<u64> = (0..a.seeds)
        .map(|i| base.scenario.seed.wrapping_add(i))
        .collect();
    // One recording of the first seed, the two cars side by side for the viewer to overlay.
    let mut writer = if a.no_record {
        None
    } else {
        let sinks = emsus_logger::Sinks {
            file: Some(dir.join(RECORDING)),
            viewer: a.viewer,
        };
        let mut info = run_info(&base.scenario, &label, "compare");
        info.name = format!("{}: passive against {label}", base.scenario.name);
        Some(emsus_logger::Writer::spawn(
            emsus_logger::Recorder::create(&sinks, &info, &COMPARE_RUNS)?,
        )?)
    };
    let interrupt = emsus_supervisor::interrupt_flag()?;
    let mut pairs = Vec::new();
    let mut done = Vec::new();
    // The spectra of every seed, averaged: [passive, active].
    let mut spectra: [Option<emsus_run::psd::Spectra>; 2] = [None, None];
    for (i, &seed) in seeds.iter().enumerate() {
        let mut loaded = base.clone();
        loaded.scenario.seed = seed;
        let road = input::road(&loaded)?;
        let first = i == 0;
        let mut car = |kind, run: usize| {
            let record = writer.as_mut().filter(|_| first).map(|w| (w, run));
            let rows = loaded.scenario.steps() as usize + 1;
            let mut series = emsus_run::psd::Series::new(loaded.scenario.dt_s, rows);
            // The scenario's Python controllers, in process: a process of theirs a run.
            let mut python = match kind == Some(ControllerKind::Passive) {
                true => None,
                false => emsus_supervisor::python::InProcess::start(&loaded, kind)?,
            };
            let external = python
                .as_mut()
                .map(|p| p as &mut dyn emsus_run::simulate::External);
            let m = simulate_with(
                &loaded,
                &road,
                kind,
                &interrupt,
                record,
                Some(&mut series),
                external,
            )?;
            if m.is_some() {
                let s = series.spectra();
                match &mut spectra[run] {
                    Some(mean) => mean.average_in(&s),
                    None => spectra[run] = Some(s),
                }
            }
            anyhow::Ok(m)
        };
        let Some(passive) = car(Some(ControllerKind::Passive), 0)? else {
            break;
        };
        let Some(active) = car(kind, 1)? else {
            break;
        };
        // The seed's result in the recording's event log, at the end of the active run.
        if let Some(w) = writer.as_mut() {
            let s = &loaded.scenario;
            let change = |p: f64, a: f64| 100.0 * (a - p) / p;
            let text = format!(
                "seed {seed}: body acceleration RMS {:.4} -> {:.4} m/s^2 ({:+.1} %), W_k {:.4} -> {:.4} ({:+.1} %){}",
                passive.heave_acc_rms,
                active.heave_acc_rms,
                change(passive.heave_acc_rms, active.heave_acc_rms),
                passive.heave_acc_wk_rms,
                active.heave_acc_wk_rms,
                change(passive.heave_acc_wk_rms, active.heave_acc_wk_rms),
                if first {
                    " (the seed recorded here)"
                } else {
                    ""
                }
            );
            let e = emsus_types::events::Event::new(
                emsus_types::events::EventKind::SeedSummary,
                s.steps(),
                None,
                text,
            );
            w.log(1, &e, s.dt_s)?;
        }
        pairs.push((passive, active));
        done.push(seed);
    }
    let interrupted = done.len() < seeds.len();
    let mut cmp = Comparison::new(
        &base.scenario.name,
        &label,
        base.scenario.road.kind,
        done.clone(),
        &pairs,
    );
    cmp.interrupted = interrupted;
    let table = cmp.table();
    output::write_json(&dir.join("compare.json"), &cmp)?;
    // How the spectra were estimated, and the report's figure (one panel under the other).
    let mut estimate = None;
    let column = dir.join(".report-psd.png");
    if let [Some(passive), Some(active)] = &spectra {
        let modes = emsus_plant::natural_modes(&base.scenario.vehicle);
        let title = format!("{}: passive against {label}", base.scenario.name);
        let spectra = emsus_run::psd::write(&dir, active, Some(passive), &modes, &title)?;
        println!("{spectra}");
        estimate = Some(active.describe());
        if a.report {
            let layout = emsus_run::psd::Layout::Column;
            emsus_run::psd::plot_as(&column, layout, active, Some(passive), &modes, &title)?;
        }
        if let Some(w) = writer.as_mut() {
            let png = std::fs::read(dir.join("psd.png")).context("cannot read psd.png")?;
            w.image(emsus_logger::SPECTRA, png)?;
        }
    }
    // Closed either way: an interrupted recording holds every step run before the signal.
    if let Some(w) = writer {
        w.finish()?;
    }
    if a.report {
        let bands = std::fs::read_to_string(dir.join("bands.csv")).ok();
        // As typed, but the program by its name rather than the path it was started from.
        let args: Vec<String> = std::iter::once("emsus".to_string())
            .chain(std::env::args().skip(1))
            .collect();
        emsus_studies::report::write(
            &dir,
            &emsus_studies::report::Report {
                comparison: &cmp,
                scenario_toml: &toml::to_string(&base.scenario)
                    .context("cannot write the scenario as TOML")?,
                bands_csv: bands.as_deref(),
                spectra: estimate.as_deref(),
                images: if column.is_file() {
                    vec![(
                        column.as_path(),
                        "Power spectral densities, passive (grey) and active (red), the car's \
                         modes marked"
                            .to_string(),
                    )]
                } else {
                    Vec::new()
                },
                command: emsus_studies::report::command_line(&args),
            },
        )?;
        let _ = std::fs::remove_file(&column);
        println!("wrote {}", dir.join("report.html").display());
    }
    std::fs::write(dir.join("compare.txt"), &table)
        .with_context(|| format!("cannot write {}", dir.display()))?;
    print!("{table}");
    println!("wrote {}", dir.display());
    if interrupted {
        return Err(emsus_run::Interrupted.into());
    }
    Ok(())
}
