//! How far another host's clock is from the orchestrator's: from
//! request/response exchanges, the one with the smallest round trip.
//!
//! In an exchange the orchestrator reads its clock (`sent_ns`), the agent
//! reads its own when the request arrives (`remote_ns`), and the
//! orchestrator reads its clock again when the answer arrives
//! (`received_ns`). Whatever the delays each way, the agent read its clock
//! between `sent_ns` and `received_ns` of the orchestrator's, so its
//! offset lies in `[remote − received, remote − sent]`: the midpoint is
//! the estimate and half the round trip bounds its error. The exchange
//! with the smallest round trip gives the tightest bound.

/// One request/response exchange, in nanoseconds of each side's clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Exchange {
    /// The orchestrator's clock when it sent the request.
    pub sent_ns: u64,
    /// The agent's clock when it answered.
    pub remote_ns: u64,
    /// The orchestrator's clock when the answer arrived.
    pub received_ns: u64,
}

/// An agent's clock minus the orchestrator's, and how far off that can be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockOffset {
    /// The agent's clock minus the orchestrator's, ns.
    pub offset_ns: i64,
    /// Half the round trip of the exchange it came from: the true offset
    /// is within this of `offset_ns`, ns.
    pub uncertainty_ns: u64,
}

/// The offset from the exchange with the smallest round trip (the first
/// of equals); `None` without a well-formed exchange (one whose answer
/// came before its request is not).
pub fn estimate(exchanges: &[Exchange]) -> Option<ClockOffset> {
    let best = exchanges
        .iter()
        .filter(|e| e.received_ns >= e.sent_ns)
        .min_by_key(|e| e.received_ns - e.sent_ns)?;
    let rtt = best.received_ns - best.sent_ns;
    // the midpoint, exactly: sent + rtt / 2, in i128 so no clock value
    // can overflow
    let mid = best.sent_ns as i128 + (rtt / 2) as i128;
    let offset = (best.remote_ns as i128 - mid).clamp(i64::MIN as i128, i64::MAX as i128);
    Some(ClockOffset {
        offset_ns: offset as i64,
        // rounded up: the bound must hold
        uncertainty_ns: rtt.div_ceil(2),
    })
}

/// Moves a time of the clock `clock_delta_ns` ahead of this one (its
/// value minus ours) onto this clock; `None` when it would fall outside
/// the clock's range.
pub fn to_local(t_ns: u64, clock_delta_ns: i64) -> Option<u64> {
    t_ns.checked_add_signed(clock_delta_ns.checked_neg()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A simulated agent clock `offset` ahead of the orchestrator's, and
    /// exchanges with the given one-way delays (there, back).
    fn exchanges(offset: i64, start: u64, delays: &[(u64, u64)]) -> Vec<Exchange> {
        let mut t = start;
        delays
            .iter()
            .map(|&(there, back)| {
                let sent = t;
                let remote = (sent + there) as i64 + offset;
                let received = sent + there + back;
                t = received + 1_000;
                Exchange {
                    sent_ns: sent,
                    remote_ns: remote as u64,
                    received_ns: received,
                }
            })
            .collect()
    }

    #[test]
    fn the_smallest_round_trip_bounds_a_known_offset_under_asymmetric_delays() {
        let delays = [
            (900_000, 50_000),
            (30_000, 400_000),
            (20_000, 70_000), // smallest round trip: 90 µs
            (5_000_000, 10_000),
            (60_000, 60_000),
        ];
        for offset in [-3_600_000_000_123i64, -1, 0, 7, 86_400_000_000_777] {
            let start = 10_000_000_000_000u64;
            let got = estimate(&exchanges(offset, start, &delays)).unwrap();
            assert_eq!(got.uncertainty_ns, 45_000);
            assert!(
                (got.offset_ns - offset).unsigned_abs() <= got.uncertainty_ns,
                "offset {offset}: estimated {got:?}"
            );
            // asymmetry shows as error: 20 µs there, 70 back puts the
            // midpoint 25 µs after the agent read its clock
            assert_eq!(got.offset_ns, offset - 25_000);
        }
        // symmetric delays give the offset exactly
        let got = estimate(&exchanges(-42, 1_000_000, &[(500, 500), (300, 300)])).unwrap();
        assert_eq!(
            got,
            ClockOffset {
                offset_ns: -42,
                uncertainty_ns: 300
            }
        );
    }

    #[test]
    fn no_well_formed_exchange_gives_no_estimate() {
        assert_eq!(estimate(&[]), None);
        let backwards = Exchange {
            sent_ns: 10,
            remote_ns: 5,
            received_ns: 9,
        };
        assert_eq!(estimate(&[backwards]), None);
        // an odd round trip rounds the bound up
        let odd = Exchange {
            sent_ns: 10,
            remote_ns: 100,
            received_ns: 13,
        };
        assert_eq!(estimate(&[backwards, odd]).unwrap().uncertainty_ns, 2);
    }

    #[test]
    fn times_move_between_clocks() {
        assert_eq!(to_local(1_000, 300), Some(700));
        assert_eq!(to_local(1_000, -300), Some(1_300));
        assert_eq!(to_local(100, 300), None);
        assert_eq!(to_local(5, i64::MIN), None);
    }
}
