//! Hosts files: which agents run on which host, how to start a process
//! there, and where agents on it listen.
//!
//! ```toml
//! orchestrator = "10.77.0.254"   # where agents reach the orchestrator
//!
//! [[host]]
//! name = "a"
//! launch = ["ip", "netns", "exec", "ns-a"]   # [] for this host
//! address = "10.77.0.1"
//! agents = [0, 1, 2]
//! # port = 7447                  # agents on it listen on port, port + 1, …
//! ```

use serde::{Deserialize, Serialize};
use std::net::IpAddr;
use thiserror::Error;

/// A hosts file that cannot be used; the message names its key.
#[derive(Debug, Error, PartialEq, Eq)]
#[error("{key}: {message}")]
pub struct HostsError {
    /// The key at fault (`host[1].agents`).
    pub key: String,
    /// What is wrong.
    pub message: String,
}

fn bad(key: impl Into<String>, message: impl Into<String>) -> HostsError {
    HostsError {
        key: key.into(),
        message: message.into(),
    }
}

/// The file as written.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct HostsFile {
    /// Where agents reach the orchestrator (default: this host's address
    /// on the route to the first host).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orchestrator: Option<String>,
    /// The hosts.
    #[serde(default)]
    pub host: Vec<HostEntry>,
}

/// One `[[host]]` as written.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct HostEntry {
    /// A name for messages and logs.
    pub name: String,
    /// The command prefix that starts a process there; empty: this host.
    #[serde(default)]
    pub launch: Vec<String>,
    /// The address agents on it listen on.
    pub address: String,
    /// The agents it runs.
    pub agents: Vec<u64>,
    /// The first port agents on it listen on (default: free ports found
    /// on this host when `launch` is empty, else 7447).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub port: Option<u16>,
}

/// The first port of a remote host's agents when none is given.
pub const DEFAULT_PORT: u16 = 7447;

/// A validated host.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Host {
    /// Its name.
    pub name: String,
    /// Command prefix; empty: this host.
    pub launch: Vec<String>,
    /// Where its agents listen.
    pub address: IpAddr,
    /// Its agents, ascending.
    pub agents: Vec<usize>,
    /// First port, when given.
    pub port: Option<u16>,
}

impl Host {
    /// Whether it is the orchestrator's own host.
    pub fn is_local(&self) -> bool {
        self.launch.is_empty()
    }
}

/// Every host of a run, checked against its number of agents.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Hosts {
    /// Where agents reach the orchestrator, when given.
    pub orchestrator: Option<IpAddr>,
    /// The hosts, in file order.
    pub hosts: Vec<Host>,
    /// The host of each agent (an index into `hosts`).
    pub host_of: Vec<usize>,
}

impl Hosts {
    /// Parses a hosts file's text.
    pub fn parse(text: &str) -> Result<HostsFile, HostsError> {
        toml::from_str(text).map_err(|e| {
            let key = match e.span() {
                Some(span) => locate(text, span.start),
                None => "hosts".into(),
            };
            bad(key, e.message().trim())
        })
    }

    /// Validates `file` for a run of `agents` agents: every agent on
    /// exactly one host, names unique, addresses and ports valid.
    pub fn resolve(file: &HostsFile, agents: usize) -> Result<Self, HostsError> {
        if file.host.is_empty() {
            return Err(bad("host", "the file lists no [[host]]"));
        }
        let orchestrator = match &file.orchestrator {
            None => None,
            Some(a) => Some(
                a.parse::<IpAddr>()
                    .map_err(|_| bad("orchestrator", format!("{a:?} is not an IP address")))?,
            ),
        };
        let mut host_of: Vec<Option<usize>> = vec![None; agents];
        let mut hosts = Vec::with_capacity(file.host.len());
        for (h, e) in file.host.iter().enumerate() {
            let key = |k: &str| format!("host[{h}].{k}");
            if e.name.is_empty() || e.name.chars().any(char::is_control) {
                return Err(bad(
                    key("name"),
                    format!("{:?} is not a usable name", e.name),
                ));
            }
            if let Some(other) = file.host[..h].iter().position(|o| o.name == e.name) {
                return Err(bad(
                    key("name"),
                    format!("{:?} is also the name of host[{other}]", e.name),
                ));
            }
            if e.launch.first().is_some_and(String::is_empty) {
                return Err(bad(key("launch"), "the command is empty"));
            }
            let address = e.address.parse::<IpAddr>().map_err(|_| {
                bad(
                    key("address"),
                    format!("{:?} is not an IP address", e.address),
                )
            })?;
            if e.agents.is_empty() {
                return Err(bad(key("agents"), "lists no agent"));
            }
            let mut mine = Vec::with_capacity(e.agents.len());
            for &a in &e.agents {
                let i = usize::try_from(a)
                    .ok()
                    .filter(|&i| i < agents)
                    .ok_or_else(|| {
                        bad(
                            key("agents"),
                            format!(
                                "agent {a} does not exist (the graph has {agents} agents, 0 to {})",
                                agents.saturating_sub(1)
                            ),
                        )
                    })?;
                if let Some(o) = host_of[i] {
                    return Err(bad(
                        key("agents"),
                        if o == h {
                            format!("agent {i} is listed twice")
                        } else {
                            format!("agent {i} is also on host {:?}", file.host[o].name)
                        },
                    ));
                }
                host_of[i] = Some(h);
                mine.push(i);
            }
            mine.sort_unstable();
            if let Some(p) = e.port
                && (p == 0 || p as usize + mine.len() - 1 > u16::MAX as usize)
            {
                return Err(bad(
                    key("port"),
                    format!(
                        "{p}: its {} agents need ports {p} to {} within 1..=65535",
                        mine.len(),
                        p as usize + mine.len() - 1
                    ),
                ));
            }
            hosts.push(Host {
                name: e.name.clone(),
                launch: e.launch.clone(),
                address,
                agents: mine,
                port: e.port,
            });
        }
        let missing: Vec<usize> = (0..agents).filter(|&i| host_of[i].is_none()).collect();
        if !missing.is_empty() {
            return Err(bad(
                "host",
                format!("agent(s) {missing:?} are on no host; every agent must be on one"),
            ));
        }
        Ok(Self {
            orchestrator,
            hosts,
            host_of: host_of.into_iter().map(|h| h.expect("checked")).collect(),
        })
    }

    /// Whether agents `i` and `j` run on the same host.
    pub fn same_host(&self, i: usize, j: usize) -> bool {
        self.host_of[i] == self.host_of[j]
    }

    /// The host of agent `i`.
    pub fn host(&self, i: usize) -> &Host {
        &self.hosts[self.host_of[i]]
    }
}

/// The key at byte `offset` of a hosts file: `host[N].key`, `host[N]` or
/// a top-level key.
fn locate(text: &str, offset: usize) -> String {
    let before = &text[..offset.min(text.len())];
    let hosts = before.matches("[[host]]").count();
    let line = before.rsplit('\n').next().unwrap_or("");
    let line_key = text[before.len() - line.len()..]
        .split('\n')
        .next()
        .and_then(|l| l.split_once('='))
        .map(|(k, _)| k.trim().to_string())
        .filter(|k| !k.is_empty() && !k.starts_with('['));
    match (hosts, line_key) {
        (0, Some(k)) => k,
        (0, None) => "hosts".into(),
        (n, Some(k)) => format!("host[{}].{k}", n - 1),
        (n, None) => format!("host[{}]", n - 1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
orchestrator = "10.77.0.254"
[[host]]
name = "a"
launch = ["ip", "netns", "exec", "ns-a"]
address = "10.77.0.1"
agents = [2, 0, 1]
[[host]]
name = "b"
address = "127.0.0.1"
agents = [3, 4, 5]
port = 9000
"#;

    fn resolve(text: &str, n: usize) -> Result<Hosts, HostsError> {
        Hosts::resolve(&Hosts::parse(text)?, n)
    }

    #[test]
    fn a_good_file_resolves() {
        let h = resolve(GOOD, 6).unwrap();
        assert_eq!(h.orchestrator, Some("10.77.0.254".parse().unwrap()));
        assert_eq!(h.hosts[0].agents, vec![0, 1, 2]);
        assert!(!h.hosts[0].is_local() && h.hosts[1].is_local());
        assert!(h.same_host(0, 2) && !h.same_host(2, 3));
        assert_eq!(h.host(4).name, "b");
        assert_eq!(h.hosts[1].port, Some(9000));
    }

    #[test]
    fn every_mistake_names_its_key() {
        let cases: &[(&str, usize, &str, &str)] = &[
            (GOOD, 5, "host[1].agents", "agent 5 does not exist"),
            (GOOD, 7, "host", "[6] are on no host"),
            (
                &GOOD.replace("[3, 4, 5]", "[3, 4, 5, 1]"),
                6,
                "host[1].agents",
                "also on host \"a\"",
            ),
            (
                &GOOD.replace("[2, 0, 1]", "[2, 0, 1, 2]"),
                6,
                "host[0].agents",
                "listed twice",
            ),
            (
                &GOOD.replace("\"b\"", "\"a\""),
                6,
                "host[1].name",
                "also the name",
            ),
            (
                &GOOD.replace("127.0.0.1", "localhost"),
                6,
                "host[1].address",
                "not an IP",
            ),
            (
                &GOOD.replace("10.77.0.254", "x"),
                6,
                "orchestrator",
                "not an IP",
            ),
            (
                &GOOD.replace("port = 9000", "port = 65534"),
                6,
                "host[1].port",
                "65535",
            ),
            (
                &GOOD.replace("port = 9000", "ports = 9000"),
                6,
                "host[1].ports",
                "unknown field",
            ),
            (
                &GOOD.replace("[2, 0, 1]", "[]"),
                6,
                "host[0].agents",
                "no agent",
            ),
            (
                &GOOD.replace("\"ip\", \"netns\"", "\"\", \"netns\""),
                6,
                "host[0].launch",
                "empty",
            ),
            (
                &GOOD.replace("agents = [3, 4, 5]", "agents = [-1]"),
                6,
                "host[1].agents",
                "",
            ),
            ("orchestrator = \"1.2.3.4\"\n", 2, "host", "no [[host]]"),
        ];
        for (text, n, key, msg) in cases {
            let e = resolve(text, *n).expect_err(key);
            assert_eq!(e.key, *key, "{e}");
            assert!(e.message.contains(msg), "{key}: {e}");
            assert!(!e.to_string().contains('\n'), "one line: {e}");
        }
    }
}
