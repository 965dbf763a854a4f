//! What the numpy comparisons share: the interpreter, a scratch folder,
//! and every experiment of a config run by the in-process engine beside
//! the numpy reference, round by round.

use benches::python::numpy_python;
use benches::reference::{ReferenceRow, reference_trace};
use shared::config::{Config, Plan};
use shared::engine::{Instance, run_experiment};
use shared::metrics::TraceRow;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

/// The paper's problem and graph with exact gradients, every round
/// logged, seed 3, `wire` on the wire, and `experiments`.
pub fn paper(rounds: u64, wire: &str, experiments: &str) -> String {
    format!(
        "rounds = {rounds}\nseed = 3\nwire_float = \"{wire}\"\nlog_every = 1\n\n\
         [problem]\nkind = \"logistic-nonconvex\"\ndim = 10\nsamples_per_agent = 200\n\
         lambda = 0.001\nalpha = 1.0\nnoise_variance = 0.0\n\n[graph]\nkind = \"paper\"\n{experiments}"
    )
}

/// A scratch folder removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let p =
            std::env::temp_dir().join(format!("cpsgd-numpy-{tag}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&p).expect("temp dir");
        Self(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The interpreter with numpy (see `benches::python`); panics saying why
/// there is none.
pub fn python() -> PathBuf {
    numpy_python(Path::new(env!("CARGO_TARGET_TMPDIR"))).unwrap_or_else(|e| panic!("{e}"))
}

/// One experiment's rows: the engine's and numpy's of the same round.
pub type Pairs = [(TraceRow, ReferenceRow)];

/// Runs every experiment of `config` but those named in `skip` in the
/// engine and in numpy, checks that both have the same rounds and that the
/// run goes somewhere (the residual well down), and hands `compare` the
/// experiment's name and rows.
pub fn each_experiment(
    config: &str,
    tag: &str,
    skip: &[&str],
    mut compare: impl FnMut(&Instance, &str, &Pairs),
) {
    let plan = Plan::resolve(Config::parse(config).expect("config")).expect("plan");
    let inst = Instance::new(plan).expect("optimum");
    let python = python();
    let dir = TempDir::new(tag);
    for (index, spec) in inst.plan.experiments.iter().enumerate() {
        let name = spec.name.as_str();
        if skip.contains(&name) {
            continue;
        }
        let ours = engine_trace(&inst, index);
        let theirs =
            reference_trace(&python, &inst, index, &dir.0).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(theirs.len(), ours.len(), "{name}: numpy rows");
        let pairs: Vec<(TraceRow, ReferenceRow)> = ours.into_iter().zip(theirs).collect();
        for (r, p) in &pairs {
            assert_eq!(r.round, p.round, "{name}: round numbers");
        }
        let (first, last) = (pairs[0].0.residual, pairs[pairs.len() - 1].0.residual);
        assert!(last < 1e-2 * first, "{name}: residual {first} -> {last}");
        compare(&inst, name, &pairs);
    }
}

fn engine_trace(inst: &Instance, index: usize) -> Vec<TraceRow> {
    let mut rows = Vec::new();
    run_experiment(inst, index, &mut |row| {
        rows.push(*row);
        ControlFlow::Continue(())
    })
    .expect("the experiment runs");
    rows
}

/// Largest `|a − b| / max(|a|, |b|)` of one column over `rows`, and its
/// round (the first such).
pub fn worst<'a>(
    rows: impl IntoIterator<Item = &'a (TraceRow, ReferenceRow)>,
    col: impl Fn(&TraceRow, &ReferenceRow) -> (f64, f64),
) -> (f64, u64) {
    rows.into_iter()
        .map(|(r, p)| {
            let (a, b) = col(r, p);
            let scale = a.abs().max(b.abs());
            let rel = if scale == 0.0 {
                0.0
            } else {
                (a - b).abs() / scale
            };
            (rel, r.round)
        })
        .fold((0.0, 0), |m, x| if x.0 > m.0 { x } else { m })
}
