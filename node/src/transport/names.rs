//! Names and sizes of a run's iceoryx2 resources, derived from the graph
//! and the config so that every process asks for the same.

/// Service of agent `i`'s outgoing messages.
pub fn outbox(i: usize) -> String {
    format!("cpsgd/out/{i}")
}

/// Event service that wakes agent `i` when a neighbour has sent.
pub fn inbox_event(i: usize) -> String {
    format!("cpsgd/wake/{i}")
}

/// Service of every agent's telemetry to the orchestrator.
pub const TELEMETRY: &str = "cpsgd/telemetry";

/// Messages a subscriber may hold per neighbour: round k and k+1 can be
/// queued at once (a neighbour is at most one round ahead), plus margin.
pub const OUTBOX_BUFFER: usize = 4;

/// Rounds of a neighbour's messages a subscriber holds on a graph that
/// changes. There a neighbour may run several rounds ahead (its next
/// rounds need other agents, not this one), and the queue also holds what
/// it sent to others (publishing is to every subscriber). A neighbour
/// further ahead than this would make the queue drop the oldest message,
/// which then fails the round check, loudly.
pub const CHANGING_ROUNDS: usize = 16;

/// The subscriber buffer of every outbox of `plan`: [`OUTBOX_BUFFER`] on a
/// fixed graph; on a changing one [`CHANGING_ROUNDS`] rounds of up to one
/// message per edge of the busiest agent plus its shared one.
pub fn outbox_buffer(plan: &shared::config::Plan) -> usize {
    match plan.changing_graph() {
        None => OUTBOX_BUFFER,
        Some(_) => {
            let busiest = (0..plan.agents()).map(|i| plan.graph.degree(i)).max();
            OUTBOX_BUFFER.max(CHANGING_ROUNDS * (1 + busiest.unwrap_or(0)))
        }
    }
}

/// Outside subscribers an outbox has room for (iceoryx2's own tools, such
/// as `iox2 service hz`), beyond the agent's neighbours.
pub const OBSERVERS: usize = 1;

/// Where a run folder keeps the iceoryx2 config of its prefix: `iox2`
/// started in `<run>/iceoryx2` reads `config/iceoryx2.toml`.
pub const OBSERVER_DIR: &str = "iceoryx2";

/// The config file below [`OBSERVER_DIR`].
pub const OBSERVER_CONFIG: &str = "config/iceoryx2.toml";

/// Telemetry samples queued per agent before a node waits for the
/// orchestrator.
pub const TELEMETRY_BUFFER: usize = 256;

/// Prefix family of every cpsgd run: `cpsgd<pid>x<random>_`.
pub const PREFIX_FAMILY: &str = "cpsgd";

/// A fresh prefix for a run of process `pid`: the family, the pid (so a
/// later run can tell whether its owner is alive) and 64 random bits.
pub fn new_prefix(pid: u32) -> String {
    use std::hash::{BuildHasher, RandomState};
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let r = RandomState::new().hash_one((pid, t));
    format!("{PREFIX_FAMILY}{pid}x{r:016x}_")
}

/// The pid encoded in a prefix (or a file name starting with one).
pub fn prefix_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix(PREFIX_FAMILY)?;
    let (pid, rest) = rest.split_once('x')?;
    let rand = rest.get(..16)?;
    if rest.as_bytes().get(16) != Some(&b'_') || !rand.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    pid.parse().ok()
}

/// The prefix a file name starts with, if it is one of ours.
pub fn prefix_of(name: &str) -> Option<&str> {
    prefix_pid(name)?;
    let x = name.find('x')?;
    name.get(..x + 18)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes_carry_the_pid_and_differ() {
        let a = new_prefix(4242);
        let b = new_prefix(4242);
        assert_ne!(a, b);
        assert_eq!(prefix_pid(&a), Some(4242));
        assert_eq!(prefix_of(&format!("{a}abc.dynamic")), Some(a.as_str()));
        assert_eq!(prefix_pid("cpsgd12x_"), None);
        assert_eq!(prefix_pid("iox2_foo"), None);
    }
}
