//! Rules of the library's layering that a build does not check (docs/architecture.md): the
//! library (`src/` outside `src/cli/` and `src/main.rs`) names no command-line parser and
//! prints nothing to stderr, so that a program that embeds it (the Python package, a user's
//! tool) gets neither clap's types nor text it did not ask for; the library reports notes
//! through the `log` facade. The scan reads the sources as text, comments left out; a rule
//! broken on purpose (a `use clap::ValueEnum;` in `src/engine/backend.rs`) fails it.

use std::path::{Path, PathBuf};

/// Every `.rs` file under `dir`, recursively, in a stable order.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let p = entry.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e == "rs") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The library's files: `src/` without the command line.
fn library_files() -> Vec<PathBuf> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    rust_files(&src)
        .into_iter()
        .filter(|p| !p.starts_with(src.join("cli")) && *p != src.join("main.rs"))
        .collect()
}

/// The places in `text` (line numbers from 1) where `needle` stands outside a `//` comment.
fn code_hits(text: &str, needle: &str) -> Vec<usize> {
    text.lines()
        .enumerate()
        .filter(|(_, line)| {
            let code = line.split("//").next().unwrap_or("");
            code.contains(needle)
        })
        .map(|(i, _)| i + 1)
        .collect()
}

/// `file:line` for every hit of any of `needles` in the library.
fn library_hits(needles: &[&str]) -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut hits = Vec::new();
    for p in library_files() {
        let text = std::fs::read_to_string(&p).unwrap();
        for needle in needles {
            for line in code_hits(&text, needle) {
                hits.push(format!(
                    "{}:{line} ({needle})",
                    p.strip_prefix(root).unwrap().display()
                ));
            }
        }
    }
    hits
}

#[test]
fn the_library_names_no_command_line_parser() {
    let files = library_files();
    assert!(files.len() > 50, "the scan found {} files", files.len());
    let hits = library_hits(&["clap::", "clap ", "ValueEnum"]);
    assert!(
        hits.is_empty(),
        "the library uses clap (give the type FromStr, mirror it in src/cli/choices.rs): {hits:?}"
    );
}

#[test]
fn the_library_prints_nothing_to_stderr() {
    let hits = library_hits(&["eprintln!", "eprint!", "std::io::stderr"]);
    assert!(
        hits.is_empty(),
        "the library writes to stderr (report through log::info!/warn!): {hits:?}"
    );
}

/// The scan itself sees what it looks for: a line of code counts, a comment does not.
#[test]
fn the_scan_tells_code_from_comments() {
    let text =
        "use clap::ValueEnum;\n// clap::Parser in a comment\nlet x = 1; // eprintln!(\"\")\n";
    assert_eq!(code_hits(text, "clap::"), vec![1]);
    assert_eq!(code_hits(text, "eprintln!"), Vec::<usize>::new());
}
