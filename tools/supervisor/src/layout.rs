//! Where the roles run: the CPU layout on a small machine, each role's mates, and the default
//! wait strategy.

use std::collections::BTreeMap;

use emsus_bus::WaitStrategy;
use emsus_types::{Corner, Role};

/// The CPU of each role when the machine has fewer CPUs than the six roles on the critical path
/// (plant, four controllers, actuator), else none.
///
/// Measured on two cores (`emsus bench`): yielding processes that share a core take turns, and
/// the pipeline runs best with the plant and two controllers on one core and the actuator and the
/// other two on the other: about 40 000 steps/s against 35 000 unpinned. A round robin over
/// plant, actuator, FL, RL, FR, RR gives exactly that; the road and the logger, off the critical
/// path, go on the last CPU (on two cores the actuator's): with the logger recording, 43 300
/// steps/s there against 41 100 to 42 600 unpinned and 41 200 to 42 900 beside the plant.
pub fn cpu_layout(pin: bool) -> BTreeMap<Role, usize> {
    let cpus = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let order = [
        Role::Plant,
        Role::Actuator,
        Role::Controller(Corner::FrontLeft),
        Role::Controller(Corner::RearLeft),
        Role::Controller(Corner::FrontRight),
        Role::Controller(Corner::RearRight),
    ];
    if !pin || cpus >= order.len() || cpus < 2 {
        return BTreeMap::new();
    }
    let mut layout: BTreeMap<Role, usize> = order
        .iter()
        .enumerate()
        .map(|(i, r)| (*r, i % cpus))
        .collect();
    layout.insert(Role::Road, cpus - 1);
    layout.insert(Role::Logger, cpus - 1);
    layout.insert(Role::Sensor, cpus - 1);
    layout
}

/// The other critical-path roles pinned to the same CPU as `role` (see
/// [`emsus_types::role::spin_rule`]). The road and the logger, off the critical path and asleep
/// between polls, are not: the scheduler lets them in when they wake.
pub fn mates(layout: &BTreeMap<Role, usize>, role: Role) -> Vec<Role> {
    let critical = |r: &Role| !matches!(r, Role::Road | Role::Logger | Role::Sensor);
    let Some(cpu) = layout.get(&role).filter(|_| critical(&role)) else {
        return Vec::new();
    };
    layout
        .iter()
        .filter(|&(r, c)| c == cpu && *r != role && critical(r))
        .map(|(r, _)| *r)
        .collect()
}

/// The wait strategy of a run without `--wait`: yield as fast as possible, hybrid when paced.
///
/// Measured with `emsus bench` on two cores: yield is the fastest (about 55 000 steps/s against
/// 50 000 for hybrid, whose publishers also notify an event service after every send, for
/// subscribers that may be asleep). A paced run waits most of each step for the wall clock, so
/// there the roles should sleep, not poll: hybrid yields for 200 us, then blocks.
pub fn default_wait(realtime: bool) -> WaitStrategy {
    if realtime {
        WaitStrategy::Hybrid
    } else {
        WaitStrategy::Yield
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mates_are_the_other_critical_roles_on_the_same_cpu() {
        let fl = Role::Controller(Corner::FrontLeft);
        let fr = Role::Controller(Corner::FrontRight);
        let rl = Role::Controller(Corner::RearLeft);
        let rr = Role::Controller(Corner::RearRight);
        let layout: BTreeMap<Role, usize> = [
            (Role::Plant, 0),
            (fl, 0),
            (fr, 0),
            (Role::Actuator, 1),
            (rl, 1),
            (rr, 1),
            (Role::Road, 1),
        ]
        .into_iter()
        .collect();
        assert_eq!(mates(&layout, Role::Plant), vec![fl, fr]);
        // The road shares the CPU but is off the critical path.
        assert_eq!(mates(&layout, Role::Actuator), vec![rl, rr]);
        assert_eq!(mates(&layout, rl), vec![rr, Role::Actuator]);
        assert!(mates(&layout, Role::Logger).is_empty());
        assert!(
            mates(&layout, Role::Road).is_empty(),
            "off the critical path"
        );
        let mut with_logger = layout.clone();
        with_logger.insert(Role::Logger, 1);
        assert_eq!(mates(&with_logger, Role::Actuator), vec![rl, rr]);
        assert!(mates(&BTreeMap::new(), Role::Plant).is_empty());
    }
}
