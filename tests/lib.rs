//! Shared test support lives in `api/helpers.rs`; this crate hosts the test binaries and the
//! paths the out-of-process tests (browser, Schemathesis) share.

use std::path::{Path, PathBuf};

/// The workspace root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace root")
        .to_path_buf()
}

/// Cargo's target folder (`CARGO_TARGET_DIR`, relative to the workspace root, or `target`):
/// where the tests leave screenshots, reports and the Schemathesis virtualenv.
pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map(|p| {
            if p.is_absolute() {
                p
            } else {
                repo_root().join(p)
            }
        })
        .unwrap_or_else(|| repo_root().join("target"))
}
