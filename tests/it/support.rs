//! Helpers: the built binary, scratch folders, bounded waits.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The `cpsgd` cargo built for these tests, with every feature (see
/// orchestrator/Cargo.toml).
const BUILT: &str = env!("CARGO_BIN_EXE_cpsgd");

/// A folder of this test build's own that holds cargo's `cpsgd` (a hard
/// link, else a copy) as `cpsgd` and as `cpsgd-node`. `cpsgd` runs the
/// `cpsgd-node` next to it, and the one next to cargo's may be from another
/// build; cpsgd carries the agent program, and is it under that name.
pub fn bin_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let built = Path::new(BUILT);
        assert!(
            built.is_file(),
            "{BUILT} is missing: `cargo test -p orchestrator --test it` (or `cargo test --workspace --all-targets`) builds it"
        );
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("it-bin");
        std::fs::create_dir_all(&dir).expect("create the binaries' folder");
        for name in ["cpsgd", "cpsgd-node"] {
            place(built, &dir.join(name));
        }
        dir
    })
}

/// Makes `to` the file `from` unless it already is: linked (or copied)
/// under a name of this process, then renamed over `to`, so test processes
/// running at once never see a half-written binary.
fn place(from: &Path, to: &Path) {
    use std::os::unix::fs::MetadataExt as _;
    let id = |p: &Path| std::fs::metadata(p).map(|m| (m.dev(), m.ino())).ok();
    if id(to).is_some() && id(to) == id(from) {
        return;
    }
    let tmp = to.with_extension(format!("new-{}", std::process::id()));
    let _ = std::fs::remove_file(&tmp);
    if std::fs::hard_link(from, &tmp).is_err() {
        std::fs::copy(from, &tmp).expect("copy the cpsgd binary");
    }
    std::fs::rename(&tmp, to).expect("put the cpsgd binary in place");
}

/// Path of the `cpsgd` binary.
pub fn cpsgd_bin() -> PathBuf {
    bin_dir().join("cpsgd")
}

/// A `cpsgd` command with a clean environment for logging.
pub fn cpsgd() -> Command {
    let mut c = Command::new(cpsgd_bin());
    c.env_remove("RUST_LOG").stdin(Stdio::null());
    c
}

/// A scratch folder removed on drop.
pub struct Scratch(PathBuf);

impl Scratch {
    /// A new empty folder, unique to this test and process.
    pub fn new(name: &str) -> Self {
        static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let p = std::env::temp_dir().join(format!("cpsgd-it-{}-{name}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).expect("create scratch folder");
        Self(p)
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.0
    }

    /// Writes a file in the folder and returns its path.
    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).expect("write scratch file");
        p
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        clean_runs_below(&self.0);
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs `cmd` to completion, killing it after `limit` (a watchdog, not a
/// timing assertion: the limit is far above any expected duration).
pub fn run_with_watchdog(mut cmd: Command, limit: Duration) -> Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let stdout = child.stdout.take().expect("stdout");
    let stderr = child.stderr.take().expect("stderr");
    let out_t = std::thread::spawn(move || read_all(stdout));
    let err_t = std::thread::spawn(move || read_all(stderr));
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let s = child.wait().expect("wait");
            panic!("watchdog: {cmd:?} still running after {limit:?} (killed: {s})");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    Output {
        status,
        stdout: out_t.join().expect("stdout reader"),
        stderr: err_t.join().expect("stderr reader"),
    }
}

fn read_all(mut r: impl std::io::Read) -> Vec<u8> {
    let mut v = Vec::new();
    let _ = r.read_to_end(&mut v);
    v
}

/// Standard watchdog for a CLI invocation.
pub const WATCHDOG: Duration = Duration::from_secs(300);

/// Runs cpsgd with `args` under the watchdog.
pub fn run_cpsgd(args: &[&str]) -> Output {
    let mut c = cpsgd();
    c.args(args);
    run_with_watchdog(c, WATCHDOG)
}

/// `cpsgd run CFG --out OUT -q EXTRA…` under the watchdog.
pub fn run_cfg(cfg: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "run",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ];
    args.extend_from_slice(extra);
    run_cpsgd(&args)
}

/// [`run_cfg`]; panics with cpsgd's stderr when the run fails.
pub fn run_ok(cfg: &Path, out: &Path, extra: &[&str]) {
    let o = run_cfg(cfg, out, extra);
    assert!(o.status.success(), "{extra:?}: {}", stderr(&o));
}

/// Runs `cfg` with the in-process engine (plus `extra` arguments) into
/// `s`'s `in-process` folder, the reference a process-engine run is
/// compared with; panics with cpsgd's stderr when it fails.
pub fn in_process_reference(s: &Scratch, cfg: &Path, extra: &[&str]) -> PathBuf {
    let out = s.path().join("in-process");
    let cfg = cfg.to_str().unwrap();
    let mut args = vec!["run", cfg, "--engine", "in-process"];
    args.extend_from_slice(extra);
    args.extend(["--out", out.to_str().unwrap(), "-q"]);
    let o = run_cpsgd(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    out
}

/// stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The iceoryx2 prefix a run under `dir` used (from its roster).
pub fn run_prefix(dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(dir.join("logs/agents.txt")).ok()?;
    text.lines()
        .find_map(|l| l.strip_prefix("prefix "))
        .map(str::to_string)
}

/// Pid of agent `i` of a run under `dir`, once the roster lists it.
pub fn agent_pid(dir: &Path, i: usize) -> Option<u32> {
    let text = std::fs::read_to_string(dir.join("logs/agents.txt")).ok()?;
    let tag = format!("agent {i} ");
    text.lines()
        .find_map(|l| l.strip_prefix(&tag))
        .and_then(|p| p.trim().parse().ok())
}

/// Shared-memory and iceoryx2 files of a prefix still on the host.
pub fn leftovers(prefix: &str) -> Vec<PathBuf> {
    node::protocol::cleanup::files_of(prefix)
}

/// Every run folder (holding a roster) below `dir`.
fn run_dirs(dir: &Path, out: &mut Vec<PathBuf>) {
    if dir.join("logs/agents.txt").is_file() {
        out.push(dir.to_path_buf());
    }
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.file_type().map(|t| t.is_dir()).unwrap_or(false) {
                run_dirs(&e.path(), out);
            }
        }
    }
}

/// Removes the iceoryx2 resources of every run below `dir`: a failing
/// test must not leave shared memory behind either.
pub fn clean_runs_below(dir: &Path) {
    let mut dirs = Vec::new();
    run_dirs(dir, &mut dirs);
    for d in dirs {
        if let Some(p) = run_prefix(&d) {
            node::protocol::cleanup::remove_run(&p);
        }
    }
}

/// A child process killed when the guard drops (a failing test must not
/// leave a run going).
pub struct KillOnDrop(pub Option<std::process::Child>);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if let Some(c) = &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Waits for a guarded child's output, killing it after `limit` (a
/// watchdog, far above any expected duration).
pub fn finish(mut guard: KillOnDrop, limit: Duration) -> Output {
    let child = guard.0.take().expect("a child");
    let pid = child.id();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    match rx.recv_timeout(limit) {
        Ok(o) => o.expect("wait"),
        Err(_) => {
            // SAFETY: killing the process this test started.
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
            panic!("watchdog: cpsgd still running after {limit:?}");
        }
    }
}

/// `cpsgd run CONFIG --out OUT -q EXTRA…`, started, its output piped.
pub fn spawn_run(config: &Path, out: &Path, extra: &[&str]) -> KillOnDrop {
    let mut c = cpsgd();
    c.arg("run")
        .arg(config)
        .arg("--out")
        .arg(out)
        .arg("-q")
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    KillOnDrop(Some(c.spawn().expect("spawn cpsgd")))
}

/// Starts `cpsgd run CONFIG --out OUT -q EXTRA…` in the background and waits
/// (bounded) until its trace `experiment/trace.csv` has `rows` lines and,
/// for the process engine, the roster lists `agents` agents.
pub fn start_run(
    config: &Path,
    out: &Path,
    extra: &[&str],
    experiment: &str,
    rows: usize,
    agents: usize,
) -> KillOnDrop {
    let child = spawn_run(config, out, extra);
    let trace = out.join(experiment).join("trace.csv");
    let start = Instant::now();
    loop {
        let n = std::fs::read_to_string(&trace)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        let listed = (0..agents).filter(|&i| agent_pid(out, i).is_some()).count();
        if n >= rows && listed == agents {
            return child;
        }
        // generous: 64 debug-build agents start slowly on a loaded 2-core host
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "the run never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The summary.json of a run folder.
pub fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary.json"))
        .expect("valid JSON")
}

/// Asserts that nothing of the run under `out` is left in shared memory,
/// iceoryx2's folder or the socket folder.
pub fn assert_clean(out: &Path) {
    let prefix = run_prefix(out).expect("the run wrote its roster");
    let left = leftovers(&prefix);
    assert!(left.is_empty(), "files left behind: {left:?}");
}

/// The convergence columns (all but `time_s`) of a run's trace of
/// `experiment`: what engines, transports and networks must agree on.
pub fn convergence(out: &Path, experiment: &str) -> String {
    let path = out.join(experiment).join("trace.csv");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    shared::metrics::convergence_columns(&text)
}
