//! zenoh sessions as cpsgd uses them: peers with an explicit topology
//! (no scouting, no gossip: a session talks to the endpoints it is given
//! and those that connect to it), TCP only, no shared memory (processes
//! that stand for separate hosts on one machine must really cross the
//! network), reliable, and a generous bound on how long a blocked
//! publisher waits before zenoh gives up on the link.

use super::TransportError;
#[cfg(feature = "zenoh")]
use super::credentials::{Credentials, over_tls};
#[cfg(feature = "zenoh")]
use ::zenoh::Wait as _;
#[cfg(feature = "zenoh")]
use std::time::Duration;

/// How long a put may block on a full link before zenoh closes it (zenoh's
/// default is 5 s, shorter than a slow neighbour's round may be).
#[cfg(feature = "zenoh")]
const BLOCK_BEFORE_CLOSE: Duration = Duration::from_secs(60);

/// A zenoh session of a run.
#[cfg(feature = "zenoh")]
pub type Session = ::zenoh::Session;

/// A build without the `zenoh` feature has no session: a value of this
/// type cannot exist, so code that would hold one is known unreachable.
#[cfg(not(feature = "zenoh"))]
#[derive(Debug, Clone)]
pub enum Session {}

/// Closing a session that cannot exist.
#[cfg(not(feature = "zenoh"))]
pub fn close(session: Session) {
    match session {}
}

/// The key of everything of a run: `cpsgd/<prefix>/…`. A prefix ends in `_`,
/// which is a valid key character; it is kept as is so keys match the
/// iceoryx2 prefix of the same run.
#[cfg(feature = "zenoh")]
pub fn key(prefix: &str, rest: &str) -> String {
    format!("cpsgd/{prefix}/{rest}")
}

/// The thread layout agents run zenoh with (fewer threads per process, the
/// same latency): used unless the environment already sets one.
pub const RUNTIME_ENV: (&str, &str) = (
    "ZENOH_RUNTIME",
    "(rx: (handover: app), tx: (handover: app), acc: (handover: app), net: (handover: app))",
);

/// Sets [`RUNTIME_ENV`] for this process unless the environment sets a
/// layout already: every zenoh task on one thread. Beyond fewer threads,
/// zenoh 1.10's TLS link reads and writes one TLS stream from its receive
/// and send tasks without a lock, which corrupts the stream when the two
/// run on different threads at once (links failed with "handshake not
/// complete" seconds into a run); on one thread they take turns. Call
/// first in `main`, while the process has no other thread.
pub fn one_runtime_thread() {
    if std::env::var_os(RUNTIME_ENV.0).is_none() {
        // SAFETY: called at the start of main, before any other thread
        // exists, so nothing reads the environment concurrently.
        unsafe { std::env::set_var(RUNTIME_ENV.0, RUNTIME_ENV.1) };
    }
}

#[cfg(feature = "zenoh")]
fn set(c: &mut ::zenoh::Config, key: &str, json5: &str) -> Result<(), TransportError> {
    c.insert_json5(key, json5)
        .map_err(|e| TransportError::refused(format!("zenoh config {key}"), e))
}

#[cfg(feature = "zenoh")]
fn endpoint_list(endpoints: &[String]) -> String {
    let quoted: Vec<String> = endpoints.iter().map(|e| format!("{e:?}")).collect();
    format!("[{}]", quoted.join(","))
}

/// Room for zenoh's own framing around a message (key, encoding,
/// attachments) in [`Options::max_message`].
#[cfg(feature = "zenoh")]
const FRAMING: usize = 64 * 1024;

/// What a session accepts besides its endpoints.
#[cfg(feature = "zenoh")]
#[derive(Debug, Clone)]
pub struct Options {
    /// The largest message this session reassembles (a payload of cpsgd's,
    /// [`FRAMING`] is added); a larger one is dropped by zenoh.
    pub max_message: usize,
    /// TLS with these credentials over the given `tcp/` endpoints (none:
    /// plain TCP).
    pub tls: Option<Credentials>,
    /// With TLS: the access control the session enforces
    /// ([`super::access::config`]).
    access: Option<String>,
}

#[cfg(feature = "zenoh")]
impl Options {
    /// A plain TCP session that receives payloads of at most
    /// `max_payload` bytes.
    pub fn receiving(max_payload: usize) -> Self {
        Self {
            max_message: max_payload,
            tls: None,
            access: None,
        }
    }

    /// The same, over TLS with `tls` when given, enforcing the access
    /// control of `run` (its prefix and agents; `None` while joining:
    /// only the orchestrator gets in).
    pub fn with_tls(self, tls: Option<Credentials>, run: Option<(&str, usize)>) -> Self {
        let access = tls.as_ref().map(|_| match run {
            Some((prefix, agents)) => super::access::config(Some(prefix), agents),
            None => super::access::config(None, 0),
        });
        Self {
            tls,
            access,
            ..self
        }
    }

    /// The endpoints as this session dials or listens on them.
    fn endpoints(&self, given: &[String]) -> Vec<String> {
        match self.tls {
            Some(_) => given.iter().map(|e| over_tls(e)).collect(),
            None => given.to_vec(),
        }
    }
}

/// Opens a peer session that listens on `listen` and connects to every
/// endpoint of `connect` (retrying while a target is not yet listening).
#[cfg(feature = "zenoh")]
pub fn open(
    listen: &[String],
    connect: &[String],
    options: &Options,
) -> Result<Session, TransportError> {
    let mut c = ::zenoh::Config::default();
    // zenoh's default is 1 GiB: what a peer may make this process hold
    set(
        &mut c,
        "transport/link/rx/max_message_size",
        &options.max_message.saturating_add(FRAMING).to_string(),
    )?;
    set(&mut c, "mode", r#""peer""#)?;
    set(
        &mut c,
        "listen/endpoints",
        &endpoint_list(&options.endpoints(listen)),
    )?;
    set(
        &mut c,
        "connect/endpoints",
        &endpoint_list(&options.endpoints(connect)),
    )?;
    for (key, value) in options.tls.iter().flat_map(Credentials::zenoh_keys) {
        set(&mut c, key, &value)?;
    }
    if let Some(rules) = &options.access {
        set(&mut c, "access_control", rules)?;
    }
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    set(
        &mut c,
        "connect/retry",
        "{period_init_ms:50,period_max_ms:200,period_increase_factor:2}",
    )?;
    set(&mut c, "transport/shared_memory/enabled", "false")?;
    set(
        &mut c,
        "transport/link/tx/queue/congestion_control/block/wait_before_close",
        &BLOCK_BEFORE_CLOSE.as_micros().to_string(),
    )?;
    // a 1 MiB message is 17 batches: with zenoh's 2 batches in the data
    // queue its sender waits on the send task for each; 16, the most zenoh
    // takes, measured faster at 1 MiB and no slower below (BENCHMARKS.md,
    // zenoh's knobs)
    set(&mut c, "transport/link/tx/queue/size/data", "16")?;
    // the admin space and timestamps are not used
    set(
        &mut c,
        "timestamping/enabled",
        "{router:false,peer:false,client:false}",
    )?;
    experiment(&mut c)?;
    ::zenoh::open(c).wait().map_err(|e| {
        TransportError::refused(
            format!("cannot open a zenoh session (listen {listen:?}, connect {connect:?})"),
            e,
        )
    })
}

/// Measurement knob (docs/guide/zenoh-tuning.md): zenoh configuration
/// keys from `CPSGD_ZENOH_SET="key=json5;key=json5"`, applied after
/// cpsgd's own, so one binary can be measured with and without a setting.
#[cfg(feature = "zenoh")]
fn experiment(c: &mut ::zenoh::Config) -> Result<(), TransportError> {
    let Ok(extra) = std::env::var(SET_ENV) else {
        return Ok(());
    };
    for kv in extra.split(';').filter(|kv| !kv.trim().is_empty()) {
        let (k, v) = kv
            .split_once('=')
            .ok_or_else(|| TransportError::Failed(format!("{SET_ENV}: no `=` in {kv:?}")))?;
        set(c, k.trim(), v.trim())?;
    }
    Ok(())
}

/// The variable of [`experiment`]'s configuration keys.
#[cfg(feature = "zenoh")]
const SET_ENV: &str = "CPSGD_ZENOH_SET";
/// The variable of [`publisher_options`].
#[cfg(feature = "zenoh")]
const PUB_ENV: &str = "CPSGD_ZENOH_PUB";

/// Measurement knob (docs/guide/zenoh-tuning.md): the data publishers'
/// express flag and priority, from
/// `CPSGD_ZENOH_PUB="express=0|1,priority=1..7"`; unset, cpsgd's own:
/// the data priority, and express off (with it on, the paper exchange
/// measured slower at 64 B and 4 KiB, and no faster at 1 MiB:
/// BENCHMARKS.md, zenoh's knobs). A malformed value is refused, not
/// ignored: a typo would otherwise measure the default under another name.
#[cfg(feature = "zenoh")]
pub fn publisher_options() -> Result<(bool, ::zenoh::qos::Priority), TransportError> {
    let v = std::env::var(PUB_ENV).unwrap_or_default();
    parse_publisher_options(&v).map_err(|what| TransportError::Failed(format!("{PUB_ENV}: {what}")))
}

#[cfg(feature = "zenoh")]
fn parse_publisher_options(v: &str) -> Result<(bool, ::zenoh::qos::Priority), String> {
    let mut out = (false, ::zenoh::qos::Priority::Data);
    for kv in v.split(',').filter(|kv| !kv.trim().is_empty()) {
        match kv.trim().split_once('=') {
            Some(("express", "0")) => out.0 = false,
            Some(("express", "1")) => out.0 = true,
            Some(("priority", p)) => {
                out.1 = p
                    .parse::<u8>()
                    .ok()
                    .and_then(|p| p.try_into().ok())
                    .ok_or_else(|| format!("priority {p:?} is not 1..7"))?;
            }
            _ => return Err(format!("{kv:?} is not express=0|1 or priority=1..7")),
        }
    }
    Ok(out)
}

/// Closes `session` gracefully: what is queued is sent, and peers see it
/// gone at once (its liveliness tokens disappear).
#[cfg(feature = "zenoh")]
pub fn close(session: Session) {
    let _ = session.close().wait();
}

/// Reserves `n` free TCP ports on `ip` of this host by binding them at
/// once, and releases them: the agents started next listen there. (zenoh
/// cannot report the port it picked for `:0` with its stable API.)
pub fn free_ports(ip: std::net::IpAddr, n: usize) -> Result<Vec<u16>, TransportError> {
    let held = (0..n)
        .map(|_| std::net::TcpListener::bind((ip, 0)))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| TransportError::refused(format!("cannot find a free TCP port on {ip}"), e))?;
    held.iter()
        .map(|l| l.local_addr().map(|a| a.port()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| TransportError::refused("cannot read a bound port", e))
}

/// `tcp/<ip>:<port>`, with brackets for IPv6.
pub fn tcp_endpoint(ip: std::net::IpAddr, port: u16) -> String {
    format!("tcp/{}", std::net::SocketAddr::new(ip, port))
}

/// The address of this host on the route to `to` (no packet is sent: a
/// UDP socket is only connected).
pub fn route_source(to: std::net::IpAddr) -> Result<std::net::IpAddr, TransportError> {
    use std::net::{IpAddr, Ipv4Addr, Ipv6Addr};
    let any: IpAddr = match to {
        IpAddr::V4(_) => Ipv4Addr::UNSPECIFIED.into(),
        IpAddr::V6(_) => Ipv6Addr::UNSPECIFIED.into(),
    };
    let s = std::net::UdpSocket::bind((any, 0))
        .map_err(|e| TransportError::refused("cannot open a UDP socket", e))?;
    s.connect((to, 9))
        .map_err(|e| TransportError::refused(format!("no route to {to}"), e))?;
    s.local_addr()
        .map(|a| a.ip())
        .map_err(|e| TransportError::refused("cannot read a socket's address", e))
}

/// An endpoint of this host that the host of `towards` (a
/// `tcp/HOST:PORT` endpoint) can reach: this host's address on the route
/// there, and a free port.
#[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
pub fn endpoint_towards(towards: &str) -> Result<String, TransportError> {
    use std::net::ToSocketAddrs as _;
    let addr = towards
        .strip_prefix("tcp/")
        .ok_or_else(|| TransportError::Failed(format!("{towards:?}: expected tcp/HOST:PORT")))?;
    let ip = addr
        .to_socket_addrs()
        .map_err(|e| TransportError::refused(format!("{towards:?}"), e))?
        .next()
        .ok_or_else(|| TransportError::Failed(format!("{towards:?}: no address")))?
        .ip();
    let here = route_source(ip)?;
    let port = free_ports(here, 1)?[0];
    Ok(tcp_endpoint(here, port))
}

#[cfg(all(test, feature = "zenoh"))]
mod tests {
    use super::parse_publisher_options;
    use ::zenoh::qos::Priority;

    #[test]
    fn publisher_options_default_to_data_without_express() {
        assert_eq!(parse_publisher_options(""), Ok((false, Priority::Data)));
    }

    #[test]
    fn publisher_options_read_both_keys() {
        assert_eq!(
            parse_publisher_options("express=1, priority=1"),
            Ok((true, Priority::RealTime))
        );
    }

    #[test]
    fn publisher_options_refuse_typos_and_out_of_range() {
        for bad in ["expres=0", "express=yes", "priority=0", "priority=8", "x"] {
            assert!(parse_publisher_options(bad).is_err(), "{bad}");
        }
    }
}
