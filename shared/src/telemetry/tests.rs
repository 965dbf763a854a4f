use super::*;
use proptest::prelude::*;

fn shape() -> RunShape {
    // a path 0 - 1 - 2
    RunShape {
        dim: 3,
        experiments: 2,
        neighbors: vec![vec![1], vec![0, 2], vec![1]],
    }
}

fn stats_of(agent: usize) -> AgentStats {
    let nb = &shape().neighbors[agent];
    let mut s = AgentStats::new(nb);
    for v in [900u64, 40_000, 7_000_000] {
        s.round_time.record(v).unwrap();
        s.phases[4].record(v / 3).unwrap();
        for m in &mut s.message {
            m.record(v / 2).unwrap();
        }
    }
    s.rounds = 3;
    s
}

/// What agent `agent` sends for one experiment.
fn messages(agent: usize) -> Vec<(Head, Vec<u8>)> {
    let head = |kind| Head {
        kind,
        agent: agent as u32,
        experiment: 1,
        ..Head::default()
    };
    let mut out = vec![(head(kind::READY), Vec::new())];
    let mut x = vec![0u8; 24];
    write_iterate(&[1.0, -2.0, 0.5], &mut x);
    out.push((
        Head {
            round: 3,
            bits: 96,
            wire_bytes: 160,
            ..head(kind::ITERATE)
        },
        x,
    ));
    let mut scratch = Vec::new();
    done_messages(
        head(kind::DONE),
        &stats_of(agent),
        &mut scratch,
        |h: Head, p: &[u8]| {
            out.push((h, p.to_vec()));
            Ok::<(), ()>(())
        },
    )
    .unwrap();
    let mut missing = vec![0u8; 4];
    write_missing(&[shape().neighbors[agent][0]], &mut missing);
    out.push((
        Head {
            round: 7,
            ..head(kind::TIMEOUT)
        },
        missing,
    ));
    out.push((head(kind::FINISHED), Vec::new()));
    out
}

#[test]
fn what_an_agent_sends_decodes_to_what_it_meant() {
    let mut dec = Decoder::new(shape());
    for agent in 0..3 {
        let mut events = Vec::new();
        for (h, p) in messages(agent) {
            if let Some(e) = dec.decode(h, &p).unwrap() {
                events.push(
                    format!("{e:?}")
                        .split([' ', '(', '{'])
                        .next()
                        .unwrap()
                        .to_string(),
                );
                match e {
                    Event::Done { status, stats } => {
                        assert_eq!(status, Status::Ok);
                        assert_eq!(*stats, stats_of(agent));
                    }
                    Event::Timeout { round, missing } => {
                        assert_eq!((round, missing), (7, vec![shape().neighbors[agent][0]]));
                    }
                    Event::Iterate { head: counts, x } => {
                        let mut v = [0.0; 3];
                        read_iterate(x, &mut v);
                        assert_eq!((counts.round, v), (3, [1.0, -2.0, 0.5]));
                    }
                    _ => {}
                }
            }
        }
        assert_eq!(events, ["Ready", "Iterate", "Done", "Timeout", "Finished"]);
    }
}

#[test]
fn telemetry_that_breaks_the_run_s_shape_is_an_error() {
    let mut dec = Decoder::new(shape());
    let h = |kind, agent, experiment| Head {
        kind,
        agent,
        experiment,
        ..Head::default()
    };
    let err =
        |dec: &mut Decoder, head: Head, p: &[u8]| dec.decode(head, p).unwrap_err().to_string();
    assert!(err(&mut dec, h(kind::READY, 3, 0), &[]).contains("agent 3"));
    assert!(err(&mut dec, h(kind::ITERATE, 0, 2), &[0; 24]).contains("experiment 2"));
    assert!(err(&mut dec, h(kind::ITERATE, 0, 0), &[0; 23]).contains("23 bytes"));
    assert!(err(&mut dec, h(99, 0, 0), &[]).contains("unknown kind"));
    // a timeout for an agent that is not a neighbour
    assert!(err(&mut dec, h(kind::TIMEOUT, 0, 0), &2u32.to_le_bytes()).contains("not a neighbour"));
    // a record longer than any agent of this degree can send
    let huge = Head {
        bits: max_record_len(1) as u64 + 1,
        ..h(kind::STATS_PART, 0, 0)
    };
    assert!(err(&mut dec, huge, &[0; 8]).contains("at most"));
    // parts must follow each other, within the announced total
    let part = |round, bits| Head {
        round,
        bits,
        ..h(kind::STATS_PART, 1, 0)
    };
    assert_eq!(dec.decode(part(0, 16), &[0; 8]), Ok(None));
    assert!(err(&mut dec, part(4, 16), &[0; 8]).contains("offset 4"));
    assert!(err(&mut dec, part(8, 16), &[0; 9]).contains("of 16"));
    // DONE without a valid record
    assert!(err(&mut dec, h(kind::DONE, 2, 0), &[]).contains("statistics record"));
    let text = vec![b'x'; 3 * MAX_TEXT];
    match dec.decode(h(kind::FAILED, 0, 0), &text).unwrap() {
        Some(Event::Failed(t)) => assert_eq!(t.len(), MAX_TEXT),
        other => panic!("{other:?}"),
    }
}

/// Whatever comes in, accepted records merge into the standard histogram
/// and nothing held grows beyond its bound.
fn check(dec: &mut Decoder, head: Head, payload: &[u8]) {
    if let Ok(Some(Event::Done { stats, .. })) = dec.decode(head, payload) {
        let mut m = histogram();
        for h in [&stats.round_time, &stats.exchange]
            .into_iter()
            .chain(&stats.phases)
            .chain(&stats.message)
        {
            m.add(h).expect("an accepted record merges");
        }
    }
    for (a, p) in dec.parts.iter().enumerate() {
        assert!(p.len() <= max_record_len(dec.shape.neighbors[a].len()));
    }
}

fn arb_head() -> impl Strategy<Value = Head> {
    (
        0u32..10,
        0u32..4,
        0u32..3,
        0u32..4,
        any::<u64>(),
        any::<u64>(),
    )
        .prop_map(|(kind, agent, experiment, status, round, bits)| Head {
            kind,
            agent,
            experiment,
            status,
            round: if kind == kind::STATS_PART {
                round % 70_000
            } else {
                round
            },
            bits: if kind == kind::STATS_PART {
                bits % 70_000
            } else {
                bits
            },
            wire_bytes: 0,
            time_ns: bits ^ round,
            skipped: round / 3,
            degree: u64::from(status),
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn arbitrary_telemetry_never_panics(msgs in proptest::collection::vec(
        (arb_head(), proptest::collection::vec(any::<u8>(), 0..64)), 1..40)) {
        let mut dec = Decoder::new(shape());
        for (h, p) in &msgs {
            check(&mut dec, *h, p);
        }
    }

    #[test]
    fn damaged_records_never_panic(agent in 0usize..3, edits in proptest::collection::vec(
        (any::<prop::sample::Index>(), any::<u8>()), 1..8), cut in any::<prop::sample::Index>(), truncate in any::<bool>()) {
        let mut dec = Decoder::new(shape());
        let mut msgs = messages(agent);
        // damage the record's parts, byte by byte, or cut its last part
        let parts: Vec<usize> = (0..msgs.len()).filter(|&i| msgs[i].0.kind == kind::STATS_PART).collect();
        for (at, byte) in &edits {
            let i = parts[at.index(parts.len())];
            let p = &mut msgs[i].1;
            let j = at.index(p.len());
            p[j] ^= byte | 1;
        }
        if truncate {
            let i = *parts.last().unwrap();
            let n = msgs[i].1.len();
            msgs[i].1.truncate(cut.index(n));
        }
        for (h, p) in &msgs {
            check(&mut dec, *h, p);
        }
    }
}
