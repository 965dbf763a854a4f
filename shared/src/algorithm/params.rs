//! What an experiment fixes for its agents: the algorithm with its own
//! parameters (one variant each, so a new algorithm is a variant the
//! compiler then asks for everywhere it matters), the event trigger and
//! the compressor.

use crate::compress::{Compressor, CompressorSpec, WireFloat};
use crate::schedule::Schedule;

/// The algorithm of an experiment; serde names it as a config does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlgorithmKind {
    /// Compressed primal–dual SGD, eqs. (eq:iterationxp2)–(citerationxc).
    CpSgd,
    /// Primal–dual SGD without compression, eqs. (iterationxp)–(iterationv).
    PdSgd,
    /// Decentralized SGD with Metropolis weights.
    Dsgd,
    /// Choco-SGD (Koloskova et al. 2019, Algorithm 2).
    ChocoSgd,
    /// LEAD (Liu et al., ICLR 2021, Algorithm 1).
    Lead,
    /// BEER (Zhao et al., NeurIPS 2022, Algorithm 1).
    Beer,
    /// Compressed gradient tracking (Liao et al. 2021, Algorithm 1).
    CGt,
    /// SPARQ-SGD (Singh et al. 2019, Algorithm 1).
    SparqSgd,
}

impl AlgorithmKind {
    /// Every algorithm, in the order of the docs.
    pub const ALL: [AlgorithmKind; 8] = [
        Self::CpSgd,
        Self::PdSgd,
        Self::Dsgd,
        Self::ChocoSgd,
        Self::Lead,
        Self::Beer,
        Self::CGt,
        Self::SparqSgd,
    ];

    /// The config name.
    pub fn name(self) -> &'static str {
        match self {
            Self::CpSgd => "cp-sgd",
            Self::PdSgd => "pd-sgd",
            Self::Dsgd => "dsgd",
            Self::ChocoSgd => "choco-sgd",
            Self::Lead => "lead",
            Self::Beer => "beer",
            Self::CGt => "c-gt",
            Self::SparqSgd => "sparq-sgd",
        }
    }

    /// Whether it takes an event trigger: it sends a difference against a
    /// reference both ends hold, which a skipped message leaves as it is.
    pub fn takes_trigger(self) -> bool {
        match self {
            Self::CpSgd | Self::ChocoSgd | Self::SparqSgd => true,
            Self::PdSgd | Self::Dsgd | Self::Lead | Self::Beer | Self::CGt => false,
        }
    }
}

/// An algorithm with its own parameters, every one a schedule. Serde
/// writes it as a config names it, tagged by `kind`:
/// `{ kind = "dsgd", eta = { scale = 0.05, power = 0.0 } }` (how
/// summary.json records an experiment). What it reads back is not
/// validated: configs are read and checked by `config/algorithms.rs`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Algorithm {
    /// CP-SGD: step η, consensus gain γ, dual gain ω, tracking rate α_x.
    CpSgd {
        eta: Schedule,
        gamma: Schedule,
        omega: Schedule,
        alpha_x: Schedule,
    },
    /// PD-SGD: CP-SGD without compression or reference point.
    PdSgd {
        eta: Schedule,
        gamma: Schedule,
        omega: Schedule,
    },
    /// DSGD: the step alone.
    Dsgd { eta: Schedule },
    /// Choco-SGD: step η, consensus step γ.
    ChocoSgd { eta: Schedule, gamma: Schedule },
    /// LEAD: step η, dual gain γ, reference rate α.
    Lead {
        eta: Schedule,
        gamma: Schedule,
        alpha: Schedule,
    },
    /// BEER: step η, mixing gain γ.
    Beer { eta: Schedule, gamma: Schedule },
    /// C-GT: step η, mixing gains γ_x, γ_y, reference rates α_x, α_y.
    CGt {
        eta: Schedule,
        gamma_x: Schedule,
        gamma_y: Schedule,
        alpha_x: Schedule,
        alpha_y: Schedule,
    },
    /// SPARQ-SGD: Choco-SGD's step and gain, mixing every `sync_every`
    /// rounds.
    SparqSgd {
        eta: Schedule,
        gamma: Schedule,
        sync_every: u64,
    },
}

impl Algorithm {
    /// Which algorithm it is.
    pub fn kind(&self) -> AlgorithmKind {
        match self {
            Self::CpSgd { .. } => AlgorithmKind::CpSgd,
            Self::PdSgd { .. } => AlgorithmKind::PdSgd,
            Self::Dsgd { .. } => AlgorithmKind::Dsgd,
            Self::ChocoSgd { .. } => AlgorithmKind::ChocoSgd,
            Self::Lead { .. } => AlgorithmKind::Lead,
            Self::Beer { .. } => AlgorithmKind::Beer,
            Self::CGt { .. } => AlgorithmKind::CGt,
            Self::SparqSgd { .. } => AlgorithmKind::SparqSgd,
        }
    }

    /// The step size η, which every algorithm has.
    pub fn eta(&self) -> Schedule {
        match *self {
            Self::CpSgd { eta, .. }
            | Self::PdSgd { eta, .. }
            | Self::Dsgd { eta }
            | Self::ChocoSgd { eta, .. }
            | Self::Lead { eta, .. }
            | Self::Beer { eta, .. }
            | Self::CGt { eta, .. }
            | Self::SparqSgd { eta, .. } => eta,
        }
    }
}

impl Algorithm {
    /// Every parameter that is a schedule, `eta` first (each validated
    /// positive).
    pub fn schedules(&self) -> Vec<Schedule> {
        match *self {
            Self::CpSgd {
                eta,
                gamma,
                omega,
                alpha_x,
            } => vec![eta, gamma, omega, alpha_x],
            Self::PdSgd { eta, gamma, omega } => vec![eta, gamma, omega],
            Self::Dsgd { eta } => vec![eta],
            Self::ChocoSgd { eta, gamma }
            | Self::Beer { eta, gamma }
            | Self::SparqSgd { eta, gamma, .. } => vec![eta, gamma],
            Self::Lead { eta, gamma, alpha } => vec![eta, gamma, alpha],
            Self::CGt {
                eta,
                gamma_x,
                gamma_y,
                alpha_x,
                alpha_y,
            } => vec![eta, gamma_x, gamma_y, alpha_x, alpha_y],
        }
    }

    /// What it sends, and when: the one rule the round protocol's ledger,
    /// `cpsgd check`, summary.json and the page read. A round that does not
    /// send is the local step `x ← x − η_t g` alone (LEAD's round 0,
    /// SPARQ-SGD's rounds between synchronizations): no message, no bytes,
    /// no link time. Vectors per message: each compressed on its own, one
    /// payload section each, in order (BEER: `x − h`, `v − s`; C-GT:
    /// `x − h^x`, `y − h^y`).
    pub fn traffic(&self) -> Traffic {
        let every_round = Traffic {
            every: 1,
            from_round: 0,
            sections: 1,
        };
        match *self {
            Self::Lead { .. } => Traffic {
                from_round: 1,
                ..every_round
            },
            Self::SparqSgd { sync_every, .. } => Traffic {
                every: sync_every,
                ..every_round
            },
            Self::Beer { .. } | Self::CGt { .. } => Traffic {
                sections: 2,
                ..every_round
            },
            Self::CpSgd { .. } | Self::PdSgd { .. } | Self::Dsgd { .. } | Self::ChocoSgd { .. } => {
                every_round
            }
        }
    }

    /// Vectors per message ([`Traffic::sections`]).
    pub fn sections(&self) -> usize {
        self.traffic().sections
    }

    /// Whether round `t` exchanges messages ([`Traffic::communicates`]).
    pub fn communicates(&self, t: u64) -> bool {
        self.traffic().communicates(t)
    }

    /// How many of rounds `0..rounds` communicate.
    pub fn messages_in(&self, rounds: u64) -> u64 {
        self.traffic().messages_in(rounds)
    }
}

/// How often an algorithm sends and how much: one message to its
/// neighbours in every round `t >= from_round` with `t + 1` a multiple of
/// `every`, of `sections` vectors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Traffic {
    /// Rounds per message (SPARQ-SGD: `sync_every`; 1 otherwise).
    pub every: u64,
    /// The first round that may send (LEAD: 1; 0 otherwise).
    pub from_round: u64,
    /// Vectors per message, one payload section each.
    pub sections: usize,
}

impl Traffic {
    /// Whether round `t` sends.
    pub fn communicates(&self, t: u64) -> bool {
        t >= self.from_round && (t + 1).is_multiple_of(self.every)
    }

    /// How many of rounds `0..rounds` send.
    pub fn messages_in(&self, rounds: u64) -> u64 {
        rounds / self.every - rounds.min(self.from_round) / self.every
    }

    /// Messages per round in the long run: `1 / every`.
    pub fn messages_per_round(&self) -> f64 {
        1.0 / self.every as f64
    }
}

/// The size of one message: every section of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageSize {
    /// Payload bytes.
    pub payload_bytes: usize,
    /// The paper's bits.
    pub nominal_bits: u64,
}

impl MessageSize {
    /// `sections` payloads of `codec`, back to back.
    pub fn of(sections: usize, codec: &dyn Compressor) -> Self {
        Self {
            payload_bytes: sections * codec.payload_len(),
            nominal_bits: sections as u64 * codec.nominal_bits(),
        }
    }
}

/// Parameters of an experiment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// The algorithm and its own parameters.
    pub algorithm: Algorithm,
    /// Event trigger `c_k` (CP-SGD, Choco-SGD, SPARQ-SGD): a message
    /// whose difference has squared norm at most `c_k` is skipped. The
    /// agent applies it, whatever the algorithm, so it lives here.
    pub trigger: Option<Schedule>,
}

/// Everything an experiment fixes for its agents.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentSpec {
    /// Name (also the output folder).
    pub name: String,
    /// Compressor of the messages.
    pub compressor: CompressorSpec,
    /// Parameters.
    pub params: Params,
}

impl ExperimentSpec {
    /// Which algorithm it runs.
    pub fn kind(&self) -> AlgorithmKind {
        self.params.algorithm.kind()
    }

    /// One message's size at dimension `dim`; an error if the compressor
    /// cannot be built for it.
    pub fn message_size(
        &self,
        dim: usize,
        wire: WireFloat,
    ) -> Result<MessageSize, super::SetupError> {
        let codec = self
            .compressor
            .build(dim, wire)
            .map_err(super::SetupError::Compressor)?;
        Ok(MessageSize::of(self.params.algorithm.sections(), &*codec))
    }
}
