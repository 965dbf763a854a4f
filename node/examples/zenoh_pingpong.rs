//! What bounds zenoh's round trip on this host: a ping-pong of two
//! processes over zenoh (cpsgd's session configuration, one publisher and
//! one subscriber each way) beside the same over a plain TCP socket
//! (length-prefixed, `TCP_NODELAY`, blocking reads).
//!
//! ```sh
//! cargo run --release --features zenoh --example zenoh_pingpong -- zenoh 64 5000
//! cargo run --release --features zenoh --example zenoh_pingpong -- tcp 64 5000
//! ```
//!
//! It prints the median and 90th percentile round trip in µs, and the CPU
//! time of the ping process per round (user + system). `CPSGD_ZENOH_SET`
//! and `CPSGD_ZENOH_PUB` apply to the zenoh sessions and publishers as in
//! an agent. Run it under `strace -f -c` for the system calls per round.

use node::testing::zenoh_session::{self, Options};
use std::io::{Read as _, Write as _};
use std::net::{IpAddr, Ipv4Addr, TcpListener, TcpStream};
use std::process::{Child, Command};
use std::time::{Duration, Instant};
use zenoh::Wait as _;
use zenoh::handlers::FifoChannel;
use zenoh::qos::CongestionControl;

const LOOPBACK: IpAddr = IpAddr::V4(Ipv4Addr::LOCALHOST);
const WARMUP: usize = 200;

fn main() -> anyhow::Result<()> {
    zenoh_session::one_runtime_thread();
    let a: Vec<String> = std::env::args().skip(1).collect();
    let get = |i: usize| a.get(i).map(String::as_str);
    match (get(0), get(1), get(2), get(3), get(4)) {
        (Some(mode), Some(size), Some(rounds), None, None) => {
            ping(mode, size.parse()?, rounds.parse()?)
        }
        (Some("pong"), Some(mode), Some(size), Some(rounds), Some(port)) => pong(
            mode,
            size.parse()?,
            rounds.parse::<usize>()? + WARMUP,
            port.parse()?,
        ),
        _ => anyhow::bail!("usage: zenoh_pingpong tcp|zenoh BYTES ROUNDS"),
    }
}

fn ping(mode: &str, size: usize, rounds: usize) -> anyhow::Result<()> {
    let port = zenoh_session::free_ports(LOOPBACK, 1)?[0];
    let child = spawn_pong(mode, size, rounds, port)?;
    let times = match mode {
        "tcp" => tcp_side(size, rounds + WARMUP, port, true)?,
        "zenoh" => zenoh_side(size, rounds + WARMUP, port, true)?,
        _ => anyhow::bail!("mode {mode:?}: tcp or zenoh"),
    };
    reap(child)?;
    report(mode, size, &times);
    Ok(())
}

fn spawn_pong(mode: &str, size: usize, rounds: usize, port: u16) -> anyhow::Result<Child> {
    Ok(Command::new(std::env::current_exe()?)
        .args(["pong", mode, &size.to_string(), &rounds.to_string()])
        .arg(port.to_string())
        .spawn()?)
}

fn reap(mut child: Child) -> anyhow::Result<()> {
    let status = child.wait()?;
    anyhow::ensure!(status.success(), "pong exited with {status}");
    Ok(())
}

fn pong(mode: &str, size: usize, rounds: usize, port: u16) -> anyhow::Result<()> {
    match mode {
        "tcp" => tcp_side(size, rounds, port, false).map(drop),
        _ => zenoh_side(size, rounds, port, false).map(drop),
    }
}

/// The round trips the ping side measured (warm-up rounds first), and
/// the ping's CPU time over the measured ones.
#[derive(Default)]
struct Rounds {
    trips: Vec<Duration>,
    cpu: Duration,
}

fn report(mode: &str, size: usize, r: &Rounds) {
    let mut t: Vec<Duration> = r.trips[WARMUP..].to_vec();
    t.sort();
    let at = |q: f64| t[((t.len() - 1) as f64 * q) as usize].as_secs_f64() * 1e6;
    println!(
        "{mode} {size} B: round trip p50 {:.1} µs, p90 {:.1} µs over {} rounds; ping CPU {:.1} µs per round",
        at(0.5),
        at(0.9),
        t.len(),
        r.cpu.as_secs_f64() * 1e6 / t.len() as f64,
    );
}

fn cpu_now() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: writes one timespec into a valid location.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

/// Times each round on the ping side; the CPU of the measured rounds.
fn measure(rounds: usize, mut trip: impl FnMut() -> anyhow::Result<()>) -> anyhow::Result<Rounds> {
    let mut trips = Vec::with_capacity(rounds);
    let mut cpu0 = cpu_now();
    for r in 0..rounds {
        if r == WARMUP {
            cpu0 = cpu_now();
        }
        let t = Instant::now();
        trip()?;
        trips.push(t.elapsed());
    }
    Ok(Rounds {
        trips,
        cpu: cpu_now() - cpu0,
    })
}

fn tcp_side(size: usize, rounds: usize, port: u16, is_ping: bool) -> anyhow::Result<Rounds> {
    let mut s = if is_ping {
        TcpListener::bind((LOOPBACK, port))?.accept()?.0
    } else {
        connect_retrying(port)?
    };
    s.set_nodelay(true)?;
    let mut buf = vec![7u8; size + 4];
    buf[..4].copy_from_slice(&(size as u32).to_le_bytes());
    let mut inb = vec![0u8; size + 4];
    let mut trip = |first: bool| -> anyhow::Result<()> {
        if first {
            s.write_all(&buf)?;
            s.read_exact(&mut inb)?;
        } else {
            s.read_exact(&mut inb)?;
            s.write_all(&buf)?;
        }
        Ok(())
    };
    if is_ping {
        measure(rounds, || trip(true))
    } else {
        for _ in 0..rounds {
            trip(false)?;
        }
        Ok(Rounds::default())
    }
}

fn connect_retrying(port: u16) -> anyhow::Result<TcpStream> {
    let end = Instant::now() + Duration::from_secs(10);
    loop {
        match TcpStream::connect((LOOPBACK, port)) {
            Ok(s) => return Ok(s),
            Err(e) if Instant::now() > end => return Err(e.into()),
            Err(_) => std::thread::sleep(Duration::from_millis(10)),
        }
    }
}

fn zenoh_side(size: usize, rounds: usize, port: u16, is_ping: bool) -> anyhow::Result<Rounds> {
    let ep = zenoh_session::tcp_endpoint(LOOPBACK, port);
    let o = Options::receiving(size);
    let s = if is_ping {
        zenoh_session::open(std::slice::from_ref(&ep), &[], &o)?
    } else {
        zenoh_session::open(&[], std::slice::from_ref(&ep), &o)?
    };
    let (mine, theirs) = if is_ping {
        ("pp/ping", "pp/pong")
    } else {
        ("pp/pong", "pp/ping")
    };
    let sub = s
        .declare_subscriber(theirs)
        .with(FifoChannel::new(16))
        .wait()
        .map_err(anyhow::Error::msg)?;
    let (express, priority) = zenoh_session::publisher_options()?;
    let p = s
        .declare_publisher(mine)
        .congestion_control(CongestionControl::Block)
        .express(express)
        .priority(priority)
        .wait()
        .map_err(anyhow::Error::msg)?;
    let end = Instant::now() + Duration::from_secs(20);
    while !p
        .matching_status()
        .wait()
        .map_err(anyhow::Error::msg)?
        .matching()
    {
        anyhow::ensure!(Instant::now() < end, "no matching subscriber");
        std::thread::sleep(Duration::from_millis(1));
    }
    let recv = || -> anyhow::Result<()> {
        let smp = sub
            .recv_timeout(Duration::from_secs(20))
            .map_err(anyhow::Error::msg)?
            .ok_or_else(|| anyhow::anyhow!("no message within 20 s"))?;
        anyhow::ensure!(smp.payload().len() == size, "a message of the wrong size");
        Ok(())
    };
    let put = || p.put(vec![7u8; size]).wait().map_err(anyhow::Error::msg);
    let out = if is_ping {
        // the pong's subscriber is matched; give its own publisher time too
        std::thread::sleep(Duration::from_millis(300));
        measure(rounds, || {
            put()?;
            recv()
        })?
    } else {
        for _ in 0..rounds {
            recv()?;
            put()?;
        }
        // let the last put leave before the session closes
        std::thread::sleep(Duration::from_millis(200));
        Rounds::default()
    };
    drop((p, sub));
    zenoh_session::close(s);
    Ok(out)
}
