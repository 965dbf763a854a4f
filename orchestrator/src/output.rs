//! The files of a run folder: `config.toml`, `<experiment>/trace.csv`,
//! `summary.json`. Files are written to a temporary name and renamed, so a
//! reader never sees half a file.

use anyhow::{Context as _, Result};
use shared::metrics::{TRACE_HEADER, TraceRow};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    // errors name the file the caller asked for, not the temporary one
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", path.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

/// `yyyymmdd-hhmmss` of a UTC time in seconds since 1970.
pub fn utc_stamp(secs: u64) -> String {
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// Gregorian date of a day count since 1970-01-01 (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

/// Where one run of the agents writes in a run folder: every experiment's
/// files in `<experiment>/`, the agents' logs in `logs/`; for one seed of
/// several, `<experiment>/seed-<s>/` and `logs/seed-<s>/` (the first
/// seed's files stay where a single seed's are).
#[derive(Debug, Clone)]
pub struct Layout {
    /// The run folder (its `config.toml` is the one the agents read).
    pub root: PathBuf,
    /// The seed of these files, when they are one of several seeds' set apart.
    pub seed: Option<u64>,
}

impl Layout {
    /// Files of a single seed, where they have always been.
    pub fn single(root: &Path) -> Self {
        Self {
            root: root.to_path_buf(),
            seed: None,
        }
    }

    /// The folder of experiment `name`.
    pub fn experiment(&self, name: &str) -> PathBuf {
        self.set_apart(self.root.join(name))
    }

    /// The agents' logs.
    pub fn logs(&self) -> PathBuf {
        self.set_apart(self.root.join("logs"))
    }

    fn set_apart(&self, dir: PathBuf) -> PathBuf {
        match self.seed {
            Some(s) => dir.join(seed_folder(s)),
            None => dir,
        }
    }
}

/// `seed-<s>`: the folder of seed `s` inside an experiment's folder.
pub fn seed_folder(seed: u64) -> String {
    format!("seed-{seed}")
}

/// Streams `trace.csv` of one experiment. Rows are complete lines; the
/// file is flushed when the writer is finished or dropped.
#[derive(Debug)]
pub struct TraceWriter {
    out: BufWriter<File>,
    path: PathBuf,
    flushed: std::time::Instant,
}

impl TraceWriter {
    /// Creates `dir/trace.csv` with its header.
    pub fn create(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let path = dir.join("trace.csv");
        let f = File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut out = BufWriter::with_capacity(1 << 16, f);
        writeln!(out, "{TRACE_HEADER}")?;
        Ok(Self {
            out,
            path,
            flushed: std::time::Instant::now(),
        })
    }

    /// Appends a row.
    pub fn row(&mut self, r: &TraceRow) -> Result<()> {
        writeln!(self.out, "{}", r.csv())
            .with_context(|| format!("cannot write {}", self.path.display()))?;
        // flush at least once a second: a long run's trace can be watched,
        // and a crash loses little
        if self.flushed.elapsed() > std::time::Duration::from_secs(1) {
            self.out
                .flush()
                .with_context(|| format!("cannot write {}", self.path.display()))?;
            self.flushed = std::time::Instant::now();
        }
        Ok(())
    }

    /// Flushes to disk.
    pub fn finish(mut self) -> Result<()> {
        self.out
            .flush()
            .with_context(|| format!("cannot write {}", self.path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_436), (2025, 12, 14));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(utc_stamp(1_765_670_400 + 3_723), "20251214-010203");
    }
}
