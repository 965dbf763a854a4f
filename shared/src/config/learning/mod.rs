//! The `[problem]` keys of the classifiers (`softmax`, `mlp`): their
//! layers, their data (one LIBSVM file split over the agents, one file
//! per agent, or synthetic class clusters) and the held-out test samples.
//!
//! Class labels are `0..C−1` or `1..C` in the files (`1..C` when the
//! training data have no 0); inside cpsgd, and in the data an agent
//! process is given, they are always `0..C−1`.

mod keys;

pub use keys::{GoalConfig, SplitConfig, SplitName};

use super::checks::read;
use super::error::{ConfigError, invalid};
use super::plan::{AgentInputs, DataSource};
use super::schema::ProblemConfig;
use crate::problem::{
    DataError, Layers, LibsvmData, LocalProblem, Loss, Split, hold_out, parse_libsvm_within, split,
    synthetic_classes,
};
use std::sync::Arc;

/// Checks `[report] target` against the problem: a test accuracy needs a
/// classifier with test samples.
pub(super) fn check_goal(
    goal: Option<&GoalConfig>,
    classifier: Option<&Classifier>,
    agent: bool,
) -> Result<(), ConfigError> {
    let Some(g) = goal else { return Ok(()) };
    let key = "report.target.test_accuracy";
    if !(g.test_accuracy > 0.0 && g.test_accuracy <= 1.0) {
        return Err(invalid(
            key,
            format!("must be in (0, 1], got {}", g.test_accuracy),
        ));
    }
    match classifier {
        None => Err(invalid(
            key,
            "only problems \"softmax\" and \"mlp\" have a test accuracy",
        )),
        // an agent's plan holds no test samples: the orchestrator scores
        Some(k) if k.test.is_none() && !agent => Err(invalid(
            key,
            "needs test samples: problem.test_file or problem.test_fraction",
        )),
        Some(_) => Ok(()),
    }
}

/// A classifier's resolved data.
#[derive(Debug)]
pub(super) struct Classifier {
    pub layers: Layers,
    pub data: DataSource,
    pub test: Option<Arc<LocalProblem>>,
    pub min_samples: usize,
}

/// Default width of an mlp's one hidden layer.
const DEFAULT_HIDDEN: u64 = 32;
/// Defaults of the synthetic clusters.
const DEFAULT_CLASSES: u64 = 4;
const DEFAULT_DIM: u64 = 10;
const DEFAULT_SAMPLES: u64 = 200;
/// Most parameters a classifier may have.
const MAX_PARAMS: usize = 100_000_000;

/// The keys only a classifier reads, refused elsewhere.
pub(super) fn refuse_keys(p: &ProblemConfig, kind: &str) -> Result<(), ConfigError> {
    let keys = [
        ("hidden", p.hidden.is_some()),
        ("classes", p.classes.is_some()),
        ("data_file", p.data_file.is_some()),
        ("split", p.split.is_some()),
        ("test_file", p.test_file.is_some()),
        ("test_fraction", p.test_fraction.is_some()),
    ];
    match keys.iter().find(|(_, given)| *given) {
        Some((key, _)) => Err(invalid(
            format!("problem.{key}"),
            format!("only used by problems \"softmax\" and \"mlp\", not {kind:?}"),
        )),
        None => Ok(()),
    }
}

fn hidden(p: &ProblemConfig, loss: Loss) -> Result<Vec<usize>, ConfigError> {
    match (loss, &p.hidden) {
        (Loss::Softmax, Some(_)) => Err(invalid(
            "problem.hidden",
            "not used by problem \"softmax\" (softmax regression has no hidden layer)",
        )),
        (Loss::Softmax, None) => Ok(Vec::new()),
        (_, None) => Ok(vec![DEFAULT_HIDDEN as usize]),
        (_, Some(h)) if h.is_empty() => Err(invalid(
            "problem.hidden",
            "an mlp has at least one hidden layer (problem \"softmax\" has none)",
        )),
        (_, Some(h)) => h
            .iter()
            .map(|&w| {
                if (1..=100_000).contains(&w) {
                    Ok(w as usize)
                } else {
                    Err(invalid(
                        "problem.hidden",
                        format!("widths must be in 1..=100000, got {w}"),
                    ))
                }
            })
            .collect(),
    }
}

fn split_rule(p: &ProblemConfig) -> Result<Split, ConfigError> {
    Ok(match p.split {
        None | Some(SplitConfig::Named(SplitName::Iid)) => Split::Iid,
        Some(SplitConfig::Named(SplitName::ByLabel)) => Split::ByLabel,
        Some(SplitConfig::Dirichlet { dirichlet }) => {
            if !(dirichlet.is_finite() && dirichlet > 0.0) {
                return Err(invalid(
                    "problem.split.dirichlet",
                    format!("must be a positive number, got {dirichlet}"),
                ));
            }
            Split::Dirichlet(dirichlet)
        }
    })
}

fn check_keys(p: &ProblemConfig) -> Result<(), ConfigError> {
    if p.data_file.is_some() && p.data_files.is_some() {
        return Err(invalid(
            "problem.data_file",
            "give problem.data_file (split over the agents) or problem.data_files (one per agent), not both",
        ));
    }
    if p.data_files.is_some() && p.split.is_some() {
        return Err(invalid(
            "problem.split",
            "not used with problem.data_files: each agent's file is its share",
        ));
    }
    let files = p.data_file.is_some() || p.data_files.is_some();
    if files && p.samples_per_agent.is_some() {
        return Err(invalid(
            "problem.samples_per_agent",
            "only used by synthetic data, not with data files",
        ));
    }
    if p.test_file.is_some() && p.test_fraction.is_some() {
        return Err(invalid(
            "problem.test_fraction",
            "give problem.test_file or problem.test_fraction, not both",
        ));
    }
    if let Some(f) = p.test_fraction
        && !(f > 0.0 && f < 1.0)
    {
        return Err(invalid(
            "problem.test_fraction",
            format!("must be in (0, 1), got {f}"),
        ));
    }
    Ok(())
}

/// One pool of labelled samples.
struct Pool {
    features: Vec<f64>,
    /// Classes `0..C`.
    labels: Vec<f64>,
}

fn data_error(file: &str, line: usize, reason: String) -> ConfigError {
    ConfigError::Data(DataError::Line {
        file: file.to_string(),
        line,
        reason,
    })
}

/// The training files' labels as classes `0..C`: `base` subtracted, the
/// classes counted, or checked against `problem.classes`.
fn classes_of(
    files: &[(&str, &LibsvmData)],
    given: Option<u64>,
) -> Result<(f64, usize), ConfigError> {
    let zero = files.iter().any(|(_, d)| d.targets.contains(&0.0));
    let base = if zero { 0.0 } else { 1.0 };
    let (mut top, mut at) = (0.0, (files[0].0, 0));
    for (f, d) in files {
        for (t, &line) in d.targets.iter().zip(&d.lines) {
            if *t > top {
                (top, at) = (*t, (*f, line));
            }
        }
    }
    let counted = (top - base) as usize + 1;
    let c = match given {
        None => counted,
        Some(c) if (c as usize) < counted => {
            return Err(data_error(
                at.0,
                at.1,
                format!("class {top}, but problem.classes = {c}"),
            ));
        }
        Some(c) => c as usize,
    };
    if c < 2 {
        return Err(ConfigError::Data(DataError::Shape {
            file: files[0].0.to_string(),
            reason: "the training data hold one class; a classifier needs two at least".into(),
        }));
    }
    Ok((base, c))
}

/// `data`'s labels, less `base`, each checked to be one of `0..classes`.
fn mapped(
    data: &LibsvmData,
    file: &str,
    base: f64,
    classes: usize,
) -> Result<Vec<f64>, ConfigError> {
    data.targets
        .iter()
        .zip(&data.lines)
        .map(|(&t, &line)| {
            let c = t - base;
            if c < 0.0 || c >= classes as f64 {
                Err(data_error(
                    file,
                    line,
                    format!(
                        "class {t} is not one of the training data's classes {base}..{}",
                        base + classes as f64 - 1.0
                    ),
                ))
            } else {
                Ok(c)
            }
        })
        .collect()
}

/// Row-major `width`-wide rows widened to `to` features with zeros.
fn widen(features: Vec<f64>, width: usize, to: usize) -> Vec<f64> {
    if width == to {
        return features;
    }
    let mut out = Vec::with_capacity(features.len() / width.max(1) * to);
    for row in features.chunks_exact(width) {
        out.extend_from_slice(row);
        out.extend(std::iter::repeat_n(0.0, to - width));
    }
    out
}

/// The rows `picked` of `pool`.
fn gather(pool: &Pool, picked: &[usize], features: usize) -> (Vec<f64>, Vec<f64>) {
    let mut rows = Vec::with_capacity(picked.len() * features);
    for &j in picked {
        rows.extend_from_slice(&pool.features[j * features..(j + 1) * features]);
    }
    (rows, picked.iter().map(|&j| pool.labels[j]).collect())
}

/// The parsed training data: one pool to split, or one per agent; the
/// features; the classes; the labels' base in the files.
struct Training {
    pools: Vec<Pool>,
    features: usize,
    classes: usize,
    base: f64,
}

fn parse(path: &str, bound: Option<(usize, &str)>) -> Result<LibsvmData, ConfigError> {
    Ok(parse_libsvm_within(
        &read(path)?,
        path,
        bound,
        Loss::Softmax,
    )?)
}

fn training(p: &ProblemConfig, agents: usize, seed: u64) -> Result<Training, ConfigError> {
    let dim = p.dim.map(|d| (d as usize, "problem.dim"));
    let files: Vec<&String> = match (&p.data_file, &p.data_files) {
        (Some(f), _) => vec![f],
        (None, Some(files)) => {
            if files.len() != agents {
                return Err(invalid(
                    "problem.data_files",
                    format!(
                        "{} files for {agents} agents; give one file per agent",
                        files.len()
                    ),
                ));
            }
            files.iter().collect()
        }
        (None, None) => {
            let c = p.classes.unwrap_or(DEFAULT_CLASSES);
            if !(2..=crate::problem::MAX_CLASS as u64).contains(&c) {
                return Err(invalid(
                    "problem.classes",
                    format!("must be in 2..={}, got {c}", crate::problem::MAX_CLASS),
                ));
            }
            let f = p.dim.unwrap_or(DEFAULT_DIM);
            let m = p.samples_per_agent.unwrap_or(DEFAULT_SAMPLES);
            if m == 0 {
                return Err(invalid("problem.samples_per_agent", "must be at least 1"));
            }
            if m.saturating_mul(f).saturating_mul(agents as u64) > 1 << 31 {
                return Err(invalid(
                    "problem.samples_per_agent",
                    format!("{m} samples x {f} features x {agents} agents is too large"),
                ));
            }
            let (features, labels) =
                synthetic_classes(c as usize, f as usize, m as usize * agents, seed);
            return Ok(Training {
                pools: vec![Pool { features, labels }],
                features: f as usize,
                classes: c as usize,
                base: 0.0,
            });
        }
    };
    let parsed: Vec<LibsvmData> = files
        .iter()
        .map(|f| parse(f, dim))
        .collect::<Result<_, _>>()?;
    let features = dim.map_or_else(
        || parsed.iter().map(|d| d.max_index).max().unwrap_or(0),
        |d| d.0,
    );
    let named: Vec<(&str, &LibsvmData)> = files.iter().map(|f| f.as_str()).zip(&parsed).collect();
    let (base, classes) = classes_of(&named, p.classes)?;
    let mut pools = Vec::with_capacity(parsed.len());
    for (f, d) in &named {
        let labels = mapped(d, f, base, classes)?;
        let width = if dim.is_some() { features } else { d.max_index };
        pools.push(Pool {
            features: widen(d.features.clone(), width, features),
            labels,
        });
    }
    Ok(Training {
        pools,
        features,
        classes,
        base,
    })
}

/// Every agent's samples and the test set, as pools.
fn shares(
    p: &ProblemConfig,
    t: &Training,
    agents: usize,
    seed: u64,
) -> Result<(Vec<Pool>, Option<Pool>), ConfigError> {
    let f = t.features;
    // (pool, indices) per agent
    let picks: Vec<(usize, Vec<usize>)> = if t.pools.len() == 1 && agents > 1 {
        split(&t.pools[0].labels, t.classes, agents, split_rule(p)?, seed)
            .map_err(|m| invalid("problem.split", m))?
            .into_iter()
            .map(|s| (0, s))
            .collect()
    } else {
        t.pools
            .iter()
            .enumerate()
            .map(|(i, q)| (i, (0..q.labels.len()).collect()))
            .collect()
    };
    let mut train = Vec::with_capacity(agents);
    let mut test = Pool {
        features: Vec::new(),
        labels: Vec::new(),
    };
    for (agent, (pool, picked)) in picks.into_iter().enumerate() {
        let (mine, held) = match p.test_fraction {
            Some(fr) => hold_out(&picked, fr, seed, agent),
            None => (picked, Vec::new()),
        };
        let (rows, labels) = gather(&t.pools[pool], &mine, f);
        train.push(Pool {
            features: rows,
            labels,
        });
        let (rows, labels) = gather(&t.pools[pool], &held, f);
        test.features.extend(rows);
        test.labels.extend(labels);
    }
    if let Some(path) = &p.test_file {
        let d = parse(path, Some((f, "the training data's dimension")))?;
        let labels = mapped(&d, path, t.base, t.classes)?;
        let width = d.features.len() / d.targets.len().max(1);
        test = Pool {
            features: widen(d.features, width, f),
            labels,
        };
    }
    let test = (!test.labels.is_empty()).then_some(test);
    if p.test_fraction.is_some() && test.is_none() {
        return Err(invalid(
            "problem.test_fraction",
            "holds out no sample: every agent has one sample only",
        ));
    }
    Ok((train, test))
}

/// Resolves a classifier's keys and reads its files (for `agent`'s
/// process: its own samples, given, labels `0..C`).
pub(super) fn resolve(
    p: &ProblemConfig,
    loss: Loss,
    (lambda, alpha): (f64, f64),
    agents: usize,
    seed: u64,
    agent: Option<(usize, AgentInputs<'_>)>,
) -> Result<Classifier, ConfigError> {
    check_keys(p)?;
    let hidden = hidden(p, loss)?;
    let build = |features: usize, classes: usize| -> Result<Layers, ConfigError> {
        match Layers::checked_params(features, &hidden, classes) {
            Some(n) if n <= MAX_PARAMS => Ok(Layers::new(features, &hidden, classes)),
            _ => Err(invalid(
                "problem.hidden",
                format!(
                    "{features} features, hidden {hidden:?} and {classes} classes are more than {MAX_PARAMS} parameters"
                ),
            )),
        }
    };
    if let Some((agent, inputs)) = agent {
        let (Some(f), Some(c)) = (p.dim, p.classes) else {
            return Err(invalid(
                "problem.dim",
                "an agent's plan must give the features and classes",
            ));
        };
        let text = inputs.data.ok_or_else(|| {
            invalid(
                "problem.data_file",
                format!("agent {agent}: its data did not come with its plan"),
            )
        })?;
        let name = format!("agent {agent}'s data");
        let d = parse_libsvm_within(
            text,
            &name,
            Some((f as usize, "problem.dim")),
            Loss::Softmax,
        )?;
        let labels = mapped(&d, &name, 0.0, c as usize)?;
        let layers = build(f as usize, c as usize)?;
        let m = labels.len();
        let local = LocalProblem::classifier(layers.clone(), lambda, alpha, d.features, labels);
        return Ok(Classifier {
            layers,
            data: DataSource::Own {
                agent,
                local: Arc::new(local),
            },
            test: None,
            min_samples: m,
        });
    }
    let t = training(p, agents, seed)?;
    let layers = build(t.features, t.classes)?;
    let (train, test) = shares(p, &t, agents, seed)?;
    let min_samples = train.iter().map(|q| q.labels.len()).min().unwrap_or(0);
    let locals = train
        .into_iter()
        .map(|q| {
            Arc::new(LocalProblem::classifier(
                layers.clone(),
                lambda,
                alpha,
                q.features,
                q.labels,
            ))
        })
        .collect();
    let test = test.map(|q| {
        Arc::new(LocalProblem::classifier(
            layers.clone(),
            0.0,
            1.0,
            q.features,
            q.labels,
        ))
    });
    Ok(Classifier {
        layers,
        data: DataSource::Files(locals),
        test,
        min_samples,
    })
}

#[cfg(test)]
mod tests {
    use crate::config::{Config, ConfigError, DataSource, Plan};
    use crate::problem::Loss;

    /// A folder of its own for the files of test `name`.
    fn folder(name: &str) -> std::path::PathBuf {
        let dir =
            std::env::temp_dir().join(format!("cpsgd-learning-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn config(problem: &str) -> Config {
        Config::parse(&format!(
            "rounds = 5\nseed = 1\n[graph]\nkind = \"ring\"\nagents = 3\n[problem]\n{problem}\n\
             [[experiment]]\nname = \"d\"\nalgorithm = \"dsgd\"\neta = 0.1\n"
        ))
        .unwrap()
    }

    /// 30 samples of 3 classes `1..=3` in 4 features.
    fn train_text() -> String {
        (0..30)
            .map(|j| format!("{} 1:{} 3:{}.5\n", j % 3 + 1, j, j % 5))
            .collect()
    }

    fn error(problem: &str) -> String {
        Plan::resolve(config(problem)).unwrap_err().to_string()
    }

    #[test]
    fn one_file_is_split_and_its_classes_counted_from_one() {
        let dir = folder("split");
        let (train, test) = (dir.join("t.svm"), dir.join("s.svm"));
        std::fs::write(&train, train_text()).unwrap();
        std::fs::write(&test, "3 1:1\n1 2:2\n").unwrap();
        for split in ["\"iid\"", "\"by-label\"", "{ dirichlet = 0.3 }"] {
            let plan = Plan::resolve(config(&format!(
                "kind = \"mlp\"\nhidden = [5]\ndata_file = {train:?}\ntest_file = {test:?}\nsplit = {split}"
            )))
            .unwrap();
            let layers = plan.problem.layers.clone().unwrap();
            assert_eq!((layers.features(), layers.classes()), (3, 3), "{split}");
            assert_eq!(plan.problem.dim, 4 * 5 + 6 * 3);
            assert_eq!(plan.total_samples(), 30, "{split}");
            let test = plan.problem.test.as_ref().unwrap();
            assert_eq!(test.targets, [2.0, 0.0], "labels 1..C become 0..C-1");
            // an agent's plan from its share holds the same objective
            for agent in 0..3 {
                let share = plan.agent_share(agent);
                let own = Plan::resolve_agent(share.config.clone(), agent, share.inputs()).unwrap();
                assert_eq!(
                    own.local_problem(agent),
                    plan.local_problem(agent),
                    "{split}"
                );
                assert_eq!(own.initial_point(agent), plan.initial_point(agent));
                assert!(matches!(own.problem.data, DataSource::Own { .. }));
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn held_out_samples_and_synthetic_clusters() {
        let plan = Plan::resolve(config(
            "kind = \"softmax\"\nclasses = 3\ndim = 4\nsamples_per_agent = 20\ntest_fraction = 0.25",
        ))
        .unwrap();
        assert_eq!(plan.problem.loss, Loss::Softmax);
        assert_eq!(plan.problem.test.as_ref().unwrap().samples(), 15);
        assert_eq!(plan.total_samples(), 45);
        assert_eq!(
            plan.initial_point(1),
            vec![0.0; 15],
            "softmax starts at zero"
        );
        // no unique minimiser without a regularizer: no x* to give
        let e = error("kind = \"softmax\"\nclasses = 3\nx_star_file = \"x.csv\"");
        assert!(e.contains("no unique minimiser"), "{e}");
        let e = error("kind = \"logistic-nonconvex\"\nsplit = \"iid\"");
        assert!(e.starts_with("problem.split"), "{e}");
    }

    #[test]
    fn bad_files_name_the_file_and_line() {
        let dir = folder("bad");
        let train = dir.join("t.svm");
        std::fs::write(&train, train_text()).unwrap();
        let case = |name: &str, text: &str| {
            let f = dir.join(name);
            std::fs::write(&f, text).unwrap();
            let e = Plan::resolve(config(&format!(
                "kind = \"softmax\"\ndata_file = {train:?}\ntest_file = {f:?}"
            )))
            .unwrap_err();
            assert!(matches!(e, ConfigError::Data(_)), "{e:?}");
            e.to_string()
        };
        let f = dir.join("a.svm").to_string_lossy().into_owned();
        assert_eq!(
            case("a.svm", "1 1:1\n\n2.5 1:1\n"),
            format!(
                "{f}:3: label \"2.5\" is not a class: classes are the integers 0..C-1 or 1..C, C at most 10000"
            )
        );
        let f = dir.join("b.svm").to_string_lossy().into_owned();
        assert_eq!(
            case("b.svm", "1 1:1\n4 2:1\n"),
            format!("{f}:2: class 4 is not one of the training data's classes 1..3")
        );
        let f = dir.join("c.svm").to_string_lossy().into_owned();
        assert_eq!(
            case("c.svm", "# x\n1 4:1\n"),
            format!("{f}:2: feature index 4 exceeds the training data's dimension = 3")
        );
        let e = error(&format!(
            "kind = \"softmax\"\ndata_file = {train:?}\n[report]\ntarget = {{ test_accuracy = 0.9 }}"
        ));
        assert!(e.contains("needs test samples"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
