//! How the actuator hears from each corner's controller over the bus: the policy that decides when
//! a late controller is waited for, when its corner goes passive because it stalls or died, and
//! when a stalled one is taken back. Pure: the role feeds it what it sees.

use std::time::Duration;

use emsus_types::samples::CurrentCommand;

/// How the actuator hears from a corner's controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Link {
    /// Every command is waited for.
    Live,
    /// Alive but silent for longer than the stall limit: zero current, and no waiting, until it
    /// answers again.
    Stalled,
    /// Its process is gone: zero current to the end.
    Retired,
}

/// What a waiting actuator concludes of a controller whose command is late: `alive` is what
/// iceoryx2's dead-node detection said (`None`: it could not tell, which never retires a corner),
/// `out_for` how long the state the command answers has been out, `stall` the stall limit.
pub fn verdict(alive: Option<bool>, out_for: Duration, stall: Duration) -> Link {
    match alive {
        Some(false) => Link::Retired,
        _ if out_for >= stall => Link::Stalled,
        _ => Link::Live,
    }
}

/// The links of the four corners, and the late commands dropped.
#[derive(Debug, Clone)]
pub struct Links {
    links: [Link; 4],
    stale: u64,
}

impl Default for Links {
    fn default() -> Self {
        Self {
            links: [Link::Live; 4],
            stale: 0,
        }
    }
}

impl Links {
    /// Corner `i`'s link.
    pub fn get(&self, i: usize) -> Link {
        self.links[i]
    }

    /// Sets corner `i`'s link (the verdict of a wait).
    pub fn set(&mut self, i: usize, link: Link) {
        self.links[i] = link;
    }

    /// At step `k`, what a stalled corner `i` sent meanwhile (`next` gives its waiting commands
    /// one by one): its command of step `k` if there is one. It is taken back once it answers `k`
    /// or the step before (it is current again); what it sent for older steps is dropped and
    /// counted, never used.
    pub fn take_back<E>(
        &mut self,
        i: usize,
        k: u64,
        mut next: impl FnMut() -> Result<Option<CurrentCommand>, E>,
    ) -> Result<Option<f64>, E> {
        let (mut command, mut current) = (None, false);
        while let Some(c) = next()? {
            match c.step {
                s if s == k => command = Some(c.current_a),
                s if s + 1 == k => current = true,
                _ => self.stale += 1,
            }
        }
        if command.is_some() || current {
            self.links[i] = Link::Live;
        }
        Ok(command)
    }

    /// Late commands dropped so far.
    pub fn stale(&self) -> u64 {
        self.stale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    fn command(step: u64) -> CurrentCommand {
        CurrentCommand {
            step,
            current_a: step as f64,
            ..CurrentCommand::default()
        }
    }

    #[test]
    fn a_dead_controller_retires_and_a_silent_one_stalls_after_the_limit() {
        assert_eq!(verdict(Some(false), MS, 200 * MS), Link::Retired);
        assert_eq!(verdict(Some(true), 199 * MS, 200 * MS), Link::Live);
        assert_eq!(verdict(Some(true), 200 * MS, 200 * MS), Link::Stalled);
        // A listing that failed says nothing: never retired, still stalls.
        assert_eq!(verdict(None, MS, 200 * MS), Link::Live);
        assert_eq!(verdict(None, 300 * MS, 200 * MS), Link::Stalled);
    }

    #[test]
    fn a_stalled_controller_is_taken_back_once_current_and_older_commands_are_dropped() {
        let mut links = Links::default();
        links.set(2, Link::Stalled);
        let mut waiting = vec![command(3), command(5)];
        let got = links
            .take_back(2, 10, || Ok::<_, ()>(waiting.pop()))
            .expect("no error");
        assert_eq!(got, None);
        assert_eq!(links.get(2), Link::Stalled, "only old steps");
        assert_eq!(links.stale(), 2);
        let mut waiting = vec![command(9)];
        let got = links.take_back(2, 10, || Ok::<_, ()>(waiting.pop()));
        assert_eq!(got, Ok(None));
        assert_eq!(links.get(2), Link::Live, "it answered the step before");
        links.set(1, Link::Stalled);
        let mut waiting = vec![command(10), command(4)];
        assert_eq!(
            links.take_back(1, 10, || Ok::<_, ()>(waiting.pop())),
            Ok(Some(10.0))
        );
        assert_eq!((links.get(1), links.stale()), (Link::Live, 3));
    }
}
