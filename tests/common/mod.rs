//! Helpers shared by the integration tests.

use std::path::PathBuf;

/// A fresh, empty temporary directory for one test (named after the test process and
/// `name`, so that parallel tests and test binaries never share one).
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("limen-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
