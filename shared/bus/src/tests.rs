//! Tests of the transport on a real iceoryx2 prefix of their own.

use std::time::{Duration, Instant};

use super::*;
use crate::topics;
use emsus_types::Corner;
use emsus_types::samples::CurrentCommand;

fn command(run_id: RunId, step: u64) -> CurrentCommand {
    CurrentCommand {
        run_id,
        step,
        corner: 0,
        reserved: 0,
        current_a: step as f64,
    }
}

#[test]
fn every_strategy_keeps_its_deadline_though_polls_read_the_clock_rarely() {
    let run_id: RunId = 0x7e58_0000_0000_0000 | u64::from(std::process::id());
    let config = run_config(&run_prefix(run_id)).expect("config");
    {
        let node = node(&config, "test").expect("node");
        let topic = topics::current_command(Corner::RearLeft);
        let _created = topic.create(&node).expect("create");
        let _out = topic.publisher(&node, true).expect("publisher");
        for wait in [
            WaitStrategy::Yield,
            WaitStrategy::Hybrid,
            WaitStrategy::Block,
            WaitStrategy::Interval,
        ] {
            let mut inbox = topic.subscriber(&node, 4, run_id, wait).expect("sub");
            // Never early; late by less than 270 ms at least once in five (a loaded machine can
            // deschedule any one wait for longer, a clock read too rarely makes every one late).
            let mut tries = Vec::new();
            for _ in 0..5 {
                let start = Instant::now();
                let late = inbox.next(0, Duration::from_millis(30));
                let took = start.elapsed();
                assert!(matches!(late, Err(BusError::Timeout { .. })), "{wait:?}");
                assert!(
                    took >= Duration::from_millis(30),
                    "{wait:?} gave up after {took:?}"
                );
                tries.push(took);
            }
            let best = tries.iter().min().copied().unwrap_or_default();
            assert!(
                best < Duration::from_millis(300),
                "{wait:?} gave up after {tries:?}"
            );
            // A zero timeout polls once and gives up at once.
            assert!(inbox.next(0, Duration::ZERO).is_err());
        }
    }
    remove_domain_segment(&config);
}

#[test]
fn a_waiter_may_spin_only_once_every_board_shows_its_lead_for_this_run() {
    let run_id: RunId = 0x7e59_0000_0000_0000 | u64::from(std::process::id());
    let config = run_config(&run_prefix(run_id)).expect("config");
    {
        let node = node(&config, "test").expect("node");
        let fl = emsus_types::Role::Controller(Corner::FrontLeft);
        let fr = emsus_types::Role::Controller(Corner::FrontRight);
        let _a = Progress::of(fl).create(&node).expect("board");
        let _b = Progress::of(fr).create(&node).expect("board");
        let w_fl = Progress::of(fl).writer(&node, run_id).expect("writer");
        let w_fr = Progress::of(fr).writer(&node, run_id).expect("writer");
        let mates = Mates::of(&node, &[(fl, 1), (fr, 1)], run_id).expect("mates");
        assert!(!mates.ready(0), "nothing answered yet");
        w_fl.done(0);
        assert!(!mates.ready(0), "FR has not answered step 0");
        w_fr.done(0);
        assert!(mates.ready(0));
        assert!(!mates.ready(1), "lead 1: step 1 needs its answers");
        // A board of another run (a stale writer) never counts.
        let other = Mates::of(&node, &[(fl, 0)], run_id + 1).expect("mates");
        assert!(!other.ready(0));
        assert!(!Mates::default().ready(0), "no boards: never spin");
    }
    remove_domain_segment(&config);
}

#[test]
fn samples_of_another_run_or_step_are_counted_and_never_returned() {
    // Its own prefix, so this test never meets a run or another test.
    let run_id: RunId = 0x7e57_0000_0000_0000 | u64::from(std::process::id());
    let config = run_config(&run_prefix(run_id)).expect("config");
    {
        let node = node(&config, "test").expect("node");
        let topic = topics::current_command(Corner::FrontLeft);
        let _created = topic.create(&node).expect("create");
        let out = topic.publisher(&node, false).expect("publisher");
        let mut inbox = topic
            .subscriber(&node, 16, run_id, WaitStrategy::Yield)
            .expect("subscriber");
        out.send(command(run_id + 1, 0)).expect("send");
        out.send(command(run_id, 5)).expect("send");
        out.send(command(run_id, 0)).expect("send");
        let got = inbox.next(0, Duration::from_secs(1)).expect("step 0");
        assert_eq!((got.run_id, got.step), (run_id, 0));
        assert_eq!(inbox.rejected(), 2, "one wrong run, one wrong step");
        // A plant state with a NaN is rejected too.
        let states = topics::plant_state();
        let _created = states.create(&node).expect("create");
        let out = states.publisher(&node, false).expect("publisher");
        let mut inbox = states
            .subscriber(&node, 16, run_id, WaitStrategy::Yield)
            .expect("subscriber");
        let mut bad = emsus_types::samples::PlantState {
            run_id,
            step: 0,
            ..Default::default()
        };
        bad.corners[2].tyre_load_n = f64::NAN;
        out.send(bad).expect("send");
        out.send(emsus_types::samples::PlantState {
            run_id,
            step: 0,
            ..Default::default()
        })
        .expect("send");
        let got = inbox.next(0, Duration::from_secs(1)).expect("step 0");
        assert!(got.corners[2].tyre_load_n == 0.0);
        assert_eq!(inbox.rejected(), 1, "the NaN state");
        let late = inbox.next(1, Duration::from_millis(20));
        assert!(
            matches!(late, Err(BusError::Timeout { step: 1, .. })),
            "{late:?}"
        );
    }
    // Every port and node of the prefix is gone: leave nothing in shared memory.
    assert!(remove_domain_segment(&config));
}

/// The mode bits of a file.
fn mode_of(path: &std::path::Path) -> u32 {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::metadata(path)
        .expect("metadata")
        .permissions()
        .mode()
        & 0o777
}

#[test]
fn iceoryx2_names_the_domain_segment_as_we_expect_and_takes_one_made_owner_only() {
    // Left to itself, iceoryx2 creates the segment at the expected path, open to everyone.
    let run_id: RunId = 0x7e5a_0000_0000_0000 | u64::from(std::process::id());
    let prefix = run_prefix(run_id);
    let config = run_config(&prefix).expect("config");
    {
        let _node = node(&config, "test").expect("node");
        let path = domain_segment_path(&prefix);
        assert!(path.exists(), "iceoryx2 made no {}", path.display());
        assert_eq!(mode_of(&path), 0o666, "iceoryx2 0.10's own mode");
    }
    assert!(remove_domain_segment(&config));
    // Made first, owner-only: iceoryx2 opens it, counts nodes in it, and never widens it.
    let run_id: RunId = 0x7e5b_0000_0000_0000 | u64::from(std::process::id());
    let prefix = run_prefix(run_id);
    let config = run_config(&prefix).expect("config");
    let segment = create_domain_segment(&prefix).expect("create");
    let path = segment.path.clone();
    assert_eq!(mode_of(&path), 0o600);
    assert!(domain_segment_in_use(&prefix), "held by its creator");
    {
        let _a = node(&config, "a").expect("first node");
        let _b = node(&config, "b").expect("second node");
        let topic = topics::current_command(Corner::FrontRight);
        let _created = topic.create(&_a).expect("a service");
        assert_eq!(mode_of(&path), 0o600, "widened by iceoryx2");
    }
    assert!(
        create_domain_segment(&prefix).is_err(),
        "an existing segment is never taken over"
    );
    drop(segment);
    assert!(!domain_segment_in_use(&prefix), "released with its guard");
    assert!(remove_domain_segment(&config));
}
