//! What the corners' look-ahead did (`controller.preview_source = "sensor"`), the same from both
//! runners: in process from the runner's report; over the bus from the file each controller
//! process writes into the run directory before it reports done (`look-ahead/CORNER.json`). It
//! goes into `summary.json`, into the records of the sensor's faults (detected and handled where a
//! corner fell back to feedback only, recovered where its look-ahead came back) and onto the
//! terminal.

use std::collections::BTreeMap;
use std::path::Path;

use emsus_controller::lookahead::LookAheadReport;
use emsus_types::Corner;
use emsus_types::faults::FaultRecord;

/// The folder of the controllers' reports in a run directory.
pub const FOLDER: &str = "look-ahead";

/// Writes corner `corner`'s report into run directory `dir` (a controller process, before done).
pub fn write(dir: &Path, corner: Corner, report: &LookAheadReport) -> anyhow::Result<()> {
    let folder = dir.join(FOLDER);
    std::fs::create_dir_all(&folder)?;
    emsus_run::output::write_json(&folder.join(format!("{}.json", corner.name())), report)?;
    Ok(())
}

/// The reports the controller processes of a bus run wrote into `dir`.
pub fn read(dir: &Path) -> [Option<LookAheadReport>; 4] {
    Corner::ALL.map(|c| {
        let file = dir.join(FOLDER).join(format!("{}.json", c.name()));
        let text = std::fs::read_to_string(file).ok()?;
        serde_json::from_str(&text).ok()
    })
}

/// The reports by corner name, for `summary.json` (`None` when no corner reads the sensor).
pub fn by_corner(
    reports: &[Option<LookAheadReport>; 4],
) -> Option<BTreeMap<&'static str, LookAheadReport>> {
    reports.iter().any(Option::is_some).then(|| {
        Corner::ALL
            .iter()
            .zip(reports)
            .filter_map(|(c, r)| Some((c.name(), r.clone()?)))
            .collect()
    })
}

/// Fills the records of the sensor's faults: detected and handled at the first step a corner
/// fell back to feedback only at or after the fault, recovered where every corner that fell back
/// was on again; and prints each fallback.
pub fn note(records: &mut [FaultRecord], reports: &[Option<LookAheadReport>; 4], dt_s: f64) {
    for (c, r) in Corner::ALL.iter().zip(reports) {
        for (from, to) in r.iter().flat_map(|r| &r.fallbacks) {
            let back = match to {
                Some(t) => format!("on again at step {t} (t = {:.3} s)", *t as f64 * dt_s),
                None => "to the end of the run".into(),
            };
            eprintln!(
                "warning: {c} look-ahead off at step {from} (t = {:.3} s): feedback only, {back}",
                *from as f64 * dt_s
            );
        }
    }
    for rec in records.iter_mut().filter(|r| r.target == "sensor") {
        let after: Vec<(Corner, u64, Option<u64>)> = Corner::ALL
            .iter()
            .zip(reports)
            .filter_map(|(c, r)| {
                let f = r
                    .as_ref()?
                    .fallbacks
                    .iter()
                    .find(|(from, _)| *from >= rec.injected_step)?;
                Some((*c, f.0, f.1))
            })
            .collect();
        let Some(first) = after.iter().map(|a| a.1).min() else {
            rec.handling = "no corner lost its look-ahead".into();
            continue;
        };
        rec.detected_step = Some(first);
        rec.handled_step = Some(first);
        rec.recovered_step = after
            .iter()
            .map(|a| a.2)
            .collect::<Option<Vec<u64>>>()
            .and_then(|v| v.into_iter().max());
        let corners: Vec<&str> = after.iter().map(|a| a.0.name()).collect();
        rec.handling = format!("feedback only at {} (look-ahead off)", corners.join(", "));
    }
}
