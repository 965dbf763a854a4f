//! Progress on stderr: one indicatif bar per experiment (rounds done of
//! total, the recent rate, ETA). Hidden when stderr is not a terminal, and
//! with `--quiet`.
//!
//! A bar's clock starts at its experiment's first round, not when the bar
//! is drawn (experiments queue behind each other), and a finished bar shows
//! the experiment's own rate: the one summary.json records.

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};
use std::io::IsTerminal as _;
use std::sync::{Arc, OnceLock};
use std::time::Instant;

/// The bars of one run.
#[derive(Clone)]
pub struct Bars {
    bars: Vec<ProgressBar>,
    started: Arc<[OnceLock<Instant>]>,
    done: ProgressStyle,
}

impl std::fmt::Debug for Bars {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bars")
            .field("bars", &self.bars.len())
            .finish()
    }
}

/// Three significant digits and a k/M suffix: `1.69k`, `12.3k`, `845`.
pub fn rate_text(per_sec: f64) -> String {
    if !per_sec.is_finite() || per_sec <= 0.0 {
        return "-".into();
    }
    let (v, unit) = if per_sec >= 1e6 {
        (per_sec / 1e6, "M")
    } else if per_sec >= 1e3 {
        (per_sec / 1e3, "k")
    } else {
        (per_sec, "")
    };
    let digits = if v >= 100.0 {
        0
    } else if v >= 10.0 {
        1
    } else {
        2
    };
    format!("{v:.digits$}{unit}")
}

/// `0.20 s`, `22.4 s`, `3m07s`.
pub fn seconds_text(secs: f64) -> String {
    if secs < 10.0 {
        format!("{secs:.2} s")
    } else if secs < 100.0 {
        format!("{secs:.1} s")
    } else {
        let s = secs.round() as u64;
        format!("{}m{:02}s", s / 60, s % 60)
    }
}

/// The message of a finished bar.
pub fn finished_text(status: &str, rounds: u64, secs: f64) -> String {
    if secs > 0.0 && rounds > 0 {
        format!(
            "{} rounds/s, {}  {status}",
            rate_text(rounds as f64 / secs),
            seconds_text(secs)
        )
    } else {
        status.to_string()
    }
}

impl Bars {
    /// A bar per experiment name, each of `rounds` rounds.
    pub fn new(names: &[String], rounds: u64, quiet: bool) -> Self {
        let shown = !quiet && std::io::stderr().is_terminal();
        let multi = MultiProgress::with_draw_target(if shown {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        });
        let width = names.iter().map(|n| n.len()).max().unwrap_or(10).min(30);
        let style = ProgressStyle::with_template(&format!(
            "{{prefix:{width}}} [{{bar:30}}] {{pos:>8}}/{{len}} rounds  {{rate:>7}} rounds/s  ETA {{eta:>4}}  {{msg}}"
        ))
        .expect("a valid template")
        .with_key("rate", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = w.write_str(&rate_text(s.per_sec()));
        })
        .progress_chars("=> ");
        let done = ProgressStyle::with_template(&format!(
            "{{prefix:{width}}} [{{bar:30}}] {{pos:>8}}/{{len}} rounds  {{msg}}"
        ))
        .expect("a valid template")
        .progress_chars("=> ");
        let bars = names
            .iter()
            .map(|n| {
                let b = multi.add(ProgressBar::new(rounds));
                b.set_style(style.clone());
                b.set_prefix(n.clone());
                b
            })
            .collect();
        Self {
            bars,
            started: (0..names.len()).map(|_| OnceLock::new()).collect(),
            done,
        }
    }

    /// Bars that draw nothing.
    pub fn hidden(n: usize) -> Self {
        Self {
            bars: (0..n).map(|_| ProgressBar::hidden()).collect(),
            started: (0..n).map(|_| OnceLock::new()).collect(),
            done: ProgressStyle::default_bar(),
        }
    }

    /// Experiment `i` has reached round `round`.
    #[inline]
    pub fn set(&self, i: usize, round: u64) {
        if let Some(b) = self.bars.get(i) {
            if self.started[i].get().is_none() && self.started[i].set(Instant::now()).is_ok() {
                // the experiment starts now: rate and ETA count from here
                b.reset_elapsed();
                b.reset_eta();
            }
            b.set_position(round);
        }
    }

    /// Experiment `i` ended with `status` after `rounds` rounds in `secs`
    /// seconds of its own (the figures its summary records).
    pub fn finish(&self, i: usize, status: &str, rounds: u64, secs: f64) {
        if let Some(b) = self.bars.get(i) {
            b.set_style(self.done.clone());
            b.abandon_with_message(finished_text(status, rounds, secs));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_have_sensible_digits() {
        assert_eq!(rate_text(1_690.913_100_801_906), "1.69k");
        assert_eq!(rate_text(12_345.6), "12.3k");
        assert_eq!(rate_text(123_456.0), "123k");
        assert_eq!(rate_text(97.04), "97.0");
        assert_eq!(rate_text(8.123), "8.12");
        assert_eq!(rate_text(2_500_000.0), "2.50M");
        assert_eq!(rate_text(0.0), "-");
        assert_eq!(rate_text(f64::NAN), "-");
    }

    #[test]
    fn a_finished_bar_shows_its_own_rate() {
        // 2000 rounds in 0.2 s: the experiment's rate, not the run's
        assert_eq!(finished_text("ok", 2000, 0.2), "10.0k rounds/s, 0.20 s  ok");
        assert_eq!(finished_text("stopped", 0, 0.0), "stopped");
        assert_eq!(seconds_text(187.4), "3m07s");
    }

    #[test]
    fn a_bar_clock_starts_at_the_first_round() {
        let bars = Bars::new(&["a".into(), "b".into()], 100, true);
        assert!(bars.started[1].get().is_none());
        bars.set(1, 5);
        let t = *bars.started[1].get().unwrap();
        bars.set(1, 6);
        assert_eq!(*bars.started[1].get().unwrap(), t, "set once");
        assert!(bars.started[0].get().is_none());
        assert_eq!(bars.bars[1].position(), 6);
    }
}
