//! The Python interpreter the numpy reference runs on.
//!
//! `$CPSGD_PYTHON` when set (used as it is). Otherwise a venv with exactly
//! `numpy/requirements.txt` installed, made on first use under the cargo
//! target directory and reused afterwards. Its name carries a hash of the
//! requirements and of the base interpreter (`python3`), so a changed pin
//! or a new Python gets a venv of its own and a venv is never rebuilt in
//! place. It is built in a private folder and renamed into place only once
//! `import numpy` works there: test processes that start at once each
//! build or find a complete venv, never a half-made one, and the first
//! rename wins. Every child process has a deadline.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// Overrides the provisioned venv with an interpreter of the caller's.
pub const PYTHON_ENV: &str = "CPSGD_PYTHON";

/// The interpreter a venv is made from.
const BASE_PYTHON: &str = "python3";

/// Longest a `pip install` of the requirements may take.
const PIP_DEADLINE: Duration = Duration::from_secs(15 * 60);

/// Longest any other child (venv creation, a probe) may take.
const SHORT_DEADLINE: Duration = Duration::from_secs(120);

/// The requirements file the venv installs.
pub fn requirements() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("numpy/requirements.txt")
}

/// The interpreter for the numpy reference: `$CPSGD_PYTHON`, else the
/// venv under `venv_root` (a test's or bench's `CARGO_TARGET_TMPDIR`),
/// made on first use. Looked up once per process; an error says what
/// failed and what to do.
pub fn numpy_python(venv_root: &Path) -> Result<PathBuf, String> {
    static PYTHON: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    PYTHON
        .get_or_init(|| match std::env::var_os(PYTHON_ENV) {
            Some(p) if !p.is_empty() => Ok(PathBuf::from(p)),
            _ => provision(venv_root),
        })
        .clone()
}

/// Runs `cmd` to completion, or kills it after `deadline`; its output.
pub fn output_within(cmd: &mut Command, deadline: Duration) -> Result<Output, String> {
    let shown = format!("{cmd:?}");
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start {shown}: {e}"))?;
    let drain = |r: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            if let Some(mut r) = r {
                let _ = r.read_to_end(&mut buf);
            }
            buf
        })
    };
    let out = drain(child.stdout.take().map(|r| Box::new(r) as _));
    let err = drain(child.stderr.take().map(|r| Box::new(r) as _));
    let start = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if start.elapsed() < deadline => std::thread::sleep(Duration::from_millis(20)),
            Ok(None) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!("{shown} did not finish within {deadline:?}"));
            }
            Err(e) => return Err(format!("{shown}: {e}")),
        }
    };
    Ok(Output {
        status,
        stdout: out.join().unwrap_or_default(),
        stderr: err.join().unwrap_or_default(),
    })
}

/// What to do when no interpreter can be had.
fn remedy() -> String {
    format!(
        "the numpy reference needs Python 3 (with the venv module) and the packages of {}: \
         make `{BASE_PYTHON}` able to create a venv and reach PyPI, or set {PYTHON_ENV} to an \
         interpreter that has them installed",
        requirements().display()
    )
}

/// Runs `cmd`; Ok if it exited 0, else what it printed.
fn run_ok(cmd: &mut Command, deadline: Duration, what: &str) -> Result<Output, String> {
    let out = output_within(cmd, deadline).map_err(|e| format!("{what}: {e}\n{}", remedy()))?;
    if out.status.success() {
        return Ok(out);
    }
    let tail = |b: &[u8]| {
        let s = String::from_utf8_lossy(b);
        let lines: Vec<&str> = s.lines().collect();
        lines[lines.len().saturating_sub(20)..].join("\n")
    };
    let printed: Vec<String> = [tail(&out.stdout), tail(&out.stderr)]
        .into_iter()
        .filter(|t| !t.trim().is_empty())
        .collect();
    Err(format!(
        "{what} failed ({}):\n{}\n{}",
        out.status,
        printed.join("\n"),
        remedy()
    ))
}

/// 64-bit FNV-1a: a stable name for the venv's inputs.
fn fnv1a(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for part in parts {
        for &b in *part {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        h = (h ^ 0xff).wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Does `python` import numpy?
fn has_numpy(python: &Path) -> bool {
    let mut cmd = Command::new(python);
    cmd.args(["-c", "import numpy"]);
    output_within(&mut cmd, SHORT_DEADLINE).is_ok_and(|o| o.status.success())
}

/// Removes build folders left by processes that died mid-build.
fn remove_abandoned_builds(root: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(root) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.strip_prefix(prefix))
            .and_then(|rest| rest.split('-').next())
            .and_then(|pid| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !Path::new("/proc").join(pid.to_string()).exists() {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// A build folder, removed unless it was renamed into place.
struct Build(PathBuf);

impl Drop for Build {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn provision(root: &Path) -> Result<PathBuf, String> {
    let requirements_text =
        std::fs::read(requirements()).map_err(|e| format!("{}: {e}", requirements().display()))?;
    let mut probe = Command::new(BASE_PYTHON);
    probe.args([
        "-c",
        "import os, sys; print(sys.version); print(os.path.realpath(sys.executable))",
    ]);
    let base = run_ok(&mut probe, SHORT_DEADLINE, &format!("`{BASE_PYTHON}`"))?.stdout;
    let name = format!("numpy-venv-{:016x}", fnv1a(&[&requirements_text, &base]));
    let venv = root.join(&name);
    let python = venv.join("bin/python");
    if venv.exists() {
        return if has_numpy(&python) {
            Ok(python)
        } else {
            Err(format!(
                "{} exists but its python cannot import numpy; remove that folder to have it \
                 made again",
                venv.display()
            ))
        };
    }
    std::fs::create_dir_all(root).map_err(|e| format!("{}: {e}", root.display()))?;
    let prefix = format!(".{name}-build-");
    remove_abandoned_builds(root, &prefix);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let build = Build(root.join(format!("{prefix}{}-{nanos}", std::process::id())));
    eprintln!(
        "numpy reference: making a venv with {} in {} (once)",
        requirements().display(),
        venv.display()
    );
    run_ok(
        Command::new(BASE_PYTHON).args(["-m", "venv"]).arg(&build.0),
        SHORT_DEADLINE,
        &format!("`{BASE_PYTHON} -m venv`"),
    )?;
    let build_python = build.0.join("bin/python");
    run_ok(
        Command::new(&build_python)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                "--no-input",
                "-r",
            ])
            .arg(requirements()),
        PIP_DEADLINE,
        &format!("installing {} with pip", requirements().display()),
    )?;
    if !has_numpy(&build_python) {
        return Err(format!(
            "the new venv {} cannot import numpy\n{}",
            build.0.display(),
            remedy()
        ));
    }
    // Another process may have renamed its complete venv into place first;
    // then this rename fails and that venv is used.
    let _ = std::fs::rename(&build.0, &venv);
    if has_numpy(&python) {
        Ok(python)
    } else {
        Err(format!(
            "{} cannot import numpy after it was made\n{}",
            venv.display(),
            remedy()
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::fnv1a;

    #[test]
    fn venv_names_follow_every_input() {
        let a = fnv1a(&[b"numpy==2.4.6\n", b"3.11.7\n/usr/bin/python3.11\n"]);
        assert_eq!(
            a,
            fnv1a(&[b"numpy==2.4.6\n", b"3.11.7\n/usr/bin/python3.11\n"])
        );
        assert_ne!(
            a,
            fnv1a(&[b"numpy==2.4.7\n", b"3.11.7\n/usr/bin/python3.11\n"])
        );
        assert_ne!(
            a,
            fnv1a(&[b"numpy==2.4.6\n", b"3.12.1\n/usr/bin/python3.12\n"])
        );
        // the part boundary counts: "ab"+"c" is not "a"+"bc"
        assert_ne!(fnv1a(&[b"ab", b"c"]), fnv1a(&[b"a", b"bc"]));
    }
}
