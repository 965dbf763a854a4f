//! Nothing is allocated on the heap in the round loop after warm-up: two
//! agents run the real round loop over the real transports in this process,
//! under a counting allocator. Each allocation in the steady state is
//! attributed by its backtrace: cpsgd's own code must make none. iceoryx2
//! 0.10 itself allocates a small record per loaned sample (and in WaitSet
//! waits); those are counted and reported, not failed.

use node::protocol::{TransportError, cleanup, new_prefix};
use node::testing::{TelemetrySink, WaitStrategy, round_loop_over_iceoryx2, round_loop_over_uds};
use shared::config::{Config, Plan};
use shared::telemetry::{Head, kind};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
static ARMED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
static OURS: AtomicU64 = AtomicU64::new(0);
static LIBRARY: AtomicU64 = AtomicU64::new(0);
static FIRST_OURS: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
thread_local!(static INSIDE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) });

/// Attributes one steady-state allocation (re-entrancy guarded: the
/// backtrace itself allocates).
fn attribute() {
    if !ARMED.load(Ordering::Relaxed) || INSIDE.with(|c| c.replace(true)) {
        return;
    }
    let bt = std::backtrace::Backtrace::force_capture().to_string();
    if bt.contains("iceoryx2") {
        LIBRARY.fetch_add(1, Ordering::Relaxed);
    } else {
        OURS.fetch_add(1, Ordering::Relaxed);
        let mut first = FIRST_OURS.lock().unwrap_or_else(|e| e.into_inner());
        first.get_or_insert(bt);
    }
    INSIDE.with(|c| c.set(false));
}

// SAFETY: forwards to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        attribute();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        attribute();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Marks the steady state from the logged rounds.
struct Recorder {
    buf: Vec<u8>,
}

impl TelemetrySink for Recorder {
    fn send(
        &mut self,
        head: Head,
        len: usize,
        fill: &mut dyn FnMut(&mut [u8]),
    ) -> Result<(), TransportError> {
        if head.kind == kind::ITERATE {
            fill(&mut self.buf[..len]);
            // warm-up is over at round 200; the steady state ends with the last round
            if head.round == WARM {
                ARMED.store(true, Ordering::SeqCst);
            }
            if head.round == ROUNDS {
                ARMED.store(false, Ordering::SeqCst);
            }
        }
        Ok(())
    }
    fn connect(&mut self, _: Duration) -> Result<(), TransportError> {
        Ok(())
    }
}

const ROUNDS: u64 = 400;
const WARM: u64 = 200;

fn plan(compressor: &str, dim: usize) -> Plan {
    let text = format!(
        "rounds = {ROUNDS}\nseed = 5\n[problem]\nkind = \"logistic-nonconvex\"\ndim = {dim}\nsamples_per_agent = 20\nnoise_variance = 0.5\n[graph]\nkind = \"path\"\nagents = 2\n[runtime]\nwait = \"block\"\n[[experiment]]\nname = \"a\"\nalgorithm = \"cp-sgd\"\ncompressor = {compressor}\ngamma = 4.0\nomega = 0.5\neta = 0.05\nalpha_x = 0.2\n"
    );
    Plan::resolve(Config::parse(&text).unwrap()).unwrap()
}

fn recorder(dim: usize) -> Recorder {
    Recorder {
        buf: vec![0; dim * 8],
    }
}

/// Resets the attribution counters.
fn reset() {
    OURS.store(0, Ordering::SeqCst);
    LIBRARY.store(0, Ordering::SeqCst);
    *FIRST_OURS.lock().unwrap_or_else(|e| e.into_inner()) = None;
}

fn assert_none_of_ours(what: &str) {
    let ours = OURS.load(Ordering::SeqCst);
    let first = FIRST_OURS.lock().unwrap_or_else(|e| e.into_inner()).clone();
    assert_eq!(
        ours,
        0,
        "{what}: cpsgd allocated {ours} times in the round loop; first:\n{}",
        first.unwrap_or_default()
    );
    eprintln!(
        "{what}: rounds {WARM}..{ROUNDS}, 2 agents: 0 allocations by cpsgd, {} inside iceoryx2",
        LIBRARY.load(Ordering::SeqCst)
    );
}

#[test]
fn iceoryx2_round_loop_does_not_allocate() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // Top-k above its small-d path (d > 4096 samples a threshold), and
    // the spin-then-block wait as well as plain blocking
    let spin = WaitStrategy::SpinThenBlock(Duration::from_micros(200));
    for (compressor, dim, wait) in [
        ("{ kind = \"top-k\", k = 20 }", 200, WaitStrategy::Block),
        ("{ kind = \"b-bit\", bits = 2 }", 200, WaitStrategy::Block),
        ("{ kind = \"top-k\", k = 50 }", 5000, spin),
        ("{ kind = \"b-bit\", bits = 2 }", 5000, spin),
    ] {
        let prefix = new_prefix(std::process::id());
        let plan = plan(compressor, dim);
        reset();
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..2)
                .map(|id| {
                    let (plan, prefix) = (&plan, &prefix);
                    s.spawn(move || {
                        let mut rec = recorder(dim);
                        round_loop_over_iceoryx2(plan, id, prefix, wait, &mut rec).unwrap();
                    })
                })
                .collect();
            for h in handles {
                h.join().unwrap();
            }
        });
        cleanup::remove_run(&prefix);
        assert!(cleanup::files_of(&prefix).is_empty());
        assert_none_of_ours(&format!("iceoryx2, {compressor}, d = {dim}, {wait:?}"));
    }
}

#[test]
fn uds_round_loop_does_not_allocate() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    reset();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let prefix = new_prefix(std::process::id());
    let plan = plan("{ kind = \"top-k\", k = 20 }", 200);
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..2)
            .map(|id| {
                let (plan, prefix) = (&plan, &prefix);
                s.spawn(move || {
                    let mut rec = recorder(200);
                    round_loop_over_uds(plan, id, prefix, 4096, &mut rec).unwrap();
                })
            })
            .collect();
        for h in handles {
            h.join().unwrap();
        }
    });
    let _ = std::fs::remove_dir_all(node::testing::uds_socket_dir(&prefix));
    assert!(
        ALLOCATIONS.load(Ordering::SeqCst) > before,
        "the counter counts"
    );
    assert_none_of_ours("uds");
    assert_eq!(
        LIBRARY.load(Ordering::SeqCst),
        0,
        "no library in the UDS data path"
    );
}
