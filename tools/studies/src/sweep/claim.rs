//! A sweep's directory: claimed for one sweep file, by its hash.

#[allow(unused_imports)]
use super::*;

/// Checks (or records) the sweep's hash in `dir`: a directory of another sweep file is refused
/// unless `restart`, which empties its results (of this sweep too: it starts again).
pub fn claim_dir(sweep: &Sweep, dir: &Path, restart: bool) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let stamp = dir.join("sweep.hash");
    let ours = format!("{:016x}\n", sweep.hash);
    // Which sweep file the directory is of, for `emsus sweep collect DIR`.
    let file = std::fs::canonicalize(&sweep.file).unwrap_or_else(|_| sweep.file.clone());
    std::fs::write(dir.join("sweep.file"), format!("{}\n", file.display()))
        .with_context(|| format!("cannot write {}", dir.display()))?;
    match std::fs::read_to_string(&stamp) {
        Ok(theirs) if theirs == ours && !restart => {}
        Ok(theirs) if !restart => bail!(InputError(format!(
            "error: {} holds the results of another version of the sweep (hash {}, this file's is {}); \
             use --restart to start it again there, or another --out",
            dir.display(),
            theirs.trim(),
            ours.trim()
        ))),
        _ => {
            let _ = std::fs::remove_dir_all(dir.join("runs"));
            let _ = std::fs::remove_dir_all(dir.join("recordings"));
            std::fs::write(&stamp, ours)
                .with_context(|| format!("cannot write {}", stamp.display()))?;
        }
    }
    Ok(())
}
