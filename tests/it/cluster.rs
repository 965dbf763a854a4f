//! A real launcher starts the agents: a one-node Slurm cluster (slurmctld
//! and slurmd, no systemd, no cgroups, its state in a scratch folder) runs
//! `srun -n 6 -O cpsgd-node --join …`, and OpenMPI's `mpirun` does the
//! same, against `cpsgd run --external`, over TLS with the credentials of
//! the run's `join.env`. The test starts and stops its own daemons by pid.
//! Without the launchers (or without root, which slurmd needs here) a
//! test says it did not run; with `CI` set it fails instead.

use crate::external::{free_port, join_env, orchestrator};
use crate::support::{
    KillOnDrop, Scratch, WATCHDOG, assert_clean, bin_dir, convergence, cpsgd, finish,
    in_process_reference, stderr, summary,
};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Whether `program` is on the PATH.
fn found(program: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {program}")])
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Whether the test can run: root and every program; says why not (and
/// fails under CI).
fn can_run(programs: &[&str]) -> bool {
    // SAFETY: geteuid has no arguments and cannot fail.
    let root = unsafe { libc::geteuid() } == 0;
    let missing: Vec<&str> = programs.iter().copied().filter(|p| !found(p)).collect();
    if root && missing.is_empty() {
        return true;
    }
    let why = format!("needs root and {programs:?} (missing: {missing:?}; .ci/run installs them)");
    assert!(std::env::var_os("CI").is_none(), "{why}, and CI is set");
    eprintln!("skipped: {why}");
    false
}

/// Runs a command to its end; panics with its output when it fails.
fn run(c: &mut Command) {
    let o = c.stdin(Stdio::null()).output().expect("run a command");
    assert!(
        o.status.success(),
        "{c:?}: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A one-node Slurm cluster of its own: munged, slurmctld and slurmd,
/// stopped by their pids when dropped.
struct Slurm {
    conf: PathBuf,
    daemons: Vec<KillOnDrop>,
}

impl Slurm {
    fn start(dir: &Path) -> Self {
        // munged: its key readable by munge alone, its socket's folder
        // searchable by all
        let m = dir.join("munge");
        std::fs::create_dir_all(&m).unwrap();
        let key = m.join("munge.key");
        run(Command::new("mungekey")
            .arg("--create")
            .arg("--keyfile")
            .arg(&key));
        run(Command::new("chown").args(["-R", "munge:munge"]).arg(&m));
        run(Command::new("chmod").arg("711").arg(&m));
        let socket = m.join("munge.sock");
        let arg = |k: &str, p: &Path| format!("--{k}={}", p.display());
        let munged = Command::new("runuser")
            .args(["-u", "munge", "--", "munged", "-F"])
            .arg(arg("key-file", &key))
            .arg(arg("socket", &socket))
            .arg(arg("pid-file", &m.join("munged.pid")))
            .arg(arg("log-file", &m.join("munged.log")))
            .arg(arg("seed-file", &m.join("munged.seed")))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start munged");
        let mut daemons = vec![KillOnDrop(Some(munged))];
        wait_for(|| socket.exists(), "munged's socket");
        for d in ["state", "spool"] {
            std::fs::create_dir_all(dir.join(d)).unwrap();
        }
        let (ctld, slurmd) = (free_port(), free_port());
        let conf = dir.join("slurm.conf");
        let p = |name: &str| dir.join(name).display().to_string();
        std::fs::write(
            &conf,
            format!(
                "ClusterName=cpsgdtest\nSlurmctldHost=localhost(127.0.0.1)\n\
                 SlurmctldPort={ctld}\nSlurmdPort={slurmd}\nSlurmUser=root\nSlurmdUser=root\n\
                 AuthType=auth/munge\nAuthInfo=socket={}\nCredType=cred/munge\n\
                 ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nMpiDefault=none\n\
                 JobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n\
                 SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\nSlurmdParameters=config_overrides\n\
                 StateSaveLocation={}\nSlurmdSpoolDir={}\nSlurmctldPidFile={}\nSlurmdPidFile={}\n\
                 SlurmctldLogFile={}\nSlurmdLogFile={}\nReturnToService=2\n\
                 NodeName=c1 NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN\n\
                 PartitionName=p Nodes=c1 Default=YES MaxTime=INFINITE State=UP\n",
                socket.display(),
                p("state"),
                p("spool"),
                p("slurmctld.pid"),
                p("slurmd.pid"),
                p("slurmctld.log"),
                p("slurmd.log"),
            ),
        )
        .unwrap();
        for cmd in [
            vec!["slurmctld", "-D", "-f"],
            vec!["slurmd", "-D", "-N", "c1", "-f"],
        ] {
            let child = Command::new(cmd[0])
                .args(&cmd[1..])
                .arg(&conf)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("start a Slurm daemon");
            daemons.push(KillOnDrop(Some(child)));
        }
        let slurm = Self { conf, daemons };
        wait_for(
            || {
                slurm
                    .command("sinfo")
                    .args(["-h", "-o", "%T"])
                    .output()
                    .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
            },
            "an idle Slurm node",
        );
        slurm
    }

    /// A Slurm client command of this cluster.
    fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }
}

impl Drop for Slurm {
    fn drop(&mut self) {
        // slurmd first, munged last; each by its own pid
        while let Some(mut d) = self.daemons.pop() {
            if let Some(c) = &d.0 {
                // SAFETY: signals a daemon this test started.
                unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
            }
            let start = Instant::now();
            while let Some(c) = d.0.as_mut() {
                if c.try_wait().ok().flatten().is_some()
                    || start.elapsed() > Duration::from_secs(10)
                {
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    }
}

/// Waits (up to 60 s) until `ok`; panics naming `what`.
fn wait_for(mut ok: impl FnMut() -> bool, what: &str) {
    let start = Instant::now();
    while !ok() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no {what} within 60 s"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// What starts a run's agents, given the endpoint to join and the run's
/// join.env as variables.
type Launcher<'a> = dyn Fn(&str, &[(String, String)]) -> Command + 'a;

/// The paper experiment with agents started by `launch`: the same
/// convergence as the in-process engine, every agent exits 0, nothing
/// left.
fn paper_through(tag: &str, launch: &Launcher<'_>) {
    let s = Scratch::new(tag);
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/paper.toml");
    let cfg = s.write("paper.toml", &std::fs::read_to_string(paper).unwrap());
    let reference = in_process_reference(&s, &cfg, &["--rounds", "200"]);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = s.path().join("out");
    let run = orchestrator(&cfg, &endpoint, &out, &["--rounds", "200"]);
    let env = join_env(&out);
    let started = Instant::now();
    let mut l = launch(&endpoint, &env);
    l.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let launcher = KillOnDrop(Some(l.spawn().expect("start the launcher")));
    let o = finish(run, WATCHDOG);
    assert!(o.status.success(), "{}", stderr(&o));
    let l = finish(launcher, Duration::from_secs(120));
    assert!(l.status.success(), "the launcher: {}", stderr(&l));
    eprintln!("{tag}: the launched run took {:?}", started.elapsed());
    for e in summary(&out)["experiments"].as_array().unwrap() {
        let name = e["name"].as_str().unwrap();
        assert!(
            convergence(&out, name) == convergence(&reference, name),
            "{name}: traces differ"
        );
    }
    assert_clean(&out);
}

/// The agent program by its full path (srun does not search the
/// submitting shell's PATH on the node).
fn node_bin() -> PathBuf {
    bin_dir().join("cpsgd-node")
}

#[test]
fn srun_on_a_real_slurm_cluster_runs_the_paper_experiment() {
    if !can_run(&[
        "slurmctld",
        "slurmd",
        "srun",
        "sinfo",
        "munged",
        "mungekey",
        "runuser",
    ]) {
        return;
    }
    let s = Scratch::new("slurm");
    let slurm = Slurm::start(s.path());
    paper_through("srun", &|endpoint, env| {
        let mut c = slurm.command("srun");
        // -O: six tasks on a node of two CPUs; srun passes its
        // environment, join.env included, to every task
        c.args(["-n", "6", "-O", "--export=ALL"])
            .arg(node_bin())
            .args(["--join", endpoint])
            .envs(env.iter().map(|(k, v)| (k, v)))
            .env_remove("RUST_LOG");
        c
    });
    drop(slurm);
}

#[test]
fn mpirun_runs_the_paper_experiment() {
    if !can_run(&["mpirun"]) {
        return;
    }
    paper_through("mpirun", &|endpoint, env| {
        let mut c = Command::new("mpirun");
        c.args(["--allow-run-as-root", "--oversubscribe", "-np", "6"]);
        // mpirun passes only the variables it is told to
        for (k, _) in env {
            c.args(["-x", k]);
        }
        c.arg(node_bin())
            .args(["--join", endpoint])
            .envs(env.iter().map(|(k, v)| (k, v)))
            .env_remove("RUST_LOG");
        c
    });
}

#[test]
fn bench_with_mpi_measures_openmpi_over_shared_memory_and_tcp() {
    // mpicc needs OpenMPI's headers too (libopenmpi-dev)
    if !can_run(&["mpicc", "mpirun"]) {
        return;
    }
    let s = Scratch::new("bench-mpi-tcp");
    let out = s.path().join("bench.json");
    let mut c = cpsgd();
    c.args(["bench", "--mpi", "--quick", "--repeat", "1"])
        .args([
            "--topology",
            "pingpong",
            "--payload",
            "64",
            "--transport",
            "zenoh",
        ])
        .args(["--out", out.to_str().unwrap()]);
    let o = crate::support::run_with_watchdog(c, WATCHDOG);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let cases = r["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 1, "zenoh alone: {cases:?}");
    let mpi = r["mpi"].as_array().unwrap();
    let links: Vec<_> = mpi
        .iter()
        .map(|m| m["transport"].as_str().unwrap())
        .collect();
    assert_eq!(links, ["shm", "tcp"]);
    for m in mpi {
        assert_eq!(
            (m["topology"].as_str(), m["payload_bytes"].as_u64()),
            (Some("pingpong"), Some(64))
        );
        assert_eq!(m["rounds"], 2000, "{m}");
        assert!(m["round_time_p50_us"].as_f64().unwrap() > 0.0, "{m}");
    }
    // zenoh over OpenMPI's TCP, and no iceoryx2 to set beside shared memory
    let ratios = r["ratios"].as_array().unwrap();
    assert_eq!(ratios.len(), 1, "{ratios:?}");
    let p50 = |v: &serde_json::Value| v["round_time_p50_us"].as_f64().unwrap();
    let want = p50(&cases[0]) / p50(&mpi[1]);
    let got = ratios[0]["zenoh_over_mpi_tcp_p50"].as_f64().unwrap();
    assert!((got - want).abs() <= 1e-12 * want, "{got}, want {want}");
    assert!(
        ratios[0].get("iceoryx2_over_mpi_shm_p50").is_none(),
        "{ratios:?}"
    );
    assert!(stderr(&o).contains("openmpi-tcp"), "{}", stderr(&o));
}
