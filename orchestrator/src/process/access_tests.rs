//! zenoh's access control as a run sets it up (`node::protocol`,
//! credentials from this run's `pki`), rule by rule, between real sessions
//! over TLS on the loopback: agent 2, with its own valid credentials, tries
//! what only others may do on the sessions of the orchestrator and of
//! agent 1. Each attempt is followed, on the same link, by the allowed
//! one; zenoh keeps a link's order, so once the allowed one has arrived,
//! the forbidden one would have arrived before it.

use super::pki::{ORCHESTRATOR, RunCa, agent_name};
use node::protocol::Session;
use node::protocol::endpoints::{free_ports, tcp_endpoint};
use node::testing::zenoh_session::{self, Options};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait as _;

const PREFIX: &str = "acl_";
const AGENTS: usize = 4;

/// `cpsgd/acl_/<rest>`.
fn key(rest: &str) -> String {
    zenoh_session::key(PREFIX, rest)
}

/// A session of the run as `name`, listening on `listen`, dialling
/// `connect`, with the run's access control.
fn session(ca: &RunCa, name: &str, listen: &[String], connect: &[String]) -> Session {
    let tls = ca.issue(name).expect("credentials");
    let options = Options::receiving(1024).with_tls(Some(tls), Some((PREFIX, AGENTS)));
    zenoh_session::open(listen, connect, &options).expect("open a session")
}

/// The keys something arrived on, in order.
type Keys = Arc<Mutex<Vec<String>>>;

fn push(keys: &Keys, key: &str) {
    keys.lock().unwrap().push(key.to_string());
}

fn got(keys: &Keys) -> Vec<String> {
    keys.lock().unwrap().clone()
}

/// Every sample on `expr` that reaches `s`.
fn record(s: &Session, expr: &str) -> (zenoh::pubsub::Subscriber<()>, Keys) {
    let keys = Keys::default();
    let k = keys.clone();
    let sub = s
        .declare_subscriber(expr.to_string())
        // a session's own puts would reach it too
        .allowed_origin(zenoh::sample::Locality::Remote)
        .callback(move |x| push(&k, x.key_expr().as_str()))
        .wait()
        .expect("subscribe");
    (sub, keys)
}

/// Every liveliness token on `expr` that `s` sees appear.
fn tokens(s: &Session, expr: &str) -> (zenoh::pubsub::Subscriber<()>, Keys) {
    let keys = Keys::default();
    let k = keys.clone();
    let sub = s
        .liveliness()
        .declare_subscriber(expr.to_string())
        .history(true)
        .callback(move |x| {
            if x.kind() == zenoh::sample::SampleKind::Put {
                push(&k, x.key_expr().as_str());
            }
        })
        .wait()
        .expect("watch tokens");
    (sub, keys)
}

/// Waits (bounded) until `keys` holds `key`.
fn wait_for(keys: &Keys, key: &str) {
    let start = Instant::now();
    while !got(keys).iter().any(|k| k == key) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "{key} never arrived: {:?}",
            got(keys)
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn an_agent_with_valid_credentials_reaches_only_what_is_its_own() {
    let ca = RunCa::new(PREFIX).unwrap();
    let ip = "127.0.0.1".parse().unwrap();
    let ports = free_ports(ip, 2).unwrap();
    let (at_orch, at_one) = (tcp_endpoint(ip, ports[0]), tcp_endpoint(ip, ports[1]));
    let orch = session(&ca, ORCHESTRATOR, std::slice::from_ref(&at_orch), &[]);
    let one = session(
        &ca,
        &agent_name(1),
        std::slice::from_ref(&at_one),
        std::slice::from_ref(&at_orch),
    );
    // what the orchestrator and agent 1 listen to, as in a run
    let (_t, telemetry) = record(&orch, &key("t/*"));
    let (_m, messages) = record(&one, &key("*/to/a1"));
    let (_c, control) = record(&one, &key("control/a1"));
    let (_a, orch_tokens) = tokens(&orch, &key("alive/*"));
    let (_b, one_tokens) = tokens(&one, &key("alive/*"));
    let joins = Keys::default();
    let _join = {
        let j = joins.clone();
        orch.declare_queryable("cpsgd/join/*")
            .callback(move |q| {
                let k = q.key_expr().as_str().to_string();
                push(&j, &k);
                let _ = q.reply(k, vec![1u8]).wait();
            })
            .wait()
            .unwrap()
    };
    // agent 2 dials both; it subscribes to a message for agent 0, to
    // everything, to its own messages; it declares 0's token, then its own
    let two = session(&ca, &agent_name(2), &[], &[at_orch, at_one]);
    let (_s, stolen) = record(&two, &key("a1/to/a0"));
    let (_e, everything) = record(&two, &key("**"));
    let (_o, own) = record(&two, &key("*/to/a2"));
    let _forged = two
        .liveliness()
        .declare_token(key("alive/a0"))
        .wait()
        .unwrap();
    let _token = two
        .liveliness()
        .declare_token(key("alive/a2"))
        .wait()
        .unwrap();
    for seen in [&orch_tokens, &one_tokens] {
        wait_for(seen, &key("alive/a2"));
    }
    assert_eq!(got(&orch_tokens), [key("alive/a2")]);
    assert!(
        !got(&one_tokens).contains(&key("alive/a0")),
        "{:?}",
        got(&one_tokens)
    );
    // puts: 0's message for 1, 0's telemetry, 1's control; then its own
    for k in ["a0/to/a1", "t/a0", "control/a1", "a2/to/a1", "t/a2"] {
        two.put(key(k), vec![0xA5u8; 8]).wait().unwrap();
    }
    wait_for(&messages, &key("a2/to/a1"));
    wait_for(&telemetry, &key("t/a2"));
    assert_eq!(got(&messages), [key("a2/to/a1")]);
    assert_eq!(got(&telemetry), [key("t/a2")]);
    assert!(got(&control).is_empty(), "{:?}", got(&control));
    // joining: as agent 0, then as itself
    let answers = Keys::default();
    for who in ["a0", "a2"] {
        let a = answers.clone();
        two.get(format!("cpsgd/join/{who}"))
            .callback(move |r| {
                if let Ok(s) = r.result() {
                    push(&a, s.key_expr().as_str());
                }
            })
            .wait()
            .unwrap();
    }
    wait_for(&answers, "cpsgd/join/a2");
    assert_eq!(got(&joins), ["cpsgd/join/a2"]);
    assert_eq!(got(&answers), ["cpsgd/join/a2"]);
    // agent 1 sends to 0, then to 2 (it knows 2's subscriptions: their
    // token came after them)
    for k in ["a1/to/a0", "a1/to/a2"] {
        one.put(key(k), vec![1u8; 8]).wait().unwrap();
    }
    wait_for(&own, &key("a1/to/a2"));
    wait_for(&everything, &key("a1/to/a2"));
    assert!(got(&stolen).is_empty(), "{:?}", got(&stolen));
    // `**` gets what arrived for the allowed subscription, nothing more
    assert_eq!(got(&everything), [key("a1/to/a2")]);
    for s in [two, one, orch] {
        zenoh_session::close(s);
    }
}
