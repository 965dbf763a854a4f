//! What the sweep hands the report: its keys, its points and what
//! happened to each.

use crate::summary::{ExperimentSummary, Summary};

/// Everything the sweep report shows.
#[derive(Debug)]
pub struct SweepView {
    /// The sweep file, as given.
    pub source: String,
    /// The base config, as given.
    pub base: String,
    /// `processes` or `in-process`.
    pub engine: String,
    /// The grid keys, in file order.
    pub keys: Vec<KeyView>,
    /// The grid points, in grid order.
    pub points: Vec<PointView>,
}

/// One grid key.
#[derive(Debug)]
pub struct KeyView {
    /// The key as written in the sweep file.
    pub key: String,
    /// Its short name in point ids and labels.
    pub short: String,
    /// Its values as text (TOML, strings bare).
    pub values: Vec<String>,
    /// Its values as they appear in point ids: `top-k-k2`.
    pub slugs: Vec<String>,
    /// True for the top-level `seed`: the frontier averages over it.
    pub seed: bool,
}

impl KeyView {
    /// True when the key takes more than one value.
    pub fn varying(&self) -> bool {
        self.values.len() > 1
    }
}

/// What happened to a grid point in this invocation.
#[derive(Debug, Clone, PartialEq)]
pub enum PointState {
    /// Run now.
    Ran,
    /// Finished by an earlier invocation, not run again.
    Skipped,
    /// Run now, and failed.
    Failed(String),
    /// Not run: the sweep was stopped first.
    NotRun,
}

/// One grid point.
#[derive(Debug)]
pub struct PointView {
    /// Its id, also its folder under `runs/`.
    pub id: String,
    /// Index of its value of every key.
    pub choice: Vec<usize>,
    /// Its experiments, in config order.
    pub experiments: Vec<String>,
    /// What happened.
    pub state: PointState,
    /// Its `summary.json`, when there is one.
    pub summary: Option<Summary>,
    /// True when `runs/<id>/index.html` exists.
    pub has_page: bool,
}

impl PointView {
    /// The summary entry of experiment `name`.
    pub fn experiment(&self, name: &str) -> Option<&ExperimentSummary> {
        self.summary
            .as_ref()?
            .experiments
            .iter()
            .find(|e| e.name == name)
    }

    /// Why the point counts as failed; `None` when every experiment is ok.
    pub fn failure(&self) -> Option<String> {
        match &self.state {
            PointState::Failed(m) => return Some(m.clone()),
            PointState::NotRun => return Some("not run: the sweep was stopped first".into()),
            PointState::Ran | PointState::Skipped => {}
        }
        let Some(s) = &self.summary else {
            return Some("the run wrote no summary.json".into());
        };
        let bad: Vec<String> = s
            .experiments
            .iter()
            .filter(|e| !e.status.finished())
            .map(|e| {
                format!(
                    "{}: {}",
                    e.name,
                    e.error.clone().unwrap_or_else(|| e.status.to_string())
                )
            })
            .collect();
        if s.partial {
            return Some(s.reason.clone().unwrap_or_else(|| "partial run".into()));
        }
        (!bad.is_empty()).then(|| bad.join("; "))
    }
}

/// The target residual of every run, when all share one.
pub(super) fn common_target(view: &SweepView) -> Option<f64> {
    let mut t: Option<f64> = None;
    for s in view.points.iter().filter_map(|p| p.summary.as_ref()) {
        match t {
            None => t = Some(s.target_residual),
            Some(v) if v.to_bits() == s.target_residual.to_bits() => {}
            Some(_) => return None,
        }
    }
    t
}

pub(super) fn target_text(view: &SweepView) -> String {
    common_target(view).map_or_else(|| "the target".to_string(), |t| format!("{t}"))
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{exp, point};
    use super::*;

    #[test]
    fn failures_name_what_went_wrong() {
        let mut p = point("0", vec![0, 0], vec![exp("a", "diverged", f64::NAN, None)]);
        assert!(p.failure().unwrap().contains("a: diverged"));
        p.state = PointState::NotRun;
        p.summary = None;
        assert!(p.failure().unwrap().contains("not run"));
        let ok = point("1", vec![0, 0], vec![exp("a", "ok", 0.5, Some(1))]);
        assert_eq!(ok.failure(), None);
    }
}
