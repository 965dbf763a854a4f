//! How a run ended: the one place that decides `summary.json`'s status,
//! its `partial` and `reason`, and the exit code.

use crate::engine::Cut;
use crate::failure::{CmdResult, Failure};
use crate::summary::{ExperimentSummary, RunStatus, Status};
use std::path::Path;

/// How a run ended.
#[derive(Debug)]
pub enum RunEnd {
    /// Every experiment ran every round (`growing` ones with a warning).
    Finished,
    /// Every experiment ended, but these did not finish (diverged,
    /// failed): `name: why`, of `of` experiments.
    ExperimentsFailed { failed: Vec<String>, of: usize },
    /// Stopped before every experiment finished: why, when known.
    Interrupted(Option<String>),
    /// Something outside the experiments failed the run (see [`Cut`]).
    Failed {
        reason: String,
        error: anyhow::Error,
    },
    /// The engine could not start: no experiment ran.
    NotStarted(Failure),
}

impl RunEnd {
    /// The end of a run that `cut` ended early (if it did) with these
    /// experiments.
    pub fn of(cut: Option<Cut>, experiments: &[ExperimentSummary]) -> RunEnd {
        match cut {
            Some(Cut::Failed { reason, error }) => return RunEnd::Failed { reason, error },
            Some(Cut::Interrupted(why)) => return RunEnd::Interrupted(Some(why)),
            None => {}
        }
        if let Some(e) = experiments.iter().find(|e| e.status == Status::Stopped) {
            return RunEnd::Interrupted(e.error.clone());
        }
        let failed: Vec<String> = experiments
            .iter()
            .filter(|e| !e.status.finished())
            .map(|e| {
                let why = e.error.clone().unwrap_or_else(|| e.status.to_string());
                format!("{}: {why}", e.name)
            })
            .collect();
        if failed.is_empty() {
            RunEnd::Finished
        } else {
            RunEnd::ExperimentsFailed {
                failed,
                of: experiments.len(),
            }
        }
    }

    /// `summary.json`'s status.
    pub fn status(&self) -> RunStatus {
        match self {
            RunEnd::Finished => RunStatus::Ok,
            RunEnd::Interrupted(_) => RunStatus::Partial,
            RunEnd::ExperimentsFailed { .. } | RunEnd::Failed { .. } | RunEnd::NotStarted(_) => {
                RunStatus::Failed
            }
        }
    }

    /// True when the run stopped before every experiment finished.
    pub fn partial(&self) -> bool {
        matches!(self, RunEnd::Interrupted(_) | RunEnd::Failed { .. })
    }

    /// Why it is partial or, when it never started, why it failed.
    pub fn reason(&self) -> Option<String> {
        match self {
            RunEnd::Interrupted(why) => why.clone(),
            RunEnd::Failed { reason, .. } => Some(reason.clone()),
            RunEnd::NotStarted(f) => Some(format!("{:#}", f.error())),
            RunEnd::Finished | RunEnd::ExperimentsFailed { .. } => None,
        }
    }

    /// The command's result: the run's folder is `out`; a report that
    /// could not be drawn is the failure of a finished run, and said
    /// beside any other.
    pub fn exit(self, out: &Path, report_error: Option<anyhow::Error>) -> CmdResult {
        let failure = match self {
            RunEnd::Finished => return report_error.map_or(Ok(()), |e| Err(Failure::Run(e))),
            RunEnd::NotStarted(f) => f,
            RunEnd::Failed { error, .. } => Failure::of_run(error),
            RunEnd::Interrupted(why) => Failure::Run(anyhow::anyhow!(
                "{}; the rounds completed so far are in {} (summary.json is marked partial)",
                why.as_deref().unwrap_or("the run stopped early"),
                out.display()
            )),
            RunEnd::ExperimentsFailed { failed, of } => Failure::Run(anyhow::anyhow!(
                "{} of {of} experiments failed: {}",
                failed.len(),
                failed.join("; ")
            )),
        };
        if let Some(e) = report_error {
            eprintln!("error: {e:#}");
        }
        Err(failure)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn experiment(name: &str, status: &str, error: Option<&str>) -> ExperimentSummary {
        // through JSON, so optional fields take their defaults
        let mut e: ExperimentSummary = serde_json::from_value(serde_json::json!({
            "name": name,
            "algorithm": { "kind": "dsgd", "eta": { "scale": 0.05 } },
            "compressor": { "kind": "identity" },
            "label": "dsgd",
            "status": status,
            "rounds": 30,
            "rounds_completed": 30,
            "final_residual": 0.0,
            "min_residual": 0.0,
            "bits": 1000,
            "wire_bytes": 2000,
            "payload_bytes": 8,
            "message_bytes": 48,
            "message_bits": 40,
            "wall_seconds": 0.1,
        }))
        .expect("an experiment summary");
        e.error = error.map(str::to_string);
        e
    }

    fn exit_text(end: RunEnd) -> (u8, String) {
        let f = end
            .exit(Path::new("runs/x"), None)
            .expect_err("the run failed");
        (f.code(), format!("{:#}", f.error()))
    }

    #[test]
    fn finished_experiments_end_the_run_ok() {
        let e = [
            experiment("a", "ok", None),
            experiment("b", "growing", None),
        ];
        let end = RunEnd::of(None, &e);
        assert!(matches!(end, RunEnd::Finished));
        assert_eq!(
            (end.status(), end.partial(), end.reason()),
            (RunStatus::Ok, false, None)
        );
        assert!(end.exit(Path::new("runs/x"), None).is_ok());
    }

    #[test]
    fn a_report_not_drawn_fails_a_finished_run() {
        let end = RunEnd::of(None, &[experiment("a", "ok", None)]);
        let f = end
            .exit(Path::new("runs/x"), Some(anyhow::anyhow!("no plot")))
            .expect_err("the report failed");
        assert_eq!((f.code(), f.error().to_string()), (1, "no plot".into()));
    }

    #[test]
    fn experiments_that_did_not_finish_fail_the_run_naming_each() {
        let e = [
            experiment("a", "ok", None),
            experiment("b", "diverged", Some("x is NaN at round 3")),
            experiment("c", "failed", None),
        ];
        let end = RunEnd::of(None, &e);
        assert_eq!(
            (end.status(), end.partial(), end.reason()),
            (RunStatus::Failed, false, None)
        );
        assert_eq!(
            exit_text(end),
            (
                1,
                "2 of 3 experiments failed: b: x is NaN at round 3; c: failed".into()
            )
        );
    }

    #[test]
    fn a_stopped_experiment_makes_the_run_partial_before_a_failed_one() {
        let e = [
            experiment("a", "failed", Some("disk full")),
            experiment("b", "stopped", Some("interrupted by SIGINT after round 7")),
        ];
        let end = RunEnd::of(None, &e);
        assert_eq!(
            (end.status(), end.partial(), end.reason().as_deref()),
            (
                RunStatus::Partial,
                true,
                Some("interrupted by SIGINT after round 7")
            )
        );
        let (code, text) = exit_text(end);
        assert_eq!(code, 1);
        assert!(
            text.starts_with(
                "interrupted by SIGINT after round 7; the rounds completed so far are in runs/x"
            ),
            "{text}"
        );
    }

    #[test]
    fn a_cut_decides_over_the_experiments() {
        let e = [experiment("a", "stopped", Some("stopped at round 2"))];
        let stop = Cut::Interrupted("interrupted before seed 3".into());
        let end = RunEnd::of(Some(stop), &e);
        assert_eq!(end.reason().as_deref(), Some("interrupted before seed 3"));
        assert_eq!(end.status(), RunStatus::Partial);
        let failed = Cut::Failed {
            reason: "an agent failed".into(),
            error: anyhow::anyhow!("agent 2 exited with status 9"),
        };
        let end = RunEnd::of(Some(failed.of_seed(4)), &e);
        assert_eq!(
            (end.status(), end.partial(), end.reason().as_deref()),
            (RunStatus::Failed, true, Some("seed 4: an agent failed"))
        );
        assert_eq!(
            exit_text(end),
            (1, "seed 4: agent 2 exited with status 9".into())
        );
    }

    #[test]
    fn agents_of_another_build_are_bad_usage() {
        let mismatch = node::version::VersionMismatch {
            who: "agent 1".into(),
            theirs: "0.0.0".into(),
        };
        let end = RunEnd::of(
            Some(Cut::Failed {
                reason: "an agent failed".into(),
                error: anyhow::Error::new(mismatch).context("agent 1 did not start"),
            }),
            &[],
        );
        assert_eq!(exit_text(end).0, 2);
    }

    #[test]
    fn a_run_that_never_started_says_why_and_keeps_its_exit_code() {
        let end = RunEnd::NotStarted(Failure::Usage(anyhow::anyhow!("no agent binary")));
        assert_eq!(
            (end.status(), end.partial(), end.reason().as_deref()),
            (RunStatus::Failed, false, Some("no agent binary"))
        );
        assert_eq!(exit_text(end), (2, "no agent binary".into()));
    }
}
