//! `[problem]`: the objective's numbers, the classifier's keys, the
//! oracle, the initial points and the optimum keys.

use super::Scope;
use super::data::{Data, Objective, resolve_data};
use crate::config::checks::{non_negative, positive, read};
use crate::config::error::{ConfigError, invalid};
use crate::config::learning::{self, Classifier};
use crate::config::optimum;
use crate::config::plan::{InitialPoints, ProblemSpec};
use crate::config::schema::{Config, OracleName, ProblemConfig};
use crate::problem::{Loss, OracleKind, has_unique_minimiser, parse_x0_csv};

pub(super) fn resolve_problem(
    c: &Config,
    agents: usize,
    scope: Scope<'_>,
) -> Result<ProblemSpec, ConfigError> {
    let p = &c.problem;
    let loss = p.kind.loss();
    let lambda = non_negative(
        "problem.lambda",
        p.lambda
            .unwrap_or(if loss == Loss::Logistic { 0.001 } else { 0.0 }),
    )?;
    let alpha = positive("problem.alpha", p.alpha.unwrap_or(1.0))?;
    let variance = non_negative("problem.noise_variance", p.noise_variance)?;
    check_noise_mean_and_dim(p)?;
    refuse_quadratic_keys(p, loss)?;
    let objective = Objective {
        loss,
        lambda,
        alpha,
    };
    let classifier = resolve_classifier(c, objective, agents, scope)?;
    let Data {
        source,
        dim,
        min_samples,
    } = resolve_data(p, classifier.as_ref(), objective, agents, scope)?;
    let oracle = resolve_oracle(p, variance, min_samples)?;
    let x0 = initial_points(c, scope, agents, dim, classifier.as_ref())?;
    refuse_optimum_keys_without_minimiser(p, loss, lambda)?;
    // x* is the orchestrator's: an agent never reads its file
    let x_star_file = match scope {
        Scope::All => p.x_star_file.as_deref(),
        Scope::Agent(..) => None,
    };
    let optimum = optimum::resolve(p.optimum.as_ref(), x_star_file, dim)?;
    Ok(ProblemSpec {
        loss,
        lambda,
        alpha,
        dim,
        data: source,
        x0,
        oracle,
        optimum,
        layers: classifier.as_ref().map(|k| k.layers.clone()),
        test: classifier.and_then(|k| k.test),
    })
}

fn check_noise_mean_and_dim(p: &ProblemConfig) -> Result<(), ConfigError> {
    if !p.noise_mean.is_finite() {
        return Err(invalid(
            "problem.noise_mean",
            format!("must be finite, got {}", p.noise_mean),
        ));
    }
    if let Some(d) = p.dim
        && !(1..=100_000_000).contains(&d)
    {
        return Err(invalid(
            "problem.dim",
            format!("must be in 1..=1e8, got {d}"),
        ));
    }
    Ok(())
}

/// A quadratic has no samples: neither files, a count, nor batches.
fn refuse_quadratic_keys(p: &ProblemConfig, loss: Loss) -> Result<(), ConfigError> {
    if loss != Loss::Quadratic {
        return Ok(());
    }
    if p.data_files.is_some() {
        return Err(invalid(
            "problem.data_files",
            "not used by problem \"quadratic\"",
        ));
    }
    if p.samples_per_agent.is_some() {
        return Err(invalid(
            "problem.samples_per_agent",
            "not used by problem \"quadratic\"",
        ));
    }
    if p.oracle == Some(OracleName::Minibatch) {
        return Err(invalid(
            "problem.oracle",
            "problem \"quadratic\" has no samples to batch",
        ));
    }
    Ok(())
}

/// A classifier's keys and data, or `None` (its keys refused) for the
/// other problems; then `[report] target` checked against it.
fn resolve_classifier(
    c: &Config,
    objective: Objective,
    agents: usize,
    scope: Scope<'_>,
) -> Result<Option<Classifier>, ConfigError> {
    let p = &c.problem;
    let classifier = if objective.loss.classifies() {
        let agent = match scope {
            Scope::All => None,
            Scope::Agent(a, inputs) => Some((a, inputs)),
        };
        let numbers = (objective.lambda, objective.alpha);
        Some(learning::resolve(
            p,
            objective.loss,
            numbers,
            agents,
            c.seed,
            agent,
        )?)
    } else {
        learning::refuse_keys(p, p.kind.name())?;
        None
    };
    learning::check_goal(
        c.report.target.as_ref(),
        classifier.as_ref(),
        matches!(scope, Scope::Agent(..)),
    )?;
    Ok(classifier)
}

fn resolve_oracle(
    p: &ProblemConfig,
    variance: f64,
    min_samples: usize,
) -> Result<OracleKind, ConfigError> {
    match p.oracle.unwrap_or(OracleName::Gaussian) {
        OracleName::Gaussian => {
            if p.batch_size.is_some() {
                return Err(invalid(
                    "problem.batch_size",
                    "only used with oracle = \"minibatch\"",
                ));
            }
            Ok(OracleKind::Gaussian {
                variance,
                mean: p.noise_mean,
            })
        }
        OracleName::Minibatch => {
            let b = p.batch_size.ok_or_else(|| {
                invalid("problem.batch_size", "required by oracle = \"minibatch\"")
            })?;
            if b == 0 || b as usize > min_samples {
                return Err(invalid(
                    "problem.batch_size",
                    format!("must be in 1..={min_samples} (samples per agent), got {b}"),
                ));
            }
            Ok(OracleKind::Minibatch {
                batch: b as usize,
                variance,
                mean: p.noise_mean,
            })
        }
    }
}

fn initial_points(
    c: &Config,
    scope: Scope<'_>,
    agents: usize,
    dim: usize,
    classifier: Option<&Classifier>,
) -> Result<InitialPoints, ConfigError> {
    let x0 = match (&c.problem.x0_file, scope) {
        (Some(f), Scope::All) => InitialPoints::File(parse_x0_csv(&read(f)?, f, agents, dim)?),
        (Some(f), Scope::Agent(agent, inputs)) => {
            let text = inputs.x0.ok_or_else(|| {
                invalid(
                    "problem.x0_file",
                    format!("agent {agent}: its initial point did not come with its plan"),
                )
            })?;
            let mut rows = parse_x0_csv(text, f, 1, dim)?;
            InitialPoints::Own {
                agent,
                x0: rows.remove(0),
            }
        }
        (None, _) => match classifier {
            Some(k) if c.problem.kind.loss() == Loss::Mlp => {
                InitialPoints::Shared(k.layers.glorot(c.seed))
            }
            Some(_) => InitialPoints::Shared(vec![0.0; dim]),
            None => InitialPoints::UnitCube,
        },
    };
    Ok(x0)
}

/// No `x*` to give or to search for without a unique minimiser.
fn refuse_optimum_keys_without_minimiser(
    p: &ProblemConfig,
    loss: Loss,
    lambda: f64,
) -> Result<(), ConfigError> {
    if has_unique_minimiser(loss, lambda) {
        return Ok(());
    }
    let given = [
        ("x_star_file", p.x_star_file.is_some()),
        ("optimum", p.optimum.is_some()),
    ]
    .into_iter()
    .find(|(_, given)| *given);
    let Some((key, _)) = given else {
        return Ok(());
    };
    Err(invalid(
        format!("problem.{key}"),
        format!(
            "problem {:?}{} has no unique minimiser, so no x*: runs are judged by test accuracy",
            p.kind.name(),
            if lambda == 0.0 {
                " without a regularizer"
            } else {
                ""
            }
        ),
    ))
}
