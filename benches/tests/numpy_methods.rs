//! LEAD, BEER, C-GT, SPARQ-SGD and Choco-SGD against the numpy reference
//! (`numpy/cpsgd_reference.py`, written from each paper's equations in
//! matrix form): with exact gradients and Top-2 both compute the same
//! trajectory, so the residual `r_t` of every round agrees to 1e-9
//! (relative) while `r_t > 1e-12`.
//!
//! The residuals are the in-process engine's (its round driver skips the
//! rounds without messages and sends both sections of BEER's and C-GT's).

mod support;

use support::{each_experiment, paper, worst};

const ROUNDS: u64 = 400;

fn config(wire: &str) -> String {
    let top2 = "compressor = { kind = \"top-k\", k = 2 }";
    let experiments = format!(
        r#"
[[experiment]]
name = "LEAD"
algorithm = "lead"
{top2}
eta = 0.05
gamma = 1.0
alpha = 0.05

[[experiment]]
name = "BEER"
algorithm = "beer"
{top2}
eta = 0.05
gamma = 0.3

[[experiment]]
name = "C-GT"
algorithm = "c-gt"
{top2}
eta = 0.05
gamma_x = 0.8
gamma_y = 0.8
alpha_x = 0.2
alpha_y = 0.2

[[experiment]]
name = "C-GT-schedules"
algorithm = "c-gt"
compressor = {{ kind = "top-k", k = 3 }}
eta = {{ scale = 0.05, power = -0.1 }}
gamma_x = 0.8
gamma_y = {{ scale = 0.8, power = -0.05 }}
alpha_x = 0.2
alpha_y = 0.3

[[experiment]]
name = "SPARQ-H2"
algorithm = "sparq-sgd"
{top2}
eta = 0.05
gamma = 0.5
sync_every = 2

[[experiment]]
name = "SPARQ-H1"
algorithm = "sparq-sgd"
{top2}
eta = 0.05
gamma = 0.5
sync_every = 1

[[experiment]]
name = "Choco"
algorithm = "choco-sgd"
{top2}
eta = 0.05
gamma = 0.5
"#
    );
    paper(ROUNDS, wire, &experiments)
}

/// Below this `r_t` the comparison stops: the digits left are rounding.
const FLOOR: f64 = 1e-12;
/// Largest relative difference of `r_t` allowed.
const TOLERANCE: f64 = 1e-9;

/// Checks every experiment of the config but those named in `skip`: the
/// residuals agree while numpy's is above [`FLOOR`].
fn check(wire: &str, skip: &[&str]) {
    let tag = format!("methods-{wire}");
    each_experiment(&config(wire), &tag, skip, |_, name, pairs| {
        let above = pairs.iter().take_while(|(_, p)| p.residual > FLOOR);
        let (rel, round) = worst(above, |r, p| (r.residual, p.residual));
        let last = pairs[pairs.len() - 1].0.residual;
        eprintln!(
            "{wire} {name}: residual max relative difference {rel:.2e} (round {round}), r_{ROUNDS} = {last:.3e}"
        );
        assert!(
            rel <= TOLERANCE,
            "{wire} {name}: r_t differs from numpy by {rel:.2e} (relative) in round {round}"
        );
    });
}

/// Choco-SGD (SPARQ-SGD with `H = 1`) with Top-2 and f64 on the wire
/// stalls at its bias, where Top-2's choice of coordinates flips on a
/// last-bit difference of the gradients (the loss kernels and numpy's sum
/// in different orders): measured, `r_t` agrees to 1e-12 until round 393
/// and by 7e-7 from round 394. It is checked on the f32 wire, whose
/// rounding absorbs that difference, and `H = 1` equals Choco-SGD to the
/// bit in `shared`'s own tests.
#[test]
fn each_method_matches_numpy_with_f64_wire() {
    check("f64", &["SPARQ-H1", "Choco"]);
}

#[test]
fn each_method_matches_numpy_with_f32_wire() {
    check("f32", &[]);
}
