use super::*;

#[test]
fn claims_name_their_rows_and_bad_ones_name_the_key() {
    let paper = Plan::resolve(Config::paper()).unwrap();
    let claims = &paper.config.claims;
    assert_eq!(claims.len(), 5);
    let subjects: Vec<_> = claims.iter().map(|c| c.subject.as_str()).collect();
    assert_eq!(
        subjects,
        [
            "CP-SGD-F-C1",
            "CP-SGD-T-C1",
            "CP-SGD-T-C1",
            "CP-SGD-T-C1-tuned",
            "CP-SGD-T-C1-tuned"
        ]
    );
    assert_eq!(claims.iter().filter(|c| !c.as_printed).count(), 2);
    // fewer experiments: the claims about those left, excepts cut to them
    let mut cut = Config::paper();
    cut.retain_experiments(|e| e.name != "CP-SGD-T-C1-tuned" && e.name != "CP-SGD-F-C1");
    let kinds: Vec<_> = cut
        .claims
        .iter()
        .map(|c| (c.kind, c.subject.as_str()))
        .collect();
    assert_eq!(
        kinds,
        [
            (ClaimKind::FasterThan, "CP-SGD-T-C1"),
            (ClaimKind::FewestBits, "CP-SGD-T-C1")
        ]
    );
    assert!(cut.claims[1].except.is_empty());
    Plan::resolve(cut).unwrap();
    // no [[claim]]: no claims, whatever the rows are named
    assert!(
        Plan::resolve(Config::parse(BASE).unwrap())
            .unwrap()
            .config
            .claims
            .is_empty()
    );
    let with = |claim: &str| {
        format!(
            "{BASE}\n[[experiment]]\nname = \"b\"\nalgorithm = \"dsgd\"\neta = 0.2\n\n[[claim]]\n{claim}"
        )
    };
    let cases = [
        (
            "kind = \"faster-than\"\nsubject = \"c\"\nbaseline = \"a\"",
            "claim[0].subject: no experiment is named \"c\"",
        ),
        (
            "kind = \"faster-than\"\nsubject = \"b\"",
            "claim[0].baseline: required",
        ),
        (
            "kind = \"as-fast-as\"\nsubject = \"b\"\nbaseline = \"z\"",
            "claim[0].baseline: no experiment",
        ),
        (
            "kind = \"as-fast-as\"\nsubject = \"b\"\nbaseline = \"b\"",
            "claim[0].baseline: is the subject",
        ),
        (
            "kind = \"fewest-bits\"\nsubject = \"b\"\nbaseline = \"a\"",
            "claim[0].baseline: fewest-bits",
        ),
        (
            "kind = \"fewest-bits\"\nsubject = \"b\"\nexcept = [\"q\"]",
            "claim[0].except[0]: no experiment",
        ),
        (
            "kind = \"faster-than\"\nsubject = \"b\"\nbaseline = \"a\"\nexcept = [\"a\"]",
            "claim[0].except: only fewest-bits",
        ),
        ("kind = \"slower\"\nsubject = \"b\"", "kind"),
    ];
    for (claim, want) in cases {
        let e = err_of(&with(claim));
        assert!(e.contains(want), "{claim}: {e}");
    }
    let ok = Plan::resolve(
        Config::parse(&with(
            "kind = \"faster-than\"\nsubject = \"b\"\nbaseline = \"a\"",
        ))
        .unwrap(),
    )
    .unwrap();
    assert_eq!(ok.config.claims[0].words(), "b converges faster than a");
    // a claim survives the TOML round trip of the resolved config
    let text = toml::to_string(&ok.config).unwrap();
    assert_eq!(Config::parse(&text).unwrap().claims, ok.config.claims);
}
