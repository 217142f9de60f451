//! `emsus replay` of Python controllers: the recorded inputs through `python -m emsus.replay`.

use std::path::Path;

use anyhow::Context as _;
use emsus_types::scenario::ControllerKind;
use emsus_types::{Corner, Scenario};

use super::{Python, corner_doc, write_private};

/// Replays `inputs` (a run's `controller_inputs.bin`) through the Python controllers of
/// `corners` (`python -m emsus.replay`); the commands of each corner, one per record.
pub fn replay(
    s: &Scenario,
    kind: Option<ControllerKind>,
    corners: &[Corner],
    inputs: &Path,
    records: usize,
    work: &Path,
) -> anyhow::Result<Vec<Vec<f64>>> {
    let python = Python::find()?;
    let output = work.join("replay-commands.bin");
    let config = work.join("replay.json");
    let doc = serde_json::json!({
        "inputs": inputs,
        "output": output,
        "dt_s": s.dt_s,
        "layout": crate::protocol::document(),
        "corners": corners.iter().map(|&c| corner_doc(s, c, kind)).collect::<Vec<_>>(),
    });
    write_private(&config, &doc)?;
    // Ctrl-C and SIGTERM end the replay and its Python (its whole group), exit 130; also where
    // emsus was started with SIGINT ignored (a background job of a script).
    let stop = crate::interrupt_flag()?;
    let mut child = python
        .helper()
        .args(["-m", "emsus.replay"])
        .arg(&config)
        .spawn()
        .with_context(|| format!("cannot run {}", python.interpreter.display()))?;
    let status = loop {
        if let Some(status) = child
            .try_wait()
            .context("cannot wait for the Python replay")?
        {
            break status;
        }
        if stop.load(std::sync::atomic::Ordering::SeqCst) {
            let group = nix::unistd::Pid::from_raw(i32::try_from(child.id()).unwrap_or(i32::MAX));
            let _ = nix::sys::signal::killpg(group, nix::sys::signal::Signal::SIGKILL);
            let _ = child.wait();
            let _ = std::fs::remove_file(&output);
            let _ = std::fs::remove_file(&config);
            return Err(emsus_run::Interrupted.into());
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    if !status.success() {
        anyhow::bail!("the Python replay failed ({status}); its error is above");
    }
    let bytes =
        std::fs::read(&output).with_context(|| format!("cannot read {}", output.display()))?;
    let _ = std::fs::remove_file(&output);
    let _ = std::fs::remove_file(&config);
    let values: Vec<f64> = bytes
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
        .collect();
    if values.len() != records * corners.len() {
        anyhow::bail!(
            "the Python replay gave {} commands for {} steps at {} corners",
            values.len(),
            records,
            corners.len()
        );
    }
    Ok(values.chunks(records.max(1)).map(<[f64]>::to_vec).collect())
}
