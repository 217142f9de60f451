//! The scenario's Python controllers in an in-process run of the command line (`run
//! --in-process`, `compare`, `sweep`, `tune`): `python -m emsus.inprocess`, driven by the runner
//! over a pipe, a step a request. It drives them as `emsus.run` does, so the commands are the
//! bus run's.

use std::io::{Read as _, Write as _};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Stdio};

use anyhow::Context as _;
use emsus_types::samples::PlantState;
use emsus_types::scenario::ControllerKind;
use emsus_types::{Corner, LoadedScenario};

use super::{Python, write_private};

/// The Python process of a run's Python corners.
pub struct InProcess {
    child: Child,
    to: Option<ChildStdin>,
    from: ChildStdout,
    corners: [bool; 4],
    scratch: PathBuf,
}

impl InProcess {
    /// The Python process of the corners of `loaded` (with `kind` at every corner) whose
    /// controller is Python's, started; `None` when there are none.
    pub fn start(
        loaded: &LoadedScenario,
        kind: Option<ControllerKind>,
    ) -> anyhow::Result<Option<Self>> {
        let s = &loaded.scenario;
        let corners = Corner::ALL.map(|c| s.controller.at(c, kind).kind == ControllerKind::Python);
        if !corners.contains(&true) {
            return Ok(None);
        }
        let python = Python::find()?;
        let scratch = crate::child::scratch_dir()?;
        let config = scratch.join("inprocess.json");
        write_private(&config, &emsus_run::python_corner::run_doc(s, kind))?;
        let mut child = python
            .helper()
            .args(["-m", "emsus.inprocess"])
            .arg(&config)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .with_context(|| format!("cannot run {}", python.interpreter.display()))?;
        let (Some(to), Some(from)) = (child.stdin.take(), child.stdout.take()) else {
            anyhow::bail!("no pipe to the Python controllers");
        };
        Ok(Some(Self {
            child,
            to: Some(to),
            from,
            corners,
            scratch,
        }))
    }

    /// Why the process stopped answering.
    fn lost(&mut self, k: u64) -> anyhow::Error {
        let status = self.child.wait().map(|s| s.to_string()).unwrap_or_default();
        anyhow::anyhow!(
            "the Python controllers stopped at step {k} ({status}); their error is above"
        )
    }
}

impl emsus_run::simulate::External for InProcess {
    fn corners(&self) -> [bool; 4] {
        self.corners
    }

    fn commands(
        &mut self,
        k: u64,
        state: &PlantState,
        out: &mut [Option<f64>; 4],
    ) -> anyhow::Result<()> {
        let mut request = [0u8; 8 + 16 * 8];
        request[..8].copy_from_slice(&k.to_le_bytes());
        let values = state.corners.iter().flat_map(|c| {
            [
                c.body_acc_m_per_s2,
                c.body_m_per_s,
                c.deflection_m,
                c.deflection_m_per_s,
            ]
        });
        for (chunk, v) in request[8..].chunks_exact_mut(8).zip(values) {
            chunk.copy_from_slice(&v.to_le_bytes());
        }
        let mut answer = [0u8; 4 * 8];
        let sent = match self.to.as_mut() {
            Some(to) => to
                .write_all(&request)
                .and_then(|()| self.from.read_exact(&mut answer)),
            None => Err(std::io::Error::other("closed")),
        };
        if sent.is_err() {
            return Err(self.lost(k));
        }
        for ((o, chunk), &mine) in out
            .iter_mut()
            .zip(answer.chunks_exact(8))
            .zip(&self.corners)
        {
            if mine {
                let mut b = [0u8; 8];
                b.copy_from_slice(chunk);
                *o = Some(f64::from_le_bytes(b));
            }
        }
        Ok(())
    }
}

impl Drop for InProcess {
    fn drop(&mut self) {
        // Its standard input closed, it ends; ended anyway in case a controller hangs.
        self.to.take();
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.scratch);
    }
}
