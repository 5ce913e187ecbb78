//! Helpers for the system tests: find the workspace's real binaries and run them from the
//! repository root, as an operator would.
//!
//! The binaries are built by `cargo build --workspace --bins`, in the test's profile (scripts/test
//! builds and tests in release: `cargo build --release` before `cargo test --release`); a test
//! that cannot find one fails with that instruction rather than building it behind cargo's back.
#![warn(missing_docs)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod ipc;
mod process;
mod set;

pub use ipc::keep_all_subscriber;
pub use process::{Proc, test_cell_file};
pub use set::{
    FullSetLock, SET_BINARIES, STUCK_LIMIT, SupervisedSet, full_set_lock, pid_alive,
    release_bin_dir,
};

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The path of a workspace binary built in the same profile as this test.
///
/// # Panics
/// When the binary has not been built: the message says how to build it.
pub fn binary(name: &str) -> PathBuf {
    // A test runs as target/<profile>/deps/<test>-<hash>; the binaries sit in target/<profile>.
    let exe = std::env::current_exe().unwrap_or_default();
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let path = profile_dir.join(name);
    assert!(
        path.is_file(),
        "{} is not built: run `cargo build --workspace --bins` in the test's profile first \
         (scripts/test builds with --release)",
        path.display()
    );
    path
}

/// Run a workspace binary from the repository root with these arguments.
///
/// # Panics
/// When the binary is missing or cannot be started.
pub fn run(name: &str, args: &[&str]) -> Output {
    let out = Command::new(binary(name))
        .current_dir(repo_root())
        .args(args)
        .output();
    match out {
        Ok(out) => out,
        Err(e) => panic!("cannot start {name}: {e}"),
    }
}

/// The JSON a successful run printed.
///
/// # Panics
/// When the run failed or printed something else.
pub fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    match serde_json::from_slice(&out.stdout) {
        Ok(v) => v,
        Err(e) => panic!("not JSON ({e}): {}", String::from_utf8_lossy(&out.stdout)),
    }
}
