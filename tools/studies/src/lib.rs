//! `emsus-studies`: what is made of many runs. A sweep's expansion, worker pool, statistics and
//! tables ([`sweep`]); the optimiser of `emsus tune` ([`tune`]); a comparison of the passive and
//! the active car and its report ([`compare`], [`report`]); a recorded run's controller inputs
//! replayed against a controller ([`replay`]); the magnet tools ([`magnet`]).
//!
//! It builds on one run (`emsus-run`) and the supervisor's Python roles; it never parses a
//! command line.

pub mod compare;
pub mod magnet;
mod pool;
pub mod replay;
pub mod report;
pub mod sweep;
pub mod tune;
