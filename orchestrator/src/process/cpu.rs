//! The CPU time an experiment's rounds cost: the agents' (every thread,
//! user and system) and the orchestrator's own, each over the wall time of
//! the same window, as "cores busy".
//!
//! The source is the kernel's CPU clock of a whole process
//! (`clock_getcpuclockid` + `clock_gettime`): it is the scheduler's
//! nanosecond runtime (the first field of `/proc/<pid>/task/*/schedstat`)
//! summed by the kernel over the live threads *and* the ones that exited,
//! read in one system call. Summing the schedstat files by hand would miss
//! a thread that ends inside the window (its time leaves with it), and
//! `/proc/<pid>/stat`'s utime + stime count only in 10 ms ticks, too
//! coarse for a case of a few tens of milliseconds.
//!
//! The window of experiment `e` runs, per agent, from the start signal
//! (or, after the first experiment, the arrival of its statistics of
//! experiment `e - 1`) to the arrival of its statistics of `e`, the
//! message it sends right after its last round; its wall time is from the
//! earliest start to the latest arrival. For the bench's exchange-only
//! rounds that is the window of `rounds_per_second` (each agent's start
//! signal to its last round), seen from the orchestrator: it adds the
//! delivery of the start signal and of the statistics, and the
//! orchestrator's own delay in reading them (a real run's also holds each
//! experiment's set-up before its round 0). Every CPU reading and the wall
//! clock are taken at the same instants, so the ratio is of one interval
//! even when the orchestrator reads late.

use std::path::Path;
use std::time::{Duration, Instant};

/// CPU time of process `pid` (every thread it has or had), ns; `None`
/// when the process is gone or its clock cannot be read.
pub fn process_cpu_ns(pid: u32) -> Option<u64> {
    let pid = libc::pid_t::try_from(pid).ok()?;
    let mut clock: libc::clockid_t = 0;
    // SAFETY: `clock` is a valid place for the clock id.
    if unsafe { libc::clock_getcpuclockid(pid, &mut clock) } != 0 {
        return None;
    }
    read_clock(clock)
}

/// CPU time of this process (every thread), ns.
pub fn own_cpu_ns() -> Option<u64> {
    read_clock(libc::CLOCK_PROCESS_CPUTIME_ID)
}

fn read_clock(clock: libc::clockid_t) -> Option<u64> {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid timespec to write to.
    if unsafe { libc::clock_gettime(clock, &mut t) } != 0 {
        return None;
    }
    Some(u64::try_from(t.tv_sec).ok()? * 1_000_000_000 + u64::try_from(t.tv_nsec).ok()?)
}

/// Whether process `pid` runs `program`: its `/proc/<pid>/exe` is that
/// file. An agent started through `ip netns exec` is (that command
/// replaces itself with the agent); one started through `ssh` or `sudo`
/// is not (the pid is the launcher's, and the agent's CPU is elsewhere).
/// A program replaced on disk since it started reads "… (deleted)" there
/// and is not recognised either: no figure rather than a wrong one.
pub fn runs_program(pid: u32, program: &Path) -> bool {
    let exe = std::fs::read_link(format!("/proc/{pid}/exe"));
    match (exe, std::fs::canonicalize(program)) {
        (Ok(exe), Ok(program)) => exe == program,
        _ => false,
    }
}

/// What one experiment's rounds cost in CPU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CpuUse {
    /// Wall time of the window.
    pub window: Duration,
    /// The agents' CPU time over the window's wall time; `None` when some
    /// agent's CPU cannot be read from this host (started through a launch
    /// prefix such as ssh, or started by someone else).
    pub agents_cores_busy: Option<f64>,
    /// The orchestrator's CPU time over the window's wall time.
    pub orchestrator_cores_busy: Option<f64>,
}

/// One reading: when, the agent's CPU time and the orchestrator's.
#[derive(Debug, Clone, Copy)]
struct Sample {
    at: Instant,
    agent_ns: Option<u64>,
    own_ns: Option<u64>,
}

/// Readings of every agent at the start signal and at each experiment's
/// end.
#[derive(Debug)]
pub struct Meter {
    /// Per agent: its pid when its CPU clock is this host's to read.
    pids: Vec<Option<u32>>,
    /// Per agent: the start signal, then one reading per experiment.
    marks: Vec<Vec<Option<Sample>>>,
}

impl Meter {
    /// A meter for `agents` agents running `experiments` experiments.
    pub fn new(agents: usize, experiments: usize) -> Self {
        Self {
            pids: vec![None; agents],
            marks: vec![vec![None; experiments + 1]; agents],
        }
    }

    /// Reads every agent at the start signal; `pids[i]` is agent `i`'s
    /// process when its CPU clock can be read (see [`runs_program`]).
    pub fn start(&mut self, pids: Vec<Option<u32>>) {
        self.pids = pids;
        for i in 0..self.pids.len() {
            self.mark(i, 0);
        }
    }

    /// Reads agent `agent` as its statistics of `experiment` arrive.
    pub fn done(&mut self, agent: usize, experiment: usize) {
        self.mark(agent, experiment + 1);
    }

    fn mark(&mut self, agent: usize, slot: usize) {
        let Some(m) = self.marks.get_mut(agent).and_then(|m| m.get_mut(slot)) else {
            return;
        };
        let at = Instant::now();
        let agent_ns = self.pids[agent].and_then(process_cpu_ns);
        *m = Some(Sample {
            at,
            agent_ns,
            own_ns: own_cpu_ns(),
        });
    }

    /// The CPU use of `experiment`; `None` until every agent has sent its
    /// statistics of it.
    pub fn usage(&self, experiment: usize) -> Option<CpuUse> {
        let spans: Vec<(Sample, Sample)> = self
            .marks
            .iter()
            .map(|m| {
                Some((
                    *m.get(experiment)?.as_ref()?,
                    *m.get(experiment + 1)?.as_ref()?,
                ))
            })
            .collect::<Option<_>>()?;
        let first = spans.iter().map(|(s, _)| *s).min_by_key(|s| s.at)?;
        let last = spans.iter().map(|(_, e)| *e).max_by_key(|e| e.at)?;
        let window = last.at.duration_since(first.at);
        let secs = window.as_secs_f64();
        if secs <= 0.0 {
            return None;
        }
        let agents_ns = spans
            .iter()
            .map(|(s, e)| Some(e.agent_ns?.saturating_sub(s.agent_ns?)))
            .sum::<Option<u64>>();
        let own_ns = last.own_ns?.checked_sub(first.own_ns?);
        Some(CpuUse {
            window,
            agents_cores_busy: agents_ns.map(|ns| ns as f64 / 1e9 / secs),
            orchestrator_cores_busy: own_ns.map(|ns| ns as f64 / 1e9 / secs),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spins until this thread's CPU clock moved by `ns`.
    fn spin_for_cpu(ns: u64) {
        let now = || read_clock(libc::CLOCK_THREAD_CPUTIME_ID).unwrap();
        let start = now();
        let mut x = 0u64;
        while now() - start < ns {
            x = std::hint::black_box(x.wrapping_add(1));
        }
    }

    #[test]
    fn a_process_clock_grows_with_its_work_and_keeps_exited_threads() {
        let me = std::process::id();
        let before = process_cpu_ns(me).expect("own clock by pid");
        spin_for_cpu(2_000_000);
        let after = process_cpu_ns(me).unwrap();
        assert!(after > before, "{before} -> {after}");
        // a thread's time stays in the process's clock after it exits
        let before = own_cpu_ns().unwrap();
        let spent = std::thread::spawn(|| {
            spin_for_cpu(2_000_000);
            read_clock(libc::CLOCK_THREAD_CPUTIME_ID).unwrap()
        })
        .join()
        .unwrap();
        let after = own_cpu_ns().unwrap();
        assert!(
            after - before >= spent,
            "{before} -> {after}, thread {spent}"
        );
    }

    #[test]
    fn another_process_is_read_and_recognised_by_its_program() {
        let sh = Path::new("/bin/sh");
        let mut child = std::process::Command::new(sh)
            .args(["-c", "while :; do :; done"])
            .spawn()
            .unwrap();
        let pid = child.id();
        let first = process_cpu_ns(pid).expect("a child's clock");
        // a watchdog, not a timing bound: the child spins from the start
        let deadline = Instant::now() + Duration::from_secs(30);
        let mut grew = false;
        while Instant::now() < deadline && !grew {
            std::thread::sleep(Duration::from_millis(5));
            grew = process_cpu_ns(pid).unwrap() > first;
        }
        assert!(runs_program(pid, sh));
        assert!(!runs_program(pid, &std::env::current_exe().unwrap()));
        assert!(runs_program(
            std::process::id(),
            &std::env::current_exe().unwrap()
        ));
        child.kill().unwrap();
        child.wait().unwrap();
        assert!(grew, "the spinning child's CPU time never grew");
        // a reaped process has no clock
        assert_eq!(process_cpu_ns(pid), None);
    }

    #[test]
    fn usage_needs_every_agent_and_sums_them() {
        let mut m = Meter::new(2, 2);
        let me = std::process::id();
        m.start(vec![Some(me), Some(me)]);
        assert_eq!(m.usage(0), None, "no statistics yet");
        m.done(0, 0);
        assert_eq!(m.usage(0), None, "agent 1 is missing");
        spin_for_cpu(2_000_000);
        m.done(1, 0);
        let u = m.usage(0).unwrap();
        // both "agents" are this process: each counts its spin
        assert!(u.agents_cores_busy.unwrap() > 0.0, "{u:?}");
        assert!(u.orchestrator_cores_busy.unwrap() > 0.0, "{u:?}");
        assert!(u.window > Duration::ZERO);
        // an agent whose CPU this host cannot read: no agents' figure
        let mut m = Meter::new(2, 1);
        m.start(vec![Some(me), None]);
        spin_for_cpu(1_000_000);
        m.done(0, 0);
        m.done(1, 0);
        let u = m.usage(0).unwrap();
        assert_eq!(u.agents_cores_busy, None);
        assert!(u.orchestrator_cores_busy.unwrap() > 0.0);
        // out-of-range reports are ignored, not a panic
        m.done(5, 0);
        m.done(0, 9);
    }
}
