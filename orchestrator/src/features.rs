//! What this build runs. Without the cargo feature `zenoh`, whatever only
//! zenoh runs (agents on several hosts, agents that join) is refused as
//! bad usage, in one line naming the command that builds it.

use crate::failure::{CmdResult, Failure};
use node::protocol::TransportKind;

/// Refuses `what` unless this build carries zenoh.
pub fn need_zenoh(what: &str) -> CmdResult {
    need(node::build::ZENOH, what)
}

/// [`need_zenoh`] for a build that carries zenoh or not (`available`).
fn need(available: bool, what: &str) -> CmdResult {
    if available {
        return Ok(());
    }
    Err(Failure::Usage(anyhow::anyhow!(
        "{}",
        node::build::zenoh_left_out(what)
    )))
}

/// What of a run's command line only zenoh runs: agents that join, a
/// transport over zenoh, then `--insecure` (it chooses plain TCP over
/// zenoh's TLS: refused rather than ignored, so a command line that
/// asks for it never seems to have had an effect).
pub fn run_over_zenoh(transport: TransportKind, external: bool, insecure: bool) -> Option<String> {
    if external {
        return Some("--external".into());
    }
    if transport.over_zenoh() {
        return Some(format!("--transport {}", transport.name()));
    }
    insecure.then(|| "--insecure".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_build_without_zenoh_refuses_what_needs_it_as_bad_usage() {
        let f = need(false, "--transport zenoh").unwrap_err();
        assert_eq!(f.code(), 2);
        let line = f.error().to_string();
        assert!(line.starts_with("--transport zenoh needs zenoh"), "{line}");
        assert!(line.contains("--features zenoh"), "{line}");
        assert!(need(true, "--transport zenoh").is_ok());
    }

    #[test]
    fn only_joining_agents_and_zenoh_transports_need_zenoh() {
        use TransportKind::*;
        assert_eq!(run_over_zenoh(Iceoryx2, false, false), None);
        assert_eq!(run_over_zenoh(Uds, false, false), None);
        assert_eq!(
            run_over_zenoh(Auto, false, false).as_deref(),
            Some("--transport auto")
        );
        assert_eq!(
            run_over_zenoh(Zenoh, false, true).as_deref(),
            Some("--transport zenoh")
        );
        assert_eq!(
            run_over_zenoh(Zenoh, true, false).as_deref(),
            Some("--external")
        );
        // --insecure alone: it means something over zenoh only
        assert_eq!(
            run_over_zenoh(Iceoryx2, false, true).as_deref(),
            Some("--insecure")
        );
        let f = need(false, "--insecure").unwrap_err();
        assert_eq!(f.code(), 2);
        assert!(
            f.error().to_string().starts_with("--insecure needs zenoh"),
            "{}",
            f.error()
        );
    }
}
