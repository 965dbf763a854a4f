//! The report of a sweep folder: `frontier.svg` (bits needed to reach the
//! target residual against the residual reached, one marker per
//! configuration and experiment, aggregated over seeds) and one
//! self-contained `index.html` linking every run's own page.
//!
//! `view` is what the sweep hands over, `frontier` groups it over seeds and
//! draws the plot, `page` writes the HTML.

mod frontier;
mod page;
mod view;

use frontier::frontier;
use page::page;
pub use view::{KeyView, PointState, PointView, SweepView};

use crate::output::write_atomic;
use anyhow::Result;
use std::path::{Path, PathBuf};

/// The frontier plot, in the sweep folder.
pub const FRONTIER: &str = "frontier.svg";

/// Writes `frontier.svg` and `index.html` into the sweep folder `dir`;
/// returns their paths.
pub fn write(dir: &Path, view: &SweepView) -> Result<Vec<PathBuf>> {
    let svg = frontier(view)?;
    let f = dir.join(FRONTIER);
    write_atomic(&f, svg.as_bytes())?;
    let i = dir.join(super::INDEX);
    write_atomic(&i, page(view, &svg).as_bytes())?;
    Ok(vec![f, i])
}

#[cfg(test)]
mod fixtures;
