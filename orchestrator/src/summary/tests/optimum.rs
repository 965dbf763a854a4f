use super::*;
use crate::summary::optimum::MANY_MINIMA;

fn searched() -> OptimumSummary {
    OptimumSummary {
        source: "search".into(),
        file: None,
        tolerance: 1e-10,
        stationary: true,
        starts: 12,
        converged: 12,
        ended: Some("fixed-count".into()),
        patience: None,
        search_seconds: Some(0.1),
        stationary_points: 1,
        minima: 1,
        f_best: Some(0.5),
        f_worst: Some(0.5),
        lowest_unconverged_f: None,
        min_hessian_eigenvalue: 0.2,
        max_hessian_eigenvalue: 0.3,
        eigenvalue_residual: 1e-12,
        lanczos_steps: 10,
        hessian_positive_definite: true,
        kind: "local-minimum".into(),
        points: Vec::new(),
    }
}

fn words(o: &OptimumSummary) -> Vec<String> {
    o.remarks(0.5, 1e-12)
        .into_iter()
        .map(|r| match r {
            Remark::Note(t) => format!("note: {t}"),
            Remark::Warning(t) => format!("warning: {t}"),
        })
        .collect()
}

#[test]
fn remarks_say_what_a_reader_of_the_residuals_must_know() {
    assert!(words(&searched()).is_empty());
    let mut o = searched();
    (o.stationary_points, o.minima, o.f_worst) = (3, 2, Some(0.7));
    let w = words(&o);
    assert_eq!(w.len(), 1);
    assert!(w[0].starts_with("note: the objective has more than one minimum: 12 descents from 12 starts reached 2 distinct local minima, f from 0.500000 to 0.700000"), "{w:?}");
    // from three minima on, a warning that R_k depends on the chosen x*
    o.minima = MANY_MINIMA;
    let w = words(&o);
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(
        w[1].starts_with("warning: 3 distinct local minima: R_k depends on the chosen x*"),
        "{w:?}"
    );
    // a search the clock ended: x* depends on the machine
    let mut o = searched();
    o.ended = Some("time-budget".into());
    let w = words(&o);
    assert!(
        w[0].starts_with(
            "warning: the optimum search ran out of problem.optimum.time_budget_s after 12 starts"
        ),
        "{w:?}"
    );
    let mut o = searched();
    (o.kind, o.min_hessian_eigenvalue) = ("saddle-or-maximum".into(), -0.1);
    assert_eq!(
        words(&o),
        [
            "warning: x* is a saddle or maximum, not a minimum: the smallest Hessian eigenvalue there is -1.000e-1"
        ]
    );
    o.kind = "flat".into();
    assert!(words(&o)[0].starts_with("note: the Hessian at x* is singular"));
    let mut o = searched();
    o.lowest_unconverged_f = Some(0.4);
    assert!(words(&o)[0].starts_with("warning: a descent that did not reach the tolerance stopped at f = 0.400000, below f* = 0.500000"));
    o.lowest_unconverged_f = Some(0.6);
    assert!(words(&o).is_empty());
    let mut o = searched();
    (o.source, o.file, o.stationary) = ("file".into(), Some("x.csv".into()), false);
    (o.kind, o.min_hessian_eigenvalue) = ("saddle-or-maximum".into(), -0.1);
    let w = words(&o);
    assert!(
        w[0].starts_with("warning: x* from x.csv is not a stationary point: ‖∇f(x*)‖ = 1.000e-12"),
        "{w:?}"
    );
    assert_eq!(
        w[1],
        "warning: the Hessian at x* has a negative eigenvalue (-1.000e-1)"
    );
}
