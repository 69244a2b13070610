//! Rules of the library's layering that a build does not check (docs/architecture.md): the
//! library (`src/` outside `src/cli/` and `src/main.rs`) names no command-line parser and
//! prints nothing to stderr, so that a program that embeds it (the Python package, a user's
//! tool) gets neither clap's types nor text it did not ask for (the library reports notes
//! through the `log` facade); and its top-level modules import each other in no circle. The scan reads the sources as text, comments
//! and test modules left out; a rule broken on purpose (a `use clap::ValueEnum;` in
//! `src/engine/backend.rs`, a `use crate::steer` in `src/swarm/`) fails it.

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
    assert_library_avoids(
        &["clap::", "clap ", "ValueEnum"],
        "the library uses clap (give the type FromStr and Choice; src/cli/choices.rs parses it)",
    );
}

#[test]
fn the_library_prints_nothing_to_stderr() {
    assert_library_avoids(
        &["eprintln!", "eprint!", "std::io::stderr"],
        "the library writes to stderr (report through log::info!/warn!)",
    );
}

/// Fails, saying `why` and where, when a line of library code holds one of `patterns`.
fn assert_library_avoids(patterns: &[&str], why: &str) {
    let hits = library_hits(patterns);
    assert!(hits.is_empty(), "{why}: {hits:?}");
}

/// The scan itself sees what it looks for: a line of code counts, a comment does not.
#[test]
fn the_scan_tells_code_from_comments() {
    let text =
        "use clap::ValueEnum;\n// clap::Parser in a comment\nlet x = 1; // eprintln!(\"\")\n";
    assert_eq!(code_hits(text, "clap::"), vec![1]);
    assert_eq!(code_hits(text, "eprintln!"), Vec::<usize>::new());
}

/// The text of `file` that the library builds into itself: its test module (the file's last
/// item by the house's layout, `#[cfg(test)] mod ...`) and `//` comments left out.
fn library_text(file: &Path) -> String {
    let text = std::fs::read_to_string(file).unwrap();
    let mut out = String::new();
    let mut test_attribute = false;
    for line in text.lines() {
        let t = line.trim_start();
        if test_attribute && t.starts_with("mod ") {
            break;
        }
        test_attribute = t == "#[cfg(test)]" || (test_attribute && t.starts_with("#["));
        out.push_str(line.split("//").next().unwrap_or(""));
        out.push('\n');
    }
    out
}

/// Which top-level module of the library each imports (`crate::X` in its library text).
fn module_imports() -> std::collections::BTreeMap<String, std::collections::BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut graph = std::collections::BTreeMap::<String, std::collections::BTreeSet<String>>::new();
    for p in library_files() {
        let rel = p.strip_prefix(&src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let top = top.trim_end_matches(".rs").to_string();
        // A module's tests in a file of their own (`#[cfg(test)] mod tests;`) are not the
        // library, as an inline test module is not.
        if top == "lib" || p.file_name().is_some_and(|n| n == "tests.rs") {
            continue;
        }
        let text = library_text(&p);
        let uses = graph.entry(top.clone()).or_default();
        for (i, _) in text.match_indices("crate::") {
            let name: String = text[i + 7..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() && name != top {
                uses.insert(name);
            }
        }
    }
    graph
}

/// The pairs of modules that reach each other through imports, each once, in order.
fn circles(
    graph: &std::collections::BTreeMap<String, std::collections::BTreeSet<String>>,
) -> Vec<(String, String)> {
    let reach = |from: &str| {
        let mut seen = std::collections::BTreeSet::new();
        let mut stack = vec![from.to_string()];
        while let Some(m) = stack.pop() {
            for n in graph.get(&m).into_iter().flatten() {
                if seen.insert(n.clone()) {
                    stack.push(n.clone());
                }
            }
        }
        seen
    };
    let mut out = Vec::new();
    for a in graph.keys() {
        for b in reach(a) {
            if *a < b && reach(&b).contains(a) {
                out.push((a.clone(), b));
            }
        }
    }
    out
}

#[test]
fn the_library_modules_import_each_other_in_no_circle() {
    let graph = module_imports();
    assert!(graph.len() > 10, "{graph:?}");
    // Scenes and rig files share one TOML reader (`io::toml_input`), below both: a scene's
    // steering section reads a calibration with vision's reader, and nothing comes back.
    assert!(
        graph["scene"].contains("vision") && graph["vision"].contains("io"),
        "{graph:?}"
    );
    let found = circles(&graph);
    assert!(
        found.is_empty(),
        "import circles among the library's modules (move the shared piece down a layer): \
         {found:?}; imports: {graph:?}"
    );
}

/// The circle finder sees a circle through a third module, and none in a chain.
#[test]
fn the_circle_finder_sees_circles_and_only_those() {
    let g = |edges: &[(&str, &str)]| {
        let mut graph =
            std::collections::BTreeMap::<String, std::collections::BTreeSet<String>>::new();
        for (a, b) in edges {
            graph
                .entry(a.to_string())
                .or_default()
                .insert(b.to_string());
            graph.entry(b.to_string()).or_default();
        }
        graph
    };
    assert!(circles(&g(&[("a", "b"), ("b", "c")])).is_empty());
    let found = circles(&g(&[("a", "b"), ("b", "c"), ("c", "a")]));
    assert_eq!(found.len(), 3, "{found:?}");
    let text = "#[cfg(test)]\nmod tests {\n use crate::steer;\n}\n";
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("x.rs");
    std::fs::write(&file, format!("use crate::physics; // crate::gpu\n{text}")).unwrap();
    assert_eq!(library_text(&file).matches("crate::").count(), 1);
}

/// The workgroup size is written once (`gpu::shared::GROUP`, given to the shaders as
/// `WORKGROUP`): no shader spells it, or its last index, as a literal.
#[test]
fn the_shaders_name_the_workgroup_size_and_never_spell_it() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut found = Vec::new();
    let mut files = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_none_or(|e| e != "wgsl") {
            continue;
        }
        files += 1;
        let text = std::fs::read_to_string(&p).unwrap();
        for (i, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            let mut words = code.split(|c: char| !c.is_ascii_alphanumeric() && c != '_');
            let sized = code.contains("workgroup_size");
            if words.any(|w| w == "64u" || w == "63u" || (sized && w == "64")) {
                found.push(format!(
                    "{}:{}",
                    p.file_name().unwrap().to_string_lossy(),
                    i + 1
                ));
            }
        }
    }
    assert!(files >= 4, "{files} shaders");
    assert!(
        found.is_empty(),
        "the workgroup size spelt out at {found:?}"
    );
}

/// The layer of each top-level library module (docs/architecture.md, "The layers"): a module
/// may import its own layer and those below. The swarm's model and f64 step (`swarm`) and the
/// f64 point evaluator (`eval`) stand on the reference alone, so the engines build on them; the
/// scene assembles every application's specification, so it stands above the applications it
/// feeds and below the sweeps that vary it.
const LAYERS: [(&str, u8); 18] = [
    ("physics", 0),
    ("rng", 0),
    ("choice", 0),
    ("grid", 0),
    ("analysis", 0),
    ("io", 1),
    ("eval", 1),
    ("swarm", 1),
    ("gpu", 2),
    ("engine", 2),
    ("fieldmap", 3),
    ("steer", 3),
    ("vision", 3),
    ("figures", 3),
    ("plot", 3),
    ("output", 3),
    ("scene", 4),
    ("sweep", 5),
];

#[test]
fn the_library_modules_import_no_module_of_a_layer_above() {
    let graph = module_imports();
    let layer = |m: &str| {
        LAYERS
            .iter()
            .find(|(n, _)| *n == m)
            .map(|(_, l)| *l)
            .unwrap_or_else(|| panic!("module {m} has no layer in LAYERS (docs/architecture.md)"))
    };
    let mut upward = Vec::new();
    for (from, tos) in &graph {
        for to in tos {
            if layer(to) > layer(from) {
                upward.push((from.as_str(), to.as_str()));
            }
        }
    }
    assert!(
        upward.is_empty(),
        "imports of a module a layer above (move the shared piece down): {upward:?}"
    );
}

/// Every Rust source of the repository: the library and the CLI, the tests, the benches and
/// the Python binding.
fn repository_sources() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    ["src", "tests", "benches", "python/src"]
        .iter()
        .flat_map(|d| rust_files(&root.join(d)))
        .collect()
}

/// The lines of the files among `files` longer than `limit` lines.
fn files_over(files: &[PathBuf], limit: usize) -> Vec<(String, usize)> {
    files
        .iter()
        .filter_map(|p| {
            let n = std::fs::read_to_string(p).unwrap().lines().count();
            (n > limit).then(|| (p.display().to_string(), n))
        })
        .collect()
}

/// No source file above 600 lines (docs/architecture.md, "House rules"); functions are
/// bounded by clippy's `too_many_lines`, which no source may turn off.
#[test]
fn no_source_file_is_above_600_lines_and_no_function_is_exempt_from_100() {
    let files = repository_sources();
    assert!(files.len() > 100, "{} sources", files.len());
    let long = files_over(&files, 600);
    assert!(long.is_empty(), "files above 600 lines: {long:?}");
    let exempt: Vec<String> = files
        .iter()
        .filter(|p| !p.ends_with("library_rules.rs"))
        .flat_map(|p| {
            let text = std::fs::read_to_string(p).unwrap();
            code_hits(&text, "too_many_lines")
                .into_iter()
                .map(|l| format!("{}:{l}", p.display()))
                .collect::<Vec<_>>()
        })
        .collect();
    assert!(exempt.is_empty(), "too_many_lines turned off at {exempt:?}");
}

#[test]
fn the_file_size_rule_sees_a_long_file() {
    let dir = tempfile::tempdir().unwrap();
    let (short, long) = (dir.path().join("short.rs"), dir.path().join("long.rs"));
    std::fs::write(&short, "fn a() {}\n".repeat(600)).unwrap();
    std::fs::write(&long, "fn a() {}\n".repeat(601)).unwrap();
    let over = files_over(&[short, long.clone()], 600);
    assert_eq!(over, vec![(long.display().to_string(), 601)]);
}
