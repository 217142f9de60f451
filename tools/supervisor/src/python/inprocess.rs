//! The scenario's Python controllers in an in-process run of the command line (`run
//! --in-process`, `compare`, `sweep`, `tune`): `python -m emsus.inprocess`, driven by the runner
//! over a pipe, a step a request. It drives them as `emsus.run` does, so the commands are the
//! bus run's. A process that served a run whole waits for the next (a sweep's, a tune's), which
//! loads its controllers anew: starting Python and numpy costs more than a run of 5 s.

use std::cell::RefCell;
use std::io::{Read as _, Write as _};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Stdio};

use anyhow::Context as _;
use emsus_types::samples::PlantState;
use emsus_types::scenario::ControllerKind;
use emsus_types::{Corner, LoadedScenario};

use super::{Python, write_private};

/// A request's bytes: the step, the four corners' four measurements.
const REQUEST: usize = 8 + 16 * 8;

/// The step of a request that carries new controllers instead (in its first value's bytes the
/// length of their JSON, which follows the request).
const CONFIGURE: u64 = u64::MAX;

/// At most this many processes wait for a run, a thread.
const IDLE_MAX: usize = 8;

thread_local! {
    /// The processes that wait for a run of this thread's: a process ends with the thread that
    /// started it (`emsus.parent.end_with_parent`), so it serves that thread's runs only.
    static IDLE: RefCell<Vec<Process>> = const { RefCell::new(Vec::new()) };
}

/// One `python -m emsus.inprocess`.
struct Process {
    child: Child,
    to: ChildStdin,
    from: ChildStdout,
    scratch: PathBuf,
}

impl Process {
    fn spawn(doc: &serde_json::Value) -> anyhow::Result<Self> {
        let python = Python::find()?;
        let scratch = crate::child::scratch_dir()?;
        let config = scratch.join("inprocess.json");
        write_private(&config, doc)?;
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
        // Read without blocking, so that a step's answer is waited for awake (see `receive`).
        let flags = nix::fcntl::fcntl(&from, nix::fcntl::FcntlArg::F_GETFL)
            .map(nix::fcntl::OFlag::from_bits_truncate)
            .context("cannot read the pipe's flags")?;
        nix::fcntl::fcntl(
            &from,
            nix::fcntl::FcntlArg::F_SETFL(flags | nix::fcntl::OFlag::O_NONBLOCK),
        )
        .context("cannot make the pipe non-blocking")?;
        Ok(Self {
            child,
            to,
            from,
            scratch,
        })
    }

    /// Sends `request` and fills `answer`.
    fn ask(&mut self, request: &[u8], answer: &mut [u8]) -> std::io::Result<()> {
        self.to.write_all(request)?;
        receive(&mut self.from, answer)
    }

    /// Loads the controllers of `doc` in place of the last run's.
    fn configure(&mut self, doc: &serde_json::Value) -> std::io::Result<()> {
        // A request's size, its step CONFIGURE and then the JSON's length, then the JSON.
        let text = doc.to_string();
        let mut request = vec![0u8; REQUEST];
        request[..8].copy_from_slice(&CONFIGURE.to_le_bytes());
        request[8..16].copy_from_slice(&(text.len() as u64).to_le_bytes());
        request.extend(text.as_bytes());
        self.ask(&request, &mut [0u8; 32])
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.scratch);
    }
}

/// The Python process of a run's Python corners.
pub struct InProcess {
    process: Option<Process>,
    corners: [bool; 4],
    /// Whether every request was answered: the process can serve another run.
    whole: bool,
}

impl InProcess {
    /// The Python process of the corners of `loaded` (with `kind` at every corner) whose
    /// controller is Python's, a waiting one or a new one; `None` when there are none.
    pub fn start(
        loaded: &LoadedScenario,
        kind: Option<ControllerKind>,
    ) -> anyhow::Result<Option<Self>> {
        let s = &loaded.scenario;
        let corners = Corner::ALL.map(|c| s.controller.at(c, kind).kind == ControllerKind::Python);
        if !corners.contains(&true) {
            return Ok(None);
        }
        let doc = emsus_run::python_corner::run_doc(s, kind);
        let waiting = IDLE.with(|idle| idle.borrow_mut().pop());
        let process = match waiting.map(|mut p| p.configure(&doc).map(|()| p)) {
            Some(Ok(p)) => p,
            _ => Process::spawn(&doc)?,
        };
        Ok(Some(Self {
            process: Some(process),
            corners,
            whole: true,
        }))
    }

    /// Why the process stopped answering.
    fn lost(&mut self, k: u64) -> anyhow::Error {
        self.whole = false;
        let status = self
            .process
            .as_mut()
            .and_then(|p| p.child.wait().ok())
            .map(|s| s.to_string())
            .unwrap_or_default();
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
        let mut request = [0u8; REQUEST];
        request[..8].copy_from_slice(&k.to_le_bytes());
        let values = emsus_run::replay::measured(state);
        for (chunk, v) in request[8..].chunks_exact_mut(8).zip(values.as_flattened()) {
            chunk.copy_from_slice(&v.to_le_bytes());
        }
        let mut answer = [0u8; 4 * 8];
        let asked = match self.process.as_mut() {
            Some(p) => p.ask(&request, &mut answer),
            None => Err(std::io::Error::other("closed")),
        };
        if asked.is_err() {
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
        // A process that answered every request waits for the next run; another is ended.
        if let Some(p) = self.process.take()
            && self.whole
        {
            IDLE.with(|idle| {
                let mut idle = idle.borrow_mut();
                if idle.len() < IDLE_MAX {
                    idle.push(p);
                }
            });
        }
    }
}

/// How long a step's answer is waited for awake (yielding) before the wait sleeps: a thread woken
/// from sleep can take a millisecond on a virtual machine whose idle CPU halts, and the Python
/// side waits for the next step the same way.
const AWAKE: std::time::Duration = std::time::Duration::from_millis(10);

/// Fills `buf` from the non-blocking `from`, yielding while nothing has come, then sleeping in
/// `poll` once [`AWAKE`] has passed.
fn receive(from: &mut ChildStdout, buf: &mut [u8]) -> std::io::Result<()> {
    use std::os::fd::AsFd as _;
    let (mut got, start) = (0, std::time::Instant::now());
    while got < buf.len() {
        match from.read(&mut buf[got..]) {
            Ok(0) => return Err(std::io::ErrorKind::UnexpectedEof.into()),
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                if start.elapsed() < AWAKE {
                    std::thread::yield_now();
                } else {
                    let mut fds = [nix::poll::PollFd::new(
                        from.as_fd(),
                        nix::poll::PollFlags::POLLIN,
                    )];
                    nix::poll::poll(&mut fds, nix::poll::PollTimeout::NONE)
                        .map_err(std::io::Error::from)?;
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}
