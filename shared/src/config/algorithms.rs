//! The config's registry of algorithms: which keys each takes, and how
//! each key is checked, read into its typed [`Algorithm`]. The rule each
//! variant builds is the other half (`algorithm::build_rule`).

use super::error::{ConfigError, invalid};
use super::schema::{ExperimentConfig, Param};
use crate::algorithm::{Algorithm, AlgorithmKind, Params};
use crate::compress::CompressorSpec;
use crate::schedule::Schedule;

/// Reads experiment `index`'s algorithm and parameters; every key the
/// algorithm does not take is an error naming it.
pub(super) fn read(index: usize, e: &ExperimentConfig) -> Result<Params, ConfigError> {
    use AlgorithmKind as K;
    let mut k = Keys {
        index,
        e,
        taken: Vec::new(),
    };
    let algorithm = match e.algorithm {
        K::CpSgd => Algorithm::CpSgd {
            eta: k.positive("eta")?,
            gamma: k.positive("gamma")?,
            omega: k.positive("omega")?,
            alpha_x: k.fraction("alpha_x")?,
        },
        K::PdSgd => Algorithm::PdSgd {
            eta: k.positive("eta")?,
            gamma: k.positive("gamma")?,
            omega: k.positive("omega")?,
        },
        K::Dsgd => Algorithm::Dsgd {
            eta: k.positive("eta")?,
        },
        K::ChocoSgd => Algorithm::ChocoSgd {
            eta: k.positive("eta")?,
            gamma: k.positive("gamma")?,
        },
        K::Lead => Algorithm::Lead {
            eta: k.positive("eta")?,
            gamma: k.positive("gamma")?,
            alpha: k.fraction("alpha")?,
        },
        K::Beer => Algorithm::Beer {
            eta: k.positive("eta")?,
            gamma: k.positive("gamma")?,
        },
        K::CGt => Algorithm::CGt {
            eta: k.positive("eta")?,
            gamma_x: k.positive("gamma_x")?,
            gamma_y: k.positive("gamma_y")?,
            alpha_x: k.fraction("alpha_x")?,
            alpha_y: k.fraction("alpha_y")?,
        },
        K::SparqSgd => Algorithm::SparqSgd {
            eta: k.positive("eta")?,
            gamma: k.positive("gamma")?,
            sync_every: k.sync_every()?,
        },
    };
    let trigger = k.trigger()?;
    k.nothing_else()?;
    Ok(Params { algorithm, trigger })
}

/// The compressor an algorithm runs with when none is given, if it has
/// one: those that send their iterate uncompressed by nature.
pub(super) fn default_compressor(kind: AlgorithmKind) -> Option<CompressorSpec> {
    use AlgorithmKind as K;
    match kind {
        K::PdSgd | K::Dsgd => Some(CompressorSpec::identity()),
        K::CpSgd | K::ChocoSgd | K::Lead | K::Beer | K::CGt | K::SparqSgd => None,
    }
}

/// One experiment's keys, as the registry reads them.
struct Keys<'a> {
    index: usize,
    e: &'a ExperimentConfig,
    taken: Vec<&'static str>,
}

impl Keys<'_> {
    fn invalid(&self, field: &str, message: String) -> ConfigError {
        invalid(
            format!("experiment[{}].{field}", self.index),
            format!("{message} (in experiment {:?})", self.e.name),
        )
    }

    fn kind(&self) -> &'static str {
        self.e.algorithm.name()
    }

    /// Required key `field`, marked as the algorithm's own.
    fn required(&mut self, field: &'static str) -> Result<Param, ConfigError> {
        self.taken.push(field);
        let given = self.e.params().into_iter().find(|(k, _)| *k == field);
        given.and_then(|(_, v)| v).ok_or_else(|| {
            let kind = self.kind();
            self.invalid(field, format!("required by {kind}"))
        })
    }

    /// A schedule of positive scale and a power in `[-10, 10]`.
    fn positive(&mut self, field: &'static str) -> Result<Schedule, ConfigError> {
        let s = self.required(field)?.schedule();
        if !(s.scale.is_finite() && s.scale > 0.0) {
            return Err(self.invalid(field, format!("must be positive, got {}", s.scale)));
        }
        self.power(field, s)
    }

    /// [`Keys::positive`], and at most 1 if constant (a tracking rate).
    fn fraction(&mut self, field: &'static str) -> Result<Schedule, ConfigError> {
        let s = self.positive(field)?;
        if s.is_constant() && s.scale > 1.0 {
            return Err(self.invalid(field, format!("must be in (0, 1], got {}", s.scale)));
        }
        Ok(s)
    }

    fn power(&self, field: &str, s: Schedule) -> Result<Schedule, ConfigError> {
        if !s.power.is_finite() || s.power.abs() > 10.0 {
            return Err(self.invalid(
                field,
                format!(
                    "power must be a finite number in [-10, 10], got {}",
                    s.power
                ),
            ));
        }
        Ok(s)
    }

    /// SPARQ-SGD's `H`: at least 1.
    fn sync_every(&mut self) -> Result<u64, ConfigError> {
        self.taken.push("sync_every");
        match self.e.sync_every {
            None => {
                let kind = self.kind();
                Err(self.invalid("sync_every", format!("required by {kind}")))
            }
            Some(0) => Err(self.invalid(
                "sync_every",
                "must be at least 1 (1: mix every round)".into(),
            )),
            Some(h) => Ok(h),
        }
    }

    /// The event trigger, on the algorithms that take one.
    fn trigger(&mut self) -> Result<Option<Schedule>, ConfigError> {
        let Some(p) = self.e.trigger else {
            return Ok(None);
        };
        let kind = self.e.algorithm;
        if !kind.takes_trigger() {
            let takers: Vec<&str> = AlgorithmKind::ALL
                .into_iter()
                .filter(|k| k.takes_trigger())
                .map(AlgorithmKind::name)
                .collect();
            return Err(self.invalid(
                "trigger",
                format!(
                    "not a parameter of {}: only {} send a difference a trigger can skip",
                    kind.name(),
                    takers.join(", ")
                ),
            ));
        }
        let s = p.schedule();
        if !(s.scale.is_finite() && s.scale >= 0.0) {
            return Err(self.invalid(
                "trigger",
                format!("scale must be a non-negative number, got {}", s.scale),
            ));
        }
        self.power("trigger", s).map(Some)
    }

    /// The first key given that the algorithm does not take.
    fn nothing_else(&self) -> Result<(), ConfigError> {
        let given = self.e.params().into_iter().filter(|(_, v)| v.is_some());
        let sync = self.e.sync_every.map(|_| "sync_every");
        let stray = given
            .map(|(k, _)| k)
            .chain(sync)
            .find(|k| !self.taken.contains(k));
        match stray {
            Some(k) => Err(self.invalid(k, format!("not a parameter of {}", self.kind()))),
            None => Ok(()),
        }
    }
}
