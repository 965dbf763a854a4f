//! `[[claim]]`: statements a config makes about its own experiments,
//! judged on every run (the paper config carries the paper's claims of
//! section V). A claim names its rows; nothing is found by a name's
//! prefix, so a user's row is judged only by a claim that names it.

use super::error::{ConfigError, invalid};
use serde::{Deserialize, Serialize};

/// What a claim says of its subject.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClaimKind {
    /// Reaches the residual target within 20% of the baseline's rounds,
    /// and ends with `R_K` within 2× of the baseline's.
    AsFastAs,
    /// Reaches the target in fewer rounds than the baseline, and ends
    /// with a smaller `R_K`.
    FasterThan,
    /// Reaches the target with fewer nominal bits than every other
    /// finished row (but those in `except`).
    FewestBits,
}

/// One `[[claim]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClaimConfig {
    /// What is claimed.
    pub kind: ClaimKind,
    /// The experiment (by name) the claim is about.
    pub subject: String,
    /// The experiment it is compared with (`as-fast-as`, `faster-than`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub baseline: Option<String>,
    /// `fewest-bits`: experiments left out of the comparison.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub except: Vec<String>,
    /// The claim in words (default: made from the kind and the names).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub text: Option<String>,
    /// The subject is the setting as the claim's source printed it (false:
    /// a variant, such as a tuned row, judged by the same claim).
    #[serde(default = "printed", skip_serializing_if = "is_printed")]
    pub as_printed: bool,
}

fn printed() -> bool {
    true
}

fn is_printed(v: &bool) -> bool {
    *v
}

impl ClaimConfig {
    /// The claim in words.
    pub fn words(&self) -> String {
        if let Some(t) = &self.text {
            return t.clone();
        }
        let base = self.baseline.as_deref().unwrap_or("the baseline");
        match self.kind {
            ClaimKind::AsFastAs => format!("{} converges about as fast as {base}", self.subject),
            ClaimKind::FasterThan => format!("{} converges faster than {base}", self.subject),
            ClaimKind::FewestBits => format!(
                "{} reaches the same accuracy with fewer bits than the other rows",
                self.subject
            ),
        }
    }
}

/// Keeps the claims whose subject and baseline are among `kept`, each
/// without the `except` entries that are not: what a config's claims
/// become when only some of its experiments run (a sweep's
/// `experiments`, a test's shorter config).
pub fn retain_claims(claims: &mut Vec<ClaimConfig>, kept: &[&str]) {
    let has = |n: &str| kept.contains(&n);
    claims.retain(|c| has(&c.subject) && c.baseline.as_deref().is_none_or(has));
    for c in claims.iter_mut() {
        c.except.retain(|e| has(e));
    }
}

/// Checks that every claim names experiments of `names`, with a baseline
/// exactly where its kind compares with one.
pub(super) fn validate(claims: &[ClaimConfig], names: &[&str]) -> Result<(), ConfigError> {
    let known = |key: String, name: &str| match names.contains(&name) {
        true => Ok(()),
        false => Err(invalid(key, format!("no experiment is named {name:?}"))),
    };
    for (i, c) in claims.iter().enumerate() {
        let key = |k: &str| format!("claim[{i}].{k}");
        known(key("subject"), &c.subject)?;
        match (c.kind, &c.baseline) {
            (ClaimKind::FewestBits, Some(_)) => {
                return Err(invalid(
                    key("baseline"),
                    "fewest-bits compares with every other row; leave baseline out (use except)",
                ));
            }
            (ClaimKind::FewestBits, None) => {}
            (_, None) => return Err(invalid(key("baseline"), "required by this kind")),
            (_, Some(b)) if *b == c.subject => {
                return Err(invalid(key("baseline"), "is the subject itself"));
            }
            (_, Some(b)) => known(key("baseline"), b)?,
        }
        if c.kind != ClaimKind::FewestBits && !c.except.is_empty() {
            return Err(invalid(key("except"), "only fewest-bits takes except"));
        }
        for (k, e) in c.except.iter().enumerate() {
            known(key(&format!("except[{k}]")), e)?;
        }
    }
    Ok(())
}
