//! Removing a run's files: its shared memory and iceoryx2 files, those
//! of runs whose orchestrator died, and the permissions a run's files
//! get.

pub use crate::transport::cleanup::{
    files_of, left_by_design, pid_alive, remove_run, remove_run_before_exit, restrict_permissions,
    run_prefixes,
};
