//! Where the agents' samples come from: the classifier's, one LIBSVM file
//! per agent, or synthetic; and `d` with them.

use super::Scope;
use crate::config::checks::read;
use crate::config::error::{ConfigError, invalid};
use crate::config::learning::Classifier;
use crate::config::plan::{AgentInputs, DataSource};
use crate::config::schema::ProblemConfig;
use crate::problem::{DataError, LibsvmData, LocalProblem, Loss, parse_libsvm};
use std::sync::Arc;

/// The objective's loss and numbers, shared by every agent.
#[derive(Debug, Clone, Copy)]
pub(super) struct Objective {
    pub loss: Loss,
    pub lambda: f64,
    pub alpha: f64,
}

impl Objective {
    fn local(self, dim: usize, x: LibsvmData) -> Arc<LocalProblem> {
        Arc::new(LocalProblem::new(
            self.loss,
            self.lambda,
            self.alpha,
            dim,
            x.features,
            x.targets,
        ))
    }
}

/// The agents' data, `d`, and the fewest samples an agent has (the
/// largest minibatch).
pub(super) struct Data {
    pub source: DataSource,
    pub dim: usize,
    pub min_samples: usize,
}

pub(super) fn resolve_data(
    p: &ProblemConfig,
    classifier: Option<&Classifier>,
    objective: Objective,
    agents: usize,
    scope: Scope<'_>,
) -> Result<Data, ConfigError> {
    match (classifier, &p.data_files) {
        (Some(k), _) => Ok(Data {
            source: k.data.clone(),
            dim: k.layers.params(),
            min_samples: k.min_samples,
        }),
        (None, Some(files)) => {
            check_files(p, files, agents)?;
            let dim = p.dim.map(|d| d as usize);
            match scope {
                Scope::Agent(agent, inputs) => own_file(files, dim, objective, agent, inputs),
                Scope::All => every_file(files, dim, objective),
            }
        }
        (None, None) => synthetic(p),
    }
}

/// One file per agent, and no sample count beside them.
fn check_files(p: &ProblemConfig, files: &[String], agents: usize) -> Result<(), ConfigError> {
    if p.samples_per_agent.is_some() {
        return Err(invalid(
            "problem.samples_per_agent",
            "not used with problem.data_files",
        ));
    }
    if files.len() != agents {
        return Err(invalid(
            "problem.data_files",
            format!(
                "{} files for {agents} agents; give one file per agent",
                files.len()
            ),
        ));
    }
    Ok(())
}

/// An agent's own file, given with its plan (`d` given too).
fn own_file(
    files: &[String],
    dim: Option<usize>,
    objective: Objective,
    agent: usize,
    inputs: AgentInputs<'_>,
) -> Result<Data, ConfigError> {
    let d = dim.ok_or_else(|| invalid("problem.dim", "an agent's plan must give the dimension"))?;
    let text = inputs.data.ok_or_else(|| {
        invalid(
            "problem.data_files",
            format!("agent {agent}: its data did not come with its plan"),
        )
    })?;
    let x = parse_libsvm(text, &files[agent], Some(d), objective.loss)?;
    let min_samples = x.targets.len();
    let local = objective.local(d, x);
    Ok(Data {
        source: DataSource::Own { agent, local },
        dim: d,
        min_samples,
    })
}

/// Every agent's file, read; `d` given or the files' common one.
fn every_file(
    files: &[String],
    dim: Option<usize>,
    objective: Objective,
) -> Result<Data, ConfigError> {
    let mut parsed = Vec::with_capacity(files.len());
    for f in files {
        parsed.push((f, parse_libsvm(&read(f)?, f, dim, objective.loss)?));
    }
    let d = match dim {
        Some(d) => d,
        None => common_dim(&parsed)?,
    };
    let min_samples = parsed
        .iter()
        .map(|(_, x)| x.targets.len())
        .min()
        .unwrap_or(0);
    let locals = parsed
        .into_iter()
        .map(|(_, x)| objective.local(d, x))
        .collect();
    Ok(Data {
        source: DataSource::Files(locals),
        dim: d,
        min_samples,
    })
}

/// The files' `d` without `problem.dim`: all must have the same.
fn common_dim(parsed: &[(&String, LibsvmData)]) -> Result<usize, ConfigError> {
    let (f0, first) = &parsed[0];
    for (f, data) in &parsed[1..] {
        if data.max_index != first.max_index {
            return Err(ConfigError::Data(DataError::Shape {
                file: f.to_string(),
                reason: format!(
                    "{} features, but {f0} has {}; set problem.dim if the files are sparse",
                    data.max_index, first.max_index
                ),
            }));
        }
    }
    Ok(first.max_index)
}

fn synthetic(p: &ProblemConfig) -> Result<Data, ConfigError> {
    let m = p.samples_per_agent.unwrap_or(200);
    if m == 0 {
        return Err(invalid("problem.samples_per_agent", "must be at least 1"));
    }
    let d = p.dim.unwrap_or(10);
    if m.saturating_mul(d) > 1 << 31 {
        return Err(invalid(
            "problem.samples_per_agent",
            format!("{m} samples x {d} dimensions per agent is too large"),
        ));
    }
    Ok(Data {
        source: DataSource::Synthetic {
            samples: m as usize,
        },
        dim: d as usize,
        min_samples: m as usize,
    })
}
