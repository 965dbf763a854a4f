//! The config's tests, by section.

mod algorithms;
mod claims;
mod dynamics;
mod files;
mod graph;
mod keys;
mod mutations;
mod network;
mod optimum;

use super::*;
use crate::schedule::Schedule;

fn err_of(text: &str) -> String {
    match Config::parse(text).and_then(Plan::resolve) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

/// A small valid config the tests edit.
pub(super) const BASE: &str = r#"
rounds = 10
seed = 1
[problem]
kind = "logistic-nonconvex"
[graph]
kind = "ring"
agents = 4
[[experiment]]
name = "a"
algorithm = "dsgd"
eta = 0.1
"#;
