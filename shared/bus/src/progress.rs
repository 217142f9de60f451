//! Progress boards: which steps the controllers and the actuator have done, read by a waiter to
//! know when it may spin.

use iceoryx2::prelude::*;

use crate::{BusError, RunId, ice, service_name};
use emsus_types::samples::StepsDone;

/// The name of a role's progress board is this and its node's name (`emsus/progress/plant`).
pub const PROGRESS_PREFIX: &str = "emsus/progress/";

/// A role's progress board: an iceoryx2 blackboard with one entry, the steps the role has done
/// ([`StepsDone`]): a controller its commands, the actuator its outputs.
///
/// Why it exists: yielding processes that share a CPU take turns, and on this kind of machine a
/// turn (a process switch) costs about 2 us. A role that knows nobody else on its CPU has work
/// before the sample it waits for arrives spins instead of yielding: no turn is wasted on the
/// others, and the sample is seen the moment it lands. The boards are how it knows, at the cost
/// of one store per step for the writer and a load per poll for the waiter. Which boards a role
/// reads, and how far ahead of the awaited step each must be, is [`crate::link::spin_rule`].
#[derive(Debug, Clone)]
pub struct Progress {
    name: String,
}

/// A role's end of its progress board.
pub struct ProgressWriter {
    _writer: iceoryx2::port::writer::Writer<ipc::Service, u64>,
    entry: iceoryx2::port::writer::EntryHandleMut<ipc::Service, u64, StepsDone>,
    run_id: RunId,
}

/// The progress boards a waiting role reads: it may spin while waiting for step k once every
/// board shows at least k + its lead steps done.
#[derive(Default)]
pub struct Mates {
    boards: Vec<Board>,
    run_id: RunId,
}

/// One progress board as a waiter reads it: its reader, its entry and the lead it must show.
struct Board {
    _reader: iceoryx2::port::reader::Reader<ipc::Service, u64>,
    entry: iceoryx2::port::reader::EntryHandle<ipc::Service, u64, StepsDone>,
    lead: u64,
}

/// The progress board as created by the supervisor; dropping it releases it.
pub struct CreatedProgress {
    _board: iceoryx2::service::port_factory::blackboard::PortFactory<ipc::Service, u64>,
}

impl Progress {
    /// The board of `role` (written by controllers and the actuator).
    pub fn of(role: emsus_types::Role) -> Self {
        Self {
            name: format!("{PROGRESS_PREFIX}{}", role.node_name()),
        }
    }

    fn service_name(&self) -> Result<ServiceName, BusError> {
        service_name(&self.name)
    }

    /// Creates the board (the supervisor, with the topics).
    pub fn create(&self, node: &Node<ipc::Service>) -> Result<CreatedProgress, BusError> {
        let board = node
            .service_builder(&self.service_name()?)
            .blackboard_creator::<u64>()
            .add::<StepsDone>(0, StepsDone::default())
            .max_readers(4)
            .max_nodes(8)
            .create()
            .map_err(ice(|| format!("create board `{}`", self.name)))?;
        Ok(CreatedProgress { _board: board })
    }

    fn open(
        &self,
        node: &Node<ipc::Service>,
    ) -> Result<iceoryx2::service::port_factory::blackboard::PortFactory<ipc::Service, u64>, BusError>
    {
        node.service_builder(&self.service_name()?)
            .blackboard_opener::<u64>()
            .open()
            .map_err(ice(|| format!("open board `{}`", self.name)))
    }

    /// The role's writer.
    pub fn writer(
        &self,
        node: &Node<ipc::Service>,
        run_id: RunId,
    ) -> Result<ProgressWriter, BusError> {
        let writer = self
            .open(node)?
            .writer_builder()
            .create()
            .map_err(ice(|| format!("writer on `{}`", self.name)))?;
        let entry = writer
            .entry::<StepsDone>(&0)
            .map_err(ice(|| format!("entry of `{}`", self.name)))?;
        Ok(ProgressWriter {
            _writer: writer,
            entry,
            run_id,
        })
    }
}

impl ProgressWriter {
    /// Records that the role has done `step`.
    pub fn done(&self, step: u64) {
        self.entry.update_with_copy(StepsDone {
            run_id: self.run_id,
            steps: step + 1,
        });
    }
}

impl Mates {
    /// Reads the boards of `rule`'s roles, each with its lead (none: never spin).
    pub fn of(
        node: &Node<ipc::Service>,
        rule: &[(emsus_types::Role, u64)],
        run_id: RunId,
    ) -> Result<Self, BusError> {
        let mut boards = Vec::new();
        for &(role, lead) in rule {
            let p = Progress::of(role);
            let reader = p
                .open(node)?
                .reader_builder()
                .create()
                .map_err(ice(|| format!("reader on `{}`", p.name)))?;
            let entry = reader
                .entry::<StepsDone>(&0)
                .map_err(ice(|| format!("entry of `{}`", p.name)))?;
            boards.push(Board {
                _reader: reader,
                entry,
                lead,
            });
        }
        Ok(Self { boards, run_id })
    }

    /// Whether there are boards and each shows, for this run, `step` + its lead steps done.
    pub fn ready(&self, step: u64) -> bool {
        !self.boards.is_empty()
            && self.boards.iter().all(|b| {
                let a = *b.entry.get();
                a.run_id == self.run_id && a.steps >= step + b.lead
            })
    }
}
