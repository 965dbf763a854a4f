//! cpsgd's integration tests: the real binaries, real processes, real files.

mod cli;
mod processes;
mod report;
mod support;
