//! Throw-away hosts on one machine: network namespaces joined by veth pairs
//! to a bridge that lives in a namespace of its own, so nothing touches
//! the machine's own interfaces or routes and nothing is routed outside.
//! The orchestrator gets a namespace too. Names carry the test process's
//! pid and a counter, so parallel tests (and other test runs on the same
//! machine) never meet; the guard deletes every namespace, and kills what
//! still runs in it, when it drops, also when the test failed.
//!
//! Needs root (CI runs as root); [`TestNet::new`] returns `None`
//! elsewhere, and a test then says it did not run (with `CI` set, it
//! fails instead).

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};

/// One throw-away network.
#[derive(Debug)]
pub struct TestNet {
    /// Namespace of the bridge.
    switch: String,
    /// Namespace of the orchestrator, at 10.77.0.254.
    pub orchestrator: String,
    /// Namespaces of the hosts, host `k` at 10.77.0.(k+1).
    pub hosts: Vec<String>,
}

/// Runs `ip ARGS…`; panics with its stderr when it fails.
fn ip(args: &[&str]) {
    let o = Command::new("ip")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("run ip");
    assert!(
        o.status.success(),
        "ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Whether this process may create network namespaces.
fn can_create() -> bool {
    // SAFETY: geteuid has no arguments and cannot fail.
    let root = unsafe { libc::geteuid() } == 0;
    root && Command::new("ip")
        .arg("-V")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

impl TestNet {
    /// `hosts` namespaces on one bridge, plus the orchestrator's; `None`
    /// without root (a developer's machine), after saying so.
    pub fn new(tag: &str, hosts: usize) -> Option<Self> {
        if !can_create() {
            // CI has both: there a test that cannot run fails
            assert!(
                std::env::var_os("CI").is_none(),
                "network namespaces need root and iproute2, and CI is set"
            );
            eprintln!("skipped: network namespaces need root and iproute2 (CI has both)");
            return None;
        }
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        let base = format!(
            "cpsgd-{}-{}-{tag}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        );
        let net = Self {
            switch: format!("{base}-sw"),
            orchestrator: format!("{base}-o"),
            hosts: (0..hosts).map(|k| format!("{base}-h{k}")).collect(),
        };
        // from here on the guard removes whatever was made
        ip(&["netns", "add", &net.switch]);
        ip(&["-n", &net.switch, "link", "add", "br0", "type", "bridge"]);
        ip(&["-n", &net.switch, "link", "set", "br0", "up"]);
        let members: Vec<(String, String)> =
            std::iter::once((net.orchestrator.clone(), "254".to_string()))
                .chain(
                    net.hosts
                        .iter()
                        .enumerate()
                        .map(|(k, h)| (h.clone(), (k + 1).to_string())),
                )
                .collect();
        for (k, (ns, last)) in members.iter().enumerate() {
            ip(&["netns", "add", ns]);
            let port = format!("p{k}");
            ip(&[
                "-n",
                &net.switch,
                "link",
                "add",
                &port,
                "type",
                "veth",
                "peer",
                "name",
                "eth0",
                "netns",
                ns,
            ]);
            ip(&["-n", &net.switch, "link", "set", &port, "master", "br0"]);
            ip(&["-n", &net.switch, "link", "set", &port, "up"]);
            ip(&[
                "-n",
                ns,
                "addr",
                "add",
                &format!("10.77.0.{last}/24"),
                "dev",
                "eth0",
            ]);
            ip(&["-n", ns, "link", "set", "eth0", "up"]);
            ip(&["-n", ns, "link", "set", "lo", "up"]);
        }
        Some(net)
    }

    /// The address of host `k`.
    pub fn address(&self, k: usize) -> String {
        format!("10.77.0.{}", k + 1)
    }

    /// Every namespace of this network.
    fn all(&self) -> impl Iterator<Item = &String> {
        self.hosts.iter().chain([&self.orchestrator, &self.switch])
    }

    /// Limits what host `k` sends to `rate` (e.g. `100mbit`) with the
    /// kernel's token bucket filter.
    pub fn limit_rate(&self, k: usize, rate: &str) {
        let o = Command::new("ip")
            .args([
                "netns",
                "exec",
                &self.hosts[k],
                "tc",
                "qdisc",
                "add",
                "dev",
                "eth0",
                "root",
                "tbf",
                "rate",
                rate,
                "burst",
                "64kb",
                "latency",
                "200ms",
            ])
            .output()
            .expect("run tc");
        assert!(
            o.status.success(),
            "tc: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }

    /// A command run in the orchestrator's namespace.
    pub fn in_orchestrator(&self, program: &Path) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.orchestrator]).arg(program);
        c
    }

    /// A hosts file placing `agents[k]` on host `k`, from port
    /// `first_port(k)` on where given; `orchestrator`: the orchestrator's
    /// address stated (else found by route).
    pub fn hosts_file(
        &self,
        agents: &[&[usize]],
        orchestrator: bool,
        first_port: Option<fn(usize) -> u16>,
    ) -> String {
        let mut s = String::new();
        if orchestrator {
            s += "orchestrator = \"10.77.0.254\"\n";
        }
        for (k, a) in agents.iter().enumerate() {
            let port = first_port.map_or(String::new(), |p| format!("port = {}\n", p(k)));
            s += &format!(
                "[[host]]\nname = \"h{k}\"\nlaunch = [\"ip\", \"netns\", \"exec\", \"{}\"]\naddress = \"{}\"\n{port}agents = {a:?}\n",
                self.hosts[k],
                self.address(k)
            );
        }
        s
    }

    /// `cpsgd run CFG --hosts HOSTS --out OUT -q EXTRA…` in the
    /// orchestrator's namespace, stdin closed, `RUST_LOG` unset.
    pub fn cpsgd_run(&self, cfg: &Path, hosts: &Path, out: &Path, extra: &[&str]) -> Command {
        let mut c = self.in_orchestrator(&crate::support::cpsgd_bin());
        c.arg("run")
            .arg(cfg)
            .arg("--hosts")
            .arg(hosts)
            .arg("--out")
            .arg(out)
            .arg("-q")
            .args(extra)
            .env_remove("RUST_LOG")
            .stdin(Stdio::null());
        c
    }

    /// [`TestNet::cpsgd_run`], started, its output piped.
    pub fn start_cpsgd_run(
        &self,
        cfg: &Path,
        hosts: &Path,
        out: &Path,
        extra: &[&str],
    ) -> crate::support::KillOnDrop {
        let mut c = self.cpsgd_run(cfg, hosts, out, extra);
        c.stdout(Stdio::piped()).stderr(Stdio::piped());
        crate::support::KillOnDrop(Some(c.spawn().expect("spawn cpsgd")))
    }

    /// Pids of processes still running in this network's namespaces.
    pub fn pids(&self) -> Vec<u32> {
        let mut out = Vec::new();
        for ns in self.all() {
            if let Ok(o) = Command::new("ip").args(["netns", "pids", ns]).output() {
                out.extend(
                    String::from_utf8_lossy(&o.stdout)
                        .split_whitespace()
                        .filter_map(|p| p.parse::<u32>().ok()),
                );
            }
        }
        out
    }

    /// Whether a namespace of this network still exists.
    pub fn exists(names: &[String]) -> bool {
        let o = Command::new("ip").args(["netns", "list"]).output();
        let list = o
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
            .unwrap_or_default();
        list.lines()
            .filter_map(|l| l.split_whitespace().next())
            .any(|n| names.iter().any(|m| m == n))
    }

    /// Names of every namespace (to check after the guard dropped).
    pub fn names(&self) -> Vec<String> {
        self.all().cloned().collect()
    }
}

impl Drop for TestNet {
    fn drop(&mut self) {
        for p in self.pids() {
            // SAFETY: killing a process left in this test's own namespace.
            unsafe { libc::kill(p as i32, libc::SIGKILL) };
        }
        for ns in self.names() {
            // deleting a namespace also deletes its ends of the veth pairs
            let _ = Command::new("ip")
                .args(["netns", "del", &ns])
                .stdin(Stdio::null())
                .stderr(Stdio::null())
                .status();
        }
    }
}
