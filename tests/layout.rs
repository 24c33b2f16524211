//! The workspace's structure rules (issues #17 and #26, docs/design.md "Source
//! layout"): every source file under `crates/*/src` is at most 600 lines, no
//! function in it is longer than 150 lines, and it opens with a doc line
//! saying what it holds; docs/design.md lists every one of them.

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

/// The most lines a source file may have.
const MAX_FILE_LINES: usize = 600;
/// The most lines a function may have, its signature and closing brace
/// included.
const MAX_FN_LINES: usize = 150;

/// The functions of `text` longer than [`MAX_FN_LINES`]: (name, first line,
/// lines). A function is a line `[pub[(…)]] [const] fn name…` whose body
/// opens at the end of a line and closes with `}` at the indentation the
/// `fn` line has (rustfmt's layout).
fn long_functions(text: &str) -> Vec<(String, usize, usize)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = vec![];
    for (i, l) in lines.iter().enumerate() {
        let t = l.trim_start();
        let indent = l.len() - t.len();
        let t = t.strip_prefix("pub").map_or(t, |r| {
            let r = r.trim_start();
            match r.strip_prefix('(') {
                Some(r) => r.split_once(')').map_or(r, |(_, rest)| rest).trim_start(),
                None => r,
            }
        });
        let t = t.strip_prefix("const ").unwrap_or(t);
        let Some(rest) = t.strip_prefix("fn ") else {
            continue;
        };
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        // The line that opens the body (a declaration ends with `;` first).
        let Some(open) = (i..lines.len()).find(|&j| {
            let e = lines[j].trim_end();
            e.ends_with('{') || e.ends_with(';')
        }) else {
            continue;
        };
        if lines[open].trim_end().ends_with(';') {
            continue;
        }
        let close = (open + 1..lines.len()).find(|&j| {
            let e = lines[j];
            e.get(..indent).is_some_and(|h| h.trim().is_empty())
                && e.get(indent..).is_some_and(|r| r.starts_with('}'))
        });
        if let Some(c) = close {
            if c - i + 1 > MAX_FN_LINES {
                out.push((name, i + 1, c - i + 1));
            }
        }
    }
    out
}

#[test]
fn the_function_rule_sees_a_long_function_and_ignores_declarations() {
    let body = "    let x = 1;\n".repeat(MAX_FN_LINES);
    let text =
        format!("pub(crate) fn long(a: u8) -> u8 {{\n{body}}}\nfn short() {{}}\n    fn decl();\n");
    assert_eq!(
        long_functions(&text),
        [("long".to_string(), 1, MAX_FN_LINES + 2)]
    );
    let text = format!(
        "impl X {{\n    fn ok() {{\n{}    }}\n}}\n",
        "        x;\n".repeat(10)
    );
    assert!(long_functions(&text).is_empty());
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
        if lines > MAX_FILE_LINES {
            problems.push(format!("{rel}: {lines} lines (at most {MAX_FILE_LINES})"));
        }
        for (name, line, len) in long_functions(&text) {
            problems.push(format!(
                "{rel}:{line}: fn {name} is {len} lines (at most {MAX_FN_LINES})"
            ));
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
