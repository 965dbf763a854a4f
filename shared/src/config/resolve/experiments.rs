//! `[[experiment]]`: each one's name, algorithm keys and compressor.

use crate::algorithm::ExperimentSpec;
use crate::compress::CompressorSpec;
use crate::config::algorithms;
use crate::config::error::{ConfigError, invalid};
use crate::config::schema::ExperimentConfig;

fn resolve_experiment(
    i: usize,
    e: &ExperimentConfig,
    dim: usize,
) -> Result<ExperimentSpec, ConfigError> {
    check_name(i, &e.name)?;
    let params = algorithms::read(i, e)?;
    let compressor = compressor_of(i, e, dim)?;
    Ok(ExperimentSpec {
        name: e.name.clone(),
        compressor,
        params,
    })
}

/// A name that is also a usable folder name.
fn check_name(i: usize, name: &str) -> Result<(), ConfigError> {
    let name_ok = !name.is_empty()
        && name != "."
        && name != ".."
        && name.len() <= 100
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c));
    if name_ok {
        return Ok(());
    }
    Err(invalid(
        format!("experiment[{i}].name"),
        format!("{name:?} is not a usable name: use 1-100 letters, digits, '.', '_' or '-'"),
    ))
}

/// The compressor given, checked against `d`, else the algorithm's own.
fn compressor_of(
    i: usize,
    e: &ExperimentConfig,
    dim: usize,
) -> Result<CompressorSpec, ConfigError> {
    let key = format!("experiment[{i}].compressor");
    let in_experiment = |message: String| ConfigError::Invalid {
        key: key.clone(),
        message: format!("{message} (in experiment {:?})", e.name),
    };
    match (&e.compressor, algorithms::default_compressor(e.algorithm)) {
        (Some(c), _) => {
            c.validate(dim).map_err(in_experiment)?;
            Ok(*c)
        }
        (None, Some(c)) => Ok(c),
        (None, None) => Err(in_experiment(format!("required by {}", e.algorithm.name()))),
    }
}

/// Every `[[experiment]]`, each checked, their names unique.
pub(super) fn resolve_experiments(
    configs: &[ExperimentConfig],
    dim: usize,
) -> Result<Vec<ExperimentSpec>, ConfigError> {
    if configs.is_empty() {
        return Err(invalid("experiment", "the config has no [[experiment]]"));
    }
    let mut experiments: Vec<ExperimentSpec> = Vec::with_capacity(configs.len());
    for (i, e) in configs.iter().enumerate() {
        let spec = resolve_experiment(i, e, dim)?;
        if experiments.iter().any(|x| x.name == spec.name) {
            return Err(invalid(
                format!("experiment[{i}].name"),
                format!("duplicate name {:?}", spec.name),
            ));
        }
        experiments.push(spec);
    }
    Ok(experiments)
}
