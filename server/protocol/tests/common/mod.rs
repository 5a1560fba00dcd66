//! Files the Rust side writes for the Python side, compared with the committed copies.

use std::path::{Path, PathBuf};

/// The repository's root.
pub fn repo_root() -> PathBuf {
    // At run time: cargo sets it for the test, while the value compiled in may name another
    // checkout whose build this binary is (CI's clone shares the target dir).
    PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into()))
        .join("../..")
}

/// Checks that the committed file at `path` (relative to the repository's root) holds
/// exactly `bytes`; with `UPDATE_VECTORS=1` in the environment it writes them instead. The
/// files are committed so that a change of the wire shows up as a failing test and a diff,
/// never as a silent rewrite.
pub fn check_committed(path: &str, bytes: &[u8]) {
    let full = repo_root().join(path);
    if std::env::var_os("UPDATE_VECTORS").is_some_and(|v| v == "1") {
        if let Some(dir) = Path::new(&full).parent() {
            std::fs::create_dir_all(dir).expect("create the folder");
        }
        std::fs::write(&full, bytes).expect("write the file");
        return;
    }
    let committed = std::fs::read(&full).unwrap_or_else(|e| panic!("{path}: {e}; `make vectors` writes it"));
    assert!(
        committed == bytes,
        "{path} differs from what the Rust side writes now. If the wire change is intended, \
         run `make vectors` (UPDATE_VECTORS=1) and commit the files with the change."
    );
}
