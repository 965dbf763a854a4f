use super::*;

const MBPS_100: f64 = 1e8;

fn net(medium: Medium, latency_ns: u64, jitter_ns: u64) -> Network {
    Network {
        medium,
        default: Link {
            bandwidth_bps: MBPS_100,
            latency_ns,
            jitter_ns,
        },
        overrides: BTreeMap::new(),
        compute: Compute::Fixed(0),
        seed: 7,
    }
}

fn all(links: &mut SenderLinks, round: u64, send_ns: u64, bytes: u64) -> Vec<Delivery> {
    let mut out = vec![Delivery::default(); links.receivers().len()];
    links.send(round, send_ns, bytes, |_| true, |s, d| out[s] = d);
    out
}

// 1250 bytes are 10^4 bits: 100 µs at 100 Mbit/s
const B: u64 = 1250;
const US: u64 = 1000;

#[test]
fn back_to_back_messages_queue_on_one_link() {
    let mut l = net(Medium::PointToPoint, 500 * US, 0).sender(0, &[1], 0);
    let a = all(&mut l, 0, 0, B)[0];
    assert_eq!(
        (a.start_ns, a.done_ns, a.arrival_ns),
        (0, 100 * US, 600 * US)
    );
    // sent while the first is still on the link: starts when it is done
    let b = all(&mut l, 1, 10 * US, B)[0];
    assert_eq!(
        (b.start_ns, b.done_ns, b.arrival_ns),
        (100 * US, 200 * US, 700 * US)
    );
    // sent after the link went idle: starts at once
    let c = all(&mut l, 2, 1000 * US, B)[0];
    assert_eq!((c.start_ns, c.done_ns), (1000 * US, 1100 * US));
}

#[test]
fn point_to_point_links_of_one_sender_are_independent() {
    let mut l = net(Medium::PointToPoint, 0, 0).sender(0, &[1, 2, 3], 0);
    for d in all(&mut l, 0, 0, B) {
        assert_eq!((d.start_ns, d.done_ns), (0, 100 * US));
    }
}

#[test]
fn a_shared_uplink_sends_the_copies_one_after_another_in_neighbour_order() {
    let mut l = net(Medium::SharedUplink, 50 * US, 0).sender(0, &[1, 2, 3], 0);
    let d = all(&mut l, 0, 0, B);
    let done: Vec<u64> = d.iter().map(|d| d.done_ns / US).collect();
    assert_eq!(done, [100, 200, 300]);
    assert_eq!(d[2].arrival_ns, 350 * US);
    // the next message waits for the last copy of this one
    let next = all(&mut l, 1, 0, B);
    assert_eq!(next[0].start_ns, 300 * US);
    // an inactive receiver takes no uplink time
    let mut l = net(Medium::SharedUplink, 0, 0).sender(0, &[1, 2, 3], 0);
    let mut got = Vec::new();
    l.send(0, 0, B, |s| s != 1, |s, d| got.push((s, d.done_ns / US)));
    assert_eq!(got, [(0, 100), (2, 200)]);
}

#[test]
fn a_broadcast_is_one_transmission_at_the_slowest_links_rate() {
    let mut n = net(Medium::Broadcast, 0, 0);
    let mut l = n.sender(0, &[1, 2, 3], 0);
    for d in all(&mut l, 0, 0, B) {
        assert_eq!((d.start_ns, d.done_ns), (0, 100 * US));
    }
    n.overrides.insert(
        (0, 2),
        Link {
            bandwidth_bps: 1e7,
            latency_ns: 20 * US,
            jitter_ns: 0,
        },
    );
    let mut l = n.sender(0, &[1, 2, 3], 0);
    let d = all(&mut l, 0, 0, B);
    assert!(d.iter().all(|d| d.done_ns == 1000 * US));
    assert_eq!(d[1].arrival_ns, 1020 * US);
    assert_eq!(d[0].arrival_ns, 1000 * US);
}

#[test]
fn per_edge_overrides_apply_to_their_direction_only() {
    let mut n = net(Medium::PointToPoint, 500 * US, 0);
    let slow = Link {
        bandwidth_bps: 1e7,
        latency_ns: 20_000 * US,
        jitter_ns: 0,
    };
    n.overrides.insert((0, 3), slow);
    assert_eq!(n.link(0, 3), slow);
    assert_eq!(n.link(3, 0), n.default);
    let mut l = n.sender(0, &[1, 3], 0);
    let d = all(&mut l, 0, 0, B);
    assert_eq!(d[0].arrival_ns, 600 * US);
    assert_eq!(d[1].arrival_ns, 1000 * US + 20_000 * US);
}

#[test]
fn jitter_is_bounded_keyed_by_the_seed_and_the_same_for_every_replay() {
    let n = net(Medium::PointToPoint, 0, 100 * US);
    let run = |n: &Network| {
        let mut l = n.sender(2, &[0, 1, 3], 1);
        (0..50)
            .flat_map(|t| all(&mut l, t, t * 1_000 * US, B))
            .map(|d| d.arrival_ns - d.done_ns)
            .collect::<Vec<_>>()
    };
    let a = run(&n);
    assert!(a.iter().all(|&j| j < 100 * US));
    assert!(a.iter().any(|&j| j != a[0]), "jitter varies");
    assert_eq!(a, run(&n), "deterministic for a seed");
    let other = Network {
        seed: 8,
        ..n.clone()
    };
    assert_ne!(a, run(&other), "keyed by the seed");
    // another experiment draws other jitter
    let mut l = n.sender(2, &[0, 1, 3], 2);
    let e2: Vec<u64> = (0..50)
        .flat_map(|t| all(&mut l, t, t * 1_000 * US, B))
        .map(|d| d.arrival_ns - d.done_ns)
        .collect();
    assert_ne!(a, e2);
}

#[test]
fn a_receiver_replays_its_senders_links_exactly() {
    // a star around 0 plus the edge 1-2: every sender has several receivers
    let nbs: Vec<Vec<usize>> = vec![vec![1, 2, 3], vec![0, 2], vec![0, 1], vec![0]];
    for medium in [
        Medium::PointToPoint,
        Medium::SharedUplink,
        Medium::Broadcast,
    ] {
        let mut n = net(medium, 300 * US, 40 * US);
        n.overrides.insert(
            (0, 2),
            Link {
                bandwidth_bps: 2e7,
                latency_ns: 1_000 * US,
                jitter_ns: 5 * US,
            },
        );
        let mut senders: Vec<SenderLinks> = (0..4).map(|j| n.sender(j, &nbs[j], 3)).collect();
        let mut incoming: Vec<Incoming> = (0..4)
            .map(|i| Incoming::new(&n, i, &nbs[i], |j| &nbs[j], 3))
            .collect();
        for t in 0..20u64 {
            for j in 0..4 {
                // irregular send times and sizes
                let send = t * 150 * US + j as u64 * 7 * US;
                let bytes = B + (t * 37 + j as u64 * 11) % 900;
                let d = all(&mut senders[j], t, send, bytes);
                for (k, &i) in nbs[j].iter().enumerate() {
                    let slot = nbs[i].iter().position(|&x| x == j).unwrap();
                    let got = incoming[i].arrival(slot, t, send, bytes);
                    assert_eq!(got, d[k].arrival_ns, "{medium:?} {j}->{i} round {t}");
                }
            }
        }
    }
}
