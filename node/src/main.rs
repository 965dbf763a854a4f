//! `cpsgd-node`: one agent of a cpsgd run, started by the orchestrator.

fn main() -> std::process::ExitCode {
    node::run_agent(std::env::args_os())
}
