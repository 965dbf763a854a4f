//! Lines for whoever reads stdout. A reader that went away (`cpsgd check
//! | head -1`) is not a failure: a command's result is its files and its
//! exit status, so printing stops quietly and the command goes on.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

static WARNED: AtomicBool = AtomicBool::new(false);

/// Prints one line to stdout, like `println!`, without panicking when
/// stdout is closed or full.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::say::line(format_args!($($arg)*))
    };
}

pub fn line(args: std::fmt::Arguments<'_>) {
    let mut out = std::io::stdout().lock();
    let result = out
        .write_fmt(args)
        .and_then(|()| out.write_all(b"\n"))
        .and_then(|()| out.flush());
    if let Err(e) = result {
        let gone = e.kind() == std::io::ErrorKind::BrokenPipe;
        if !gone && !WARNED.swap(true, Ordering::Relaxed) {
            tracing::warn!("cannot write to stdout: {e}");
        }
    }
}
