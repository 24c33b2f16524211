//! The workspace's structure rules (issue #17, docs/design.md "Source layout"):
//! every source file under `crates/*/src` is at most 700 lines and opens with a
//! doc line saying what it holds; docs/design.md lists every one of them.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")).to_path_buf()
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn every_source_file_is_short_documented_and_listed() {
    let crates = root().join("crates");
    let design = std::fs::read_to_string(root().join("docs/design.md")).unwrap();
    let mut files = vec![];
    for c in std::fs::read_dir(&crates).unwrap() {
        let src = c.unwrap().path().join("src");
        if src.is_dir() {
            rust_files(&src, &mut files);
        }
    }
    assert!(files.len() > 50, "found {} files", files.len());
    let mut problems = vec![];
    for f in &files {
        let rel = f
            .strip_prefix(&crates)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        let text = std::fs::read_to_string(f).unwrap();
        let lines = text.lines().count();
        if lines > 700 {
            problems.push(format!("{rel}: {lines} lines (at most 700)"));
        }
        if !text.starts_with("//!") {
            problems.push(format!("{rel}: does not open with a `//!` doc line"));
        }
        if !design.contains(&format!("`{rel}`")) {
            problems.push(format!(
                "{rel}: not listed in docs/design.md, Source layout"
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
