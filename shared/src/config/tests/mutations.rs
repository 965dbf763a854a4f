//! Bad input never panics: random mutations of valid configs through
//! `Config::parse` and `Plan::resolve`.
use super::*;
use proptest::prelude::*;

/// Valid configs that name no input file (resolve reads named files).
fn bases() -> Vec<String> {
    vec![
        PAPER_CONFIG.to_string(),
        BASE.to_string(),
        r#"
rounds = 20
seed = 3
wire_float = "f64"
log_every = 2
[problem]
kind = "least-squares"
dim = 6
samples_per_agent = 40
oracle = "minibatch"
batch_size = 5
noise_variance = 0.1
[graph]
kind = "torus"
rows = 2
cols = 3
[report]
target_residual = 0.5
[runtime]
wait = "block"
spin_us = 10
round_timeout_ms = 1000
[[experiment]]
name = "choco"
algorithm = "choco-sgd"
compressor = { kind = "qsgd", levels = 4 }
gamma = 0.2
eta = { scale = 0.05, power = -0.5 }
[[experiment]]
name = "pd"
algorithm = "pd-sgd"
compressor = { kind = "rand-k", k = 3 }
gamma = 1.0
omega = 0.5
eta = 0.05
[[experiment]]
name = "sign"
algorithm = "cp-sgd"
compressor = { kind = "sign" }
gamma = 4.0
omega = 0.5
eta = 0.05
alpha_x = { scale = 0.2, power = 0.0 }
"#
        .to_string(),
        r#"
rounds = 5
seed = 9
[problem]
kind = "quadratic"
dim = 4
[graph]
kind = "erdos-renyi"
agents = 8
p = 0.6
seed = 2
[[experiment]]
name = "x"
algorithm = "cp-sgd"
compressor = { kind = "b-bit", bits = 3 }
gamma = 2.0
omega = 0.25
eta = 0.1
alpha_x = 0.5
"#
        .to_string(),
    ]
}

/// Values that are wrong in interesting ways somewhere.
const VALUES: &[&str] = &[
    "0",
    "1",
    "-1",
    "2",
    "17",
    "65536",
    "4097",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551615",
    "0.0",
    "-0.0",
    "1e400",
    "1e-400",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "\"\"",
    "\"x\"",
    "\"..\"",
    "\"a/b\"",
    "[]",
    "[1, 2]",
    "{}",
    "{ scale = nan }",
    "{ scale = 1.0, power = 1e9 }",
    "{ kind = \"top-k\" }",
    "{ kind = \"qsgd\", levels = 0 }",
    "true",
    "1979-05-27",
    "\"edges\"",
    "\"torus\"",
    "\"geometric\"",
    "\"minibatch\"",
    "\"f16\"",
    "\"spin\"",
];

#[derive(Debug, Clone)]
enum Mutation {
    /// Set the byte at (position mod length).
    Flip(usize, u8),
    /// Cut the text at (position mod length).
    Truncate(usize),
    /// Delete line (n mod lines).
    DeleteLine(usize),
    /// Replace the value of line (n mod lines), if it has one.
    Value(usize, usize),
    /// Duplicate line (n mod lines).
    DuplicateLine(usize),
    /// Swap two lines.
    Swap(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(p, b)| Mutation::Flip(p, b)),
        any::<usize>().prop_map(Mutation::Truncate),
        any::<usize>().prop_map(Mutation::DeleteLine),
        (any::<usize>(), 0..VALUES.len()).prop_map(|(n, v)| Mutation::Value(n, v)),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::Swap(a, b)),
    ]
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let n = lines.len().max(1);
    match *m {
        Mutation::Flip(p, b) => {
            let mut bytes = text.as_bytes().to_vec();
            if !bytes.is_empty() {
                let i = p % bytes.len();
                bytes[i] = b;
            }
            return String::from_utf8_lossy(&bytes).into_owned();
        }
        Mutation::Truncate(p) => {
            let mut i = p % (text.len() + 1);
            while !text.is_char_boundary(i) {
                i -= 1;
            }
            return text[..i].to_string();
        }
        Mutation::DeleteLine(i) => {
            if !lines.is_empty() {
                lines.remove(i % n);
            }
        }
        Mutation::Value(i, v) => {
            if let Some(line) = lines.get_mut(i % n)
                && let Some((k, _)) = line.split_once('=')
            {
                *line = format!("{k}= {}", VALUES[v]);
            }
        }
        Mutation::DuplicateLine(i) => {
            if !lines.is_empty() {
                let l = lines[i % n].clone();
                lines.insert(i % n, l);
            }
        }
        Mutation::Swap(a, b) => {
            if !lines.is_empty() {
                lines.swap(a % n, b % n);
            }
        }
    }
    lines.join("\n")
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn mutated_configs_never_panic(base in 0usize..4, ms in proptest::collection::vec(mutation(), 1..6)) {
        let mut text = bases()[base].clone();
        for m in &ms {
            text = apply(&text, m);
        }
        match Config::parse(&text).and_then(Plan::resolve) {
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(!msg.contains('\n'), "multi-line message {msg:?}");
                prop_assert!(!msg.is_empty());
            }
            Ok(plan) => {
                // what is accepted is usable and survives a round trip
                prop_assert!(plan.agents() >= 2 && plan.problem.dim >= 1);
                for e in &plan.experiments {
                    prop_assert!(e.compressor.build(plan.problem.dim, plan.config.wire_float).is_ok());
                }
                let again = Config::parse(&plan.config.to_toml());
                prop_assert_eq!(again.as_ref(), Ok(&plan.config));
            }
        }
    }
}
