//! The in-process engine against the numpy reference, side by side in one
//! run on one machine: the paper's CP-SGD-F-C1 experiment (noisy gradients,
//! Top-2, f32 wire, 2000 rounds), the engine computing every metric every
//! round, numpy (`numpy/cpsgd_reference.py`) only the residual. Engine and
//! numpy runs alternate in blocks, so both see the same machine load;
//! prints µs per round of each (min and median) and numpy / engine.
//!
//! `cargo bench -p benches --bench vs_numpy`; under `cargo test` it runs
//! a few rounds once, as a smoke test. Runs numpy on `$CPSGD_PYTHON`, else
//! on the venv the numpy reference test makes (`benches::python`).

use benches::python::numpy_python;
use benches::reference::reference_timing;
use shared::config::{Config, Plan};
use shared::engine::{Instance, run_experiment};
use std::hint::black_box;
use std::ops::ControlFlow;
use std::path::Path;
use std::time::Instant;

const EXPERIMENT: &str = "CP-SGD-F-C1";

fn engine_us_per_round(inst: &Instance, index: usize, rounds: u64) -> f64 {
    let start = Instant::now();
    let mut last = 0.0;
    run_experiment(inst, index, &mut |row| {
        last = row.min_residual;
        ControlFlow::Continue(())
    })
    .expect("the experiment runs");
    black_box(last);
    start.elapsed().as_secs_f64() * 1e6 / rounds as f64
}

fn min_median(v: &[f64]) -> (f64, f64) {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    (s[0], s[s.len() / 2])
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let (rounds, blocks, repeat) = if full { (2000, 3, 5) } else { (20, 1, 1) };
    let mut config = Config::paper();
    config.rounds = rounds;
    let inst = Instance::new(Plan::resolve(config).expect("paper config")).expect("optimum");
    let index = inst
        .plan
        .experiments
        .iter()
        .position(|e| e.name == EXPERIMENT)
        .expect("the paper config has CP-SGD-F-C1");
    let python = numpy_python(Path::new(env!("CARGO_TARGET_TMPDIR")))
        .unwrap_or_else(|e| panic!("numpy reference: {e}"));
    let dir = std::env::temp_dir().join(format!("cpsgd-vs-numpy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let (mut ours, mut theirs, mut version) = (Vec::new(), Vec::new(), String::new());
    engine_us_per_round(&inst, index, rounds); // warm-up
    for _ in 0..blocks {
        for _ in 0..repeat {
            ours.push(engine_us_per_round(&inst, index, rounds));
        }
        let (us, v) = reference_timing(&python, &inst, index, &dir, rounds, repeat)
            .unwrap_or_else(|e| panic!("numpy reference: {e}"));
        theirs.extend(us);
        version = v;
    }
    let _ = std::fs::remove_dir_all(&dir);
    let (e_min, e_med) = min_median(&ours);
    let (n_min, n_med) = min_median(&theirs);
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "vs_numpy/{EXPERIMENT}: {rounds} rounds x {} runs each, numpy {version}, load average {}",
        ours.len(),
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!("  engine (every metric, every round)  min {e_min:8.2} µs/round  median {e_med:8.2}");
    println!("  numpy  (residual only)              min {n_min:8.2} µs/round  median {n_med:8.2}");
    println!(
        "  numpy / engine                      min {:8.1}x          median {:8.1}x",
        n_min / e_min,
        n_med / e_med
    );
}
