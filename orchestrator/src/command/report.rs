//! `cpsgd report`: redraw a run folder's plots and page from its files.

use crate::failure::{CmdResult, Failure};
use std::path::Path;

pub fn report(dir: &Path) -> CmdResult {
    // a folder that is not a run is bad input; failing to write is a failure
    let run = crate::report::load(dir).map_err(Failure::Usage)?;
    let written = crate::report::write(dir, &run).map_err(|e| {
        Failure::Run(e.context(format!("cannot write the report of {}", dir.display())))
    })?;
    if let Some(index) = written.last() {
        say!("{}", index.display());
    }
    Ok(())
}
