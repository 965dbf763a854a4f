//! `cpsgd clean`, and the same check at the start of every process run:
//! remove the shared memory and iceoryx2 files left by cpsgd runs whose
//! orchestrator is dead. Only cpsgd's own prefix family is touched, and a
//! run whose orchestrator is alive is left alone.

use crate::failure::CmdResult;
use node::protocol::cleanup;

/// What was removed of one dead run.
#[derive(Debug)]
pub struct Removed {
    /// The run's prefix.
    pub prefix: String,
    /// Its orchestrator's pid.
    pub pid: u32,
    /// Files and folders removed.
    pub files: usize,
}

/// Removes the leftovers of every dead cpsgd run on this host.
pub fn remove_dead_runs() -> Vec<Removed> {
    let mut out = Vec::new();
    for (prefix, pid) in cleanup::run_prefixes() {
        if cleanup::pid_alive(pid) {
            continue;
        }
        let files = cleanup::remove_run(&prefix).len();
        tracing::info!(%prefix, pid, files, "removed the leftovers of a dead run");
        out.push(Removed { prefix, pid, files });
    }
    out
}

/// Says what [`remove_dead_runs`] removed, on stderr.
pub fn report(removed: &[Removed]) {
    for r in removed {
        eprintln!(
            "note: removed {} leftover file(s) of an earlier cpsgd run (prefix {}, pid {} is gone)",
            r.files, r.prefix, r.pid
        );
    }
}

/// `cpsgd clean`.
pub fn clean() -> CmdResult {
    let removed = remove_dead_runs();
    if removed.is_empty() {
        say!("nothing to clean: no leftovers of dead cpsgd runs");
    } else {
        for r in &removed {
            say!(
                "removed {} file(s) of run {} (pid {} is gone)",
                r.files,
                r.prefix,
                r.pid
            );
        }
    }
    let alive: Vec<_> = cleanup::run_prefixes()
        .into_iter()
        .filter(|(_, pid)| cleanup::pid_alive(*pid))
        .collect();
    for (p, pid) in alive {
        say!("left alone: run {p} (pid {pid} is still running)");
    }
    Ok(())
}
