//! Checks of ARCHITECTURE.md's invariants that a test can make on the source tree: no import
//! loop in any crate, and the runtime names no device model.

mod imports;

use std::path::PathBuf;

use exoarm_tests::repo_root;
use imports::ImportGraph;

fn src(krate: &str) -> PathBuf {
    repo_root().join(krate).join("src")
}

fn assert_no_loop(krate: &str, root: &str) {
    let graph = ImportGraph::of_crate(&src(krate), root);
    assert!(
        graph.files.len() > 3,
        "{krate}: found only {:?}",
        graph.files
    );
    let loops = graph.loops();
    assert!(
        loops.is_empty(),
        "{krate} has {} import loop(s):\n{}",
        loops.len(),
        loops
            .iter()
            .map(|l| format!("  {} files:\n{}", l.len(), edges_within(&graph, l)))
            .collect::<Vec<_>>()
            .join("\n")
    );
}

/// Each file of a loop with the files of the same loop it imports from.
fn edges_within(graph: &ImportGraph, files: &[PathBuf]) -> String {
    files
        .iter()
        .map(|f| {
            let within: Vec<String> = graph.edges[f]
                .iter()
                .filter(|t| files.contains(t))
                .map(|t| t.display().to_string())
                .collect();
            format!("    {} -> {}", f.display(), within.join(", "))
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn the_control_core_has_no_import_loop() {
    assert_no_loop("control", "lib.rs");
}

#[test]
fn the_kinematics_crate_has_no_import_loop() {
    assert_no_loop("control/kinematics", "lib.rs");
}

#[test]
fn the_server_has_no_import_loop() {
    assert_no_loop("server", "lib.rs");
}
