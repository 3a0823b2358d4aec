//! Who may publish on a port of ours. Every process opens the run's services by name, so
//! anyone on the machine can publish a torque to the plant or a gain set to the controller: a
//! user's stray script, a second tool. A sample's iceoryx2 header names its publisher, and the
//! service's dynamic configuration names that publisher's port and node, whose id holds the
//! pid: enough to tell the run's own peer from a stranger without the peer's cooperation.

use iceoryx2::identifiers::UniquePublisherId;

use crate::os::procfs;
use wire::Role;

/// What makes a publisher the run's own peer: its port carries the peer role's name, and its
/// process was started as [`Launcher`] says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PublisherRule {
    /// The role whose name the publisher's port must carry (ports are named after their role).
    pub role: Role,
    /// Who must have started the publisher's process.
    pub launcher: Launcher,
}

/// Who started a publisher's process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Launcher {
    /// Anyone: a stack started by hand, without a supervisor, trusts the port name alone.
    Anyone,
    /// The process with this pid (the supervisor): its children, a restarted one included.
    ChildOf(i32),
    /// This process itself, or another process running its program (the supervisor and
    /// `supervisor gains`, which is the same binary).
    ProcessOrItsProgram(i32),
}

impl PublisherRule {
    /// The run's controller: started by the supervisor `supervisor_pid` (each restart too),
    /// or, in a stack started by hand, any port named `controller`. The plant takes torque
    /// only from it, and the supervisor records only its torque.
    pub fn controller(supervisor_pid: Option<i32>) -> Self {
        Self {
            role: Role::Controller,
            launcher: supervisor_pid.map_or(Launcher::Anyone, Launcher::ChildOf),
        }
    }

    /// The run's supervisor `supervisor_pid`, or `supervisor gains` (its program) handing over
    /// a set; in a stack started by hand, any port named `supervisor`. The controller takes
    /// gain sets only from them.
    pub fn supervisor(supervisor_pid: Option<i32>) -> Self {
        Self {
            role: Role::Supervisor,
            launcher: supervisor_pid.map_or(Launcher::Anyone, Launcher::ProcessOrItsProgram),
        }
    }

    /// Whether a publisher whose port is named `port_name`, in process `pid`, is the peer.
    pub fn admits(&self, port_name: &[u8], pid: i32) -> bool {
        if port_name != self.role.as_str().as_bytes() {
            return false;
        }
        match self.launcher {
            Launcher::Anyone => true,
            Launcher::ChildOf(parent) => procfs::parent_pid(pid) == Some(parent),
            Launcher::ProcessOrItsProgram(owner) => {
                pid == owner || procfs::same_program(pid, owner)
            }
        }
    }
}

/// How many publishers' verdicts are kept. More publishers than this on one service (a
/// restarting controller, a few strangers) only cost a fresh look-up each.
const VERDICTS: usize = 16;

/// The verdicts on the publishers seen so far, so that each is looked up once (the look-up
/// scans the dynamic configuration and reads /proc). A fixed table: no allocation.
#[derive(Debug, Clone)]
pub struct Provenance {
    rule: PublisherRule,
    verdicts: [Option<(UniquePublisherId, bool)>; VERDICTS],
    /// The slot the next new verdict overwrites once the table is full.
    next: usize,
}

impl Provenance {
    pub fn new(rule: PublisherRule) -> Self {
        Self {
            rule,
            verdicts: [None; VERDICTS],
            next: 0,
        }
    }

    /// The rule it applies.
    pub fn rule(&self) -> PublisherRule {
        self.rule
    }

    /// The cached verdict on `publisher`, or else `look_up(rule)`'s, cached when it found the
    /// publisher (`Some`): a publisher gone from the configuration is a stranger now, but is
    /// looked up again should it ever send again.
    pub fn judge(
        &mut self,
        publisher: UniquePublisherId,
        look_up: impl FnOnce(&PublisherRule) -> Option<bool>,
    ) -> bool {
        if let Some((_, trusted)) = self
            .verdicts
            .iter()
            .flatten()
            .find(|(p, _)| *p == publisher)
        {
            return *trusted;
        }
        let Some(trusted) = look_up(&self.rule) else {
            return false;
        };
        self.verdicts[self.next] = Some((publisher, trusted));
        self.next = (self.next + 1) % VERDICTS;
        trusted
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_port_name_must_be_the_roles() {
        let me = std::process::id() as i32;
        let rule = PublisherRule {
            role: Role::Controller,
            launcher: Launcher::Anyone,
        };
        assert!(rule.admits(b"controller", me));
        assert!(!rule.admits(b"plant", me));
        assert!(!rule.admits(b"controller2", me));
    }

    #[test]
    fn a_child_of_the_launcher_is_admitted_and_the_launcher_itself_is_not() {
        let me = std::process::id() as i32;
        let parent = std::os::unix::process::parent_id() as i32;
        let child_of = |pid| PublisherRule {
            role: Role::Controller,
            launcher: Launcher::ChildOf(pid),
        };
        assert!(child_of(parent).admits(b"controller", me));
        assert!(!child_of(me).admits(b"controller", me));
        assert!(!child_of(parent).admits(b"controller", parent));
    }

    #[test]
    fn the_supervisor_and_its_program_are_admitted_and_a_stranger_is_not() {
        let me = std::process::id() as i32;
        let parent = std::os::unix::process::parent_id() as i32;
        let rule = PublisherRule {
            role: Role::Supervisor,
            launcher: Launcher::ProcessOrItsProgram(me),
        };
        assert!(rule.admits(b"supervisor", me));
        assert!(!rule.admits(b"supervisor", parent), "cargo or a shell");
    }
}
