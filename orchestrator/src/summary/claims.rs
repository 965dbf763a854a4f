//! The paper's claims as a run judges them.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// How a claim of the paper fares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// Both figures agree with the claim.
    Holds,
    /// One figure agrees, the other does not.
    Mixed,
    /// Neither figure agrees.
    DoesNotHold,
}

impl Verdict {
    /// Plain words.
    pub fn words(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::Mixed => "holds only in part",
            Verdict::DoesNotHold => "does not hold",
        }
    }
}

/// One claim and what this run says of it.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct Claim {
    /// The claim, in the paper's terms.
    pub claim: String,
    /// The row the claim is about.
    pub subject: String,
    /// Whether `subject` is a row of the paper's table as printed.
    pub as_printed: bool,
    /// The verdict.
    pub verdict: Verdict,
    /// The figures behind it (with seeds: the count, then the first
    /// seed's figures).
    pub evidence: String,
    /// The verdict of every seed it was judged on, when the run repeated
    /// over seeds (`verdict` is then `holds` only if every seed's is).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub seeds: Vec<SeedVerdict>,
}

impl Claim {
    /// The verdict in words: `holds`, or with seeds `holds in 9 of 10 seeds`.
    pub fn verdict_text(&self) -> String {
        if self.seeds.is_empty() {
            return self.verdict.words().to_string();
        }
        let holds = self
            .seeds
            .iter()
            .filter(|v| v.verdict == Verdict::Holds)
            .count();
        format!("holds in {holds} of {} seeds", self.seeds.len())
    }
}

/// A claim's verdict on one seed.
#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
pub struct SeedVerdict {
    /// The seed.
    pub seed: u64,
    /// Its verdict.
    pub verdict: Verdict,
    /// Its figures.
    pub evidence: String,
}
