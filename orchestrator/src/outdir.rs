//! Choosing and claiming a run's output folder before anything runs: a
//! default folder is always new (a suffix when the name is taken, claimed
//! atomically, so runs started in the same second never share one), and an
//! `--out` folder that holds anything is refused unless `--force` names a
//! folder cpsgd wrote itself.

use anyhow::{Context as _, Result, anyhow, bail};
use std::path::{Path, PathBuf};

/// Where a run writes.
#[derive(Debug, Clone)]
pub enum OutRequest {
    /// `runs/<name>-<UTC time>`, made unique.
    Default(String),
    /// A folder the user named.
    Given {
        /// The folder.
        path: PathBuf,
        /// Replace it if it is a cpsgd run folder.
        force: bool,
    },
}

/// Files a run writes at the top of its folder (besides `*.svg` plots
/// and one folder per experiment). Whatever else is there is not ours.
const RUN_FILES: &[&str] = &[
    "config.toml",
    "summary.json",
    "index.html",
    "x_star.csv",
    "config.written.toml",
    "config.tmp",
    "x_star.tmp",
    "config.written.tmp",
    "summary.tmp",
    "index.tmp",
];

/// Folders a run writes besides its experiments' folders.
const RUN_DIRS: &[&str] = &["logs", "iceoryx2"];

/// The folder name of a write probe; removed at once.
const PROBE: &str = ".cpsgd-write-probe";

/// Claims the output folder: on success it exists, is empty (or was
/// replaced) and is writable. Errors are usage errors: nothing was
/// written.
pub fn prepare(req: &OutRequest) -> Result<PathBuf> {
    match req {
        OutRequest::Default(name) => claim_default(Path::new("runs"), name, utc_now()),
        OutRequest::Given { path, force } => claim_given(path, *force),
    }
}

/// Checks, before a long command runs, that the file `path` can be
/// written later: it is not a folder, and its nearest existing ancestor
/// is a writable folder. Creates nothing.
pub fn check_file(path: &Path) -> Result<()> {
    let shown = path.display();
    if path.is_dir() {
        bail!("--out {shown}: is a folder; name the file to write");
    }
    let mut dir = path.parent().filter(|p| !p.as_os_str().is_empty());
    let mut ancestor = Path::new(".");
    while let Some(d) = dir {
        if std::fs::symlink_metadata(d).is_ok() {
            ancestor = d;
            break;
        }
        dir = d.parent().filter(|p| !p.as_os_str().is_empty());
    }
    if !ancestor.is_dir() {
        bail!("--out {shown}: {} is not a folder", ancestor.display());
    }
    let p = ancestor.join(format!("{PROBE}-{}", std::process::id()));
    std::fs::write(&p, b"")
        .with_context(|| format!("--out {shown}: cannot write in {}", ancestor.display()))?;
    let _ = std::fs::remove_file(&p);
    Ok(())
}

fn utc_now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

/// `root/<name>-<time>`, or `…-2`, `…-3`, … when taken: `create_dir`
/// fails on an existing folder, so two runs can never claim the same one.
fn claim_default(root: &Path, name: &str, secs: u64) -> Result<PathBuf> {
    std::fs::create_dir_all(root)
        .with_context(|| format!("cannot create the output folder {}", root.display()))?;
    let base = format!("{name}-{}", crate::output::utc_stamp(secs));
    for i in 1..=10_000u32 {
        let dir = if i == 1 {
            root.join(&base)
        } else {
            root.join(format!("{base}-{i}"))
        };
        match std::fs::create_dir(&dir) {
            Ok(()) => {
                return probe(&dir).inspect_err(|_| {
                    let _ = std::fs::remove_dir(&dir);
                });
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => {
                return Err(e)
                    .with_context(|| format!("cannot create the output folder {}", dir.display()));
            }
        }
    }
    bail!(
        "cannot find a free output folder name {}/{base}-N",
        root.display()
    )
}

fn claim_given(path: &Path, force: bool) -> Result<PathBuf> {
    let shown = path.display();
    match std::fs::symlink_metadata(path) {
        Ok(m) if !m.is_dir() => bail!("--out {shown}: exists and is not a folder"),
        Ok(_) => {
            let entries = list(path).with_context(|| format!("--out {shown}: cannot read it"))?;
            if entries.is_empty() {
                return probe(path).with_context(|| format!("--out {shown}"));
            }
            if !force {
                bail!(
                    "--out {shown}: exists and is not empty (choose a new folder, or add --force to replace an earlier cpsgd run folder)"
                );
            }
            if let Some(foreign) = not_a_run_folder(path, &entries) {
                bail!("--out {shown}: --force replaces only a cpsgd run folder, and {foreign}");
            }
            std::fs::remove_dir_all(path)
                .with_context(|| format!("--out {shown}: cannot remove the earlier run"))?;
            create(path)
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => create(path),
        // e.g. a path through a file: it cannot become a folder
        Err(e) => Err(anyhow!(e).context(format!("--out {shown}: cannot create it"))),
    }
}

fn create(path: &Path) -> Result<PathBuf> {
    let shown = path.display();
    std::fs::create_dir_all(path).with_context(|| format!("--out {shown}: cannot create it"))?;
    probe(path)
        .inspect_err(|_| {
            let _ = std::fs::remove_dir(path);
        })
        .with_context(|| format!("--out {shown}"))
}

fn list(dir: &Path) -> std::io::Result<Vec<std::fs::DirEntry>> {
    std::fs::read_dir(dir)?.collect()
}

/// Proves the folder is writable by creating and removing a file.
fn probe(dir: &Path) -> Result<PathBuf> {
    let p = dir.join(PROBE);
    std::fs::write(&p, b"").context("cannot write there")?;
    std::fs::remove_file(&p).context("cannot write there")?;
    Ok(dir.to_path_buf())
}

/// Why `dir` is not a folder a cpsgd run wrote, if it is not: it must hold
/// a `config.toml` that is a cpsgd config, and nothing but the files and
/// folders a run writes.
fn not_a_run_folder(dir: &Path, entries: &[std::fs::DirEntry]) -> Option<String> {
    let text = match std::fs::read_to_string(dir.join("config.toml")) {
        Ok(t) => t,
        Err(_) => return Some("it has no config.toml".into()),
    };
    let config = match shared::config::Config::parse(&text) {
        Ok(c) => c,
        Err(_) => return Some("its config.toml is not a cpsgd config".into()),
    };
    for e in entries {
        let name = e.file_name().to_string_lossy().into_owned();
        let is_dir = e.file_type().map(|t| t.is_dir()).unwrap_or(false);
        let ours = if is_dir {
            RUN_DIRS.contains(&name.as_str()) || config.experiments.iter().any(|x| x.name == name)
        } else {
            RUN_FILES.contains(&name.as_str()) || name.ends_with(".svg")
        };
        if !ours {
            return Some(format!("it holds {name}, which a run does not write"));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "cpsgd-outdir-{tag}-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn default_folders_never_collide() {
        let root = scratch("default");
        let a = claim_default(&root, "paper", 1_700_000_000).unwrap();
        let b = claim_default(&root, "paper", 1_700_000_000).unwrap();
        let c = claim_default(&root, "paper", 1_700_000_000).unwrap();
        assert_ne!(a, b);
        assert_ne!(b, c);
        assert!(b.to_string_lossy().ends_with("-2"), "{}", b.display());
        assert!(c.to_string_lossy().ends_with("-3"), "{}", c.display());
        // claimed by many threads at once: all distinct
        let dirs: Vec<PathBuf> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..8)
                .map(|_| s.spawn(|| claim_default(&root, "race", 1_700_000_000).unwrap()))
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let mut unique = dirs.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), 8);
        std::fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn a_non_empty_folder_is_refused_without_force() {
        let d = scratch("nonempty");
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        let e = claim_given(&d, false).unwrap_err().to_string();
        assert!(e.contains("not empty"), "{e}");
        let e = format!("{:#}", claim_given(&d, true).unwrap_err());
        assert!(e.contains("no config.toml"), "{e}");
        assert_eq!(
            std::fs::read_to_string(d.join("notes.txt")).unwrap(),
            "mine"
        );
        std::fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn force_replaces_only_a_run_folder() {
        let d = scratch("force");
        let config = shared::config::Config::paper();
        std::fs::write(d.join("config.toml"), config.to_toml()).unwrap();
        std::fs::write(d.join("summary.json"), "{}").unwrap();
        std::fs::write(d.join("latency.svg"), "<svg/>").unwrap();
        std::fs::create_dir_all(d.join(&config.experiments[0].name)).unwrap();
        std::fs::create_dir_all(d.join("logs")).unwrap();
        // a foreign file beside ours: refused, nothing touched
        std::fs::write(d.join("thesis.tex"), "x").unwrap();
        let e = format!("{:#}", claim_given(&d, true).unwrap_err());
        assert!(e.contains("thesis.tex"), "{e}");
        assert!(d.join("summary.json").exists());
        std::fs::remove_file(d.join("thesis.tex")).unwrap();
        let got = claim_given(&d, true).unwrap();
        assert_eq!(got, d);
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0);
        std::fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn output_files_are_checked_first() {
        let d = scratch("check");
        assert!(check_file(&d.join("new/deeper/bench.json")).is_ok());
        assert!(!d.join("new").exists(), "a check creates nothing");
        let e = check_file(&d).unwrap_err().to_string();
        assert!(e.contains("is a folder"), "{e}");
        std::fs::write(d.join("plain"), "x").unwrap();
        let e = check_file(&d.join("plain/bench.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("is not a folder"), "{e}");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn files_and_unwritable_places_are_refused() {
        let d = scratch("file");
        let f = d.join("a-file");
        std::fs::write(&f, "x").unwrap();
        let e = claim_given(&f, false).unwrap_err().to_string();
        assert!(e.contains("not a folder"), "{e}");
        let e = format!("{:#}", claim_given(&f.join("below"), false).unwrap_err());
        assert!(e.contains("cannot create"), "{e}");
        // an empty folder is taken as it is
        let empty = d.join("empty");
        std::fs::create_dir(&empty).unwrap();
        assert_eq!(claim_given(&empty, false).unwrap(), empty);
        std::fs::remove_dir_all(d).unwrap();
    }
}
