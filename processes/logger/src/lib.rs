//! The Rerun logger role (a stub until the logger issue): it will subscribe to every stream of a
//! run and write `recording.rrd`. It is the only crate of the workspace allowed to depend on
//! `rerun`, so that no other part pays for that dependency tree.
//!
//! It must never slow a step it does not have to: samples go through a bounded channel to a
//! writer thread.
