//! How a run ends and where it logs: the interruption that maps to exit code 130, and the tracing
//! set-up of a run (stderr, and `emsus.log` in its directory).

use std::path::Path;

use anyhow::Context as _;

/// A run stopped by Ctrl-C or SIGTERM (exit code 130) after writing its outputs.
#[derive(Debug, thiserror::Error)]
#[error("interrupted")]
pub struct Interrupted;

/// Logs go to stderr (warnings, or `RUST_LOG`) and, for a run, to `emsus.log` in its directory.
pub fn init_logging(dir: Option<&Path>) -> anyhow::Result<()> {
    use tracing_subscriber::prelude::*;
    let stderr = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        );
    let file = match dir {
        Some(dir) => {
            let path = dir.join("emsus.log");
            let f = std::fs::File::create(&path)
                .with_context(|| format!("cannot create {}", path.display()))?;
            Some(
                tracing_subscriber::fmt::layer()
                    .with_ansi(false)
                    .with_writer(std::sync::Mutex::new(f))
                    .with_filter(tracing_subscriber::filter::LevelFilter::INFO),
            )
        }
        None => None,
    };
    // A second initialisation (tests calling twice) keeps the first subscriber; that is fine.
    let _ = tracing_subscriber::registry()
        .with(stderr)
        .with(file)
        .try_init();
    Ok(())
}
