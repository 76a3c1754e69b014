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

/// Every `.rs` file under `dir`, recursively.
fn rust_files(dir: &std::path::Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("a source folder") {
        let path = entry.expect("a folder entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// A file's text up to its test module (tests may build any device).
fn code_of(path: &std::path::Path) -> String {
    let text = std::fs::read_to_string(path).expect("a source file");
    match text.find("#[cfg(test)]\nmod tests") {
        Some(at) => text[..at].to_owned(),
        None => text,
    }
}

#[test]
fn the_runtime_names_no_device_model() {
    let mut files = Vec::new();
    rust_files(&src("control").join("runtime"), &mut files);
    assert!(files.len() >= 8, "{files:?}");
    // What differs between devices is in `actuation.rs` and the device description.
    let model_names = [
        "assiston",
        "AssistOn",
        "DeviceModel",
        "oc5",
        "Oc5",
        "rrp3",
        "Rrp3",
    ];
    for file in &files {
        let code = code_of(file);
        for line in code.lines().filter(|l| !l.trim_start().starts_with("//")) {
            for name in model_names {
                assert!(
                    !line.contains(name),
                    "{} names a device model ({name}): {line}",
                    file.display()
                );
            }
        }
    }
}

#[test]
fn no_runtime_file_is_over_600_lines() {
    let mut files = Vec::new();
    rust_files(&src("control").join("runtime"), &mut files);
    for file in &files {
        let lines = std::fs::read_to_string(file).unwrap().lines().count();
        assert!(lines <= 600, "{} has {lines} lines", file.display());
    }
}

#[test]
fn the_kinematics_crate_depends_on_no_other_exoarm_crate() {
    let manifest =
        std::fs::read_to_string(repo_root().join("control/kinematics/Cargo.toml")).unwrap();
    let dependencies = manifest
        .split("[dependencies]")
        .nth(1)
        .map(|d| d.split("\n[").next().unwrap_or(""))
        .unwrap_or("");
    assert!(
        !dependencies.contains("exoarm"),
        "kinematics depends on: {dependencies}"
    );
}
