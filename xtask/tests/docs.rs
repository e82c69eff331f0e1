//! Issue 25, section 4: the notes stay a map. Every `docs/*.md` is the target of a Markdown link
//! from the README or another note, every relative link points at a file that exists, and every
//! type-like name a note quotes (`ControlLoop`, `experiment::sim::Human`'s `Human` when it has
//! two or more capitals) still occurs in the workspace's sources (Rust, Python, URDF, TOML).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Component, Path, PathBuf};

/// Names a note may quote that the workspace does not define: other projects' and a template.
const EXTERNAL: &[(&str, &str)] = &[
    ("PanicException", "pyo3's pyo3_runtime.PanicException"),
    ("KeyError", "Python's KeyError"),
    (
        "ModelRecordV",
        "the template ModelRecordV<n> of model-files.md",
    ),
    (
        "RShoulderYawLink",
        "a link of example-robot-data's romeo_small URDF",
    ),
];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn normalize(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            c => out.push(c),
        }
    }
    out
}

/// The notes: `docs/*.md` (not the generated tables below `docs/`), and the README.
fn notes() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .map(|p| PathBuf::from("docs").join(p.file_name().unwrap()))
        .collect();
    v.sort();
    v
}

/// The targets of `](target)` links in `text`, without anchors; web links left out.
fn links(text: &str) -> Vec<&str> {
    text.match_indices("](")
        .filter_map(|(i, _)| {
            let rest = &text[i + 2..];
            let end = rest.find([')', ' ', '\n'])?;
            let target = rest[..end].split('#').next().unwrap_or("");
            let web = target.contains("://") || target.starts_with("mailto:");
            (!target.is_empty() && !web).then_some(target)
        })
        .collect()
}

/// The spans between backticks, single-line (an unclosed last one left out).
fn code_spans(text: &str) -> Vec<&str> {
    let parts: Vec<&str> = text.split('`').collect();
    let closed = parts.len().saturating_sub(1);
    parts[..closed]
        .iter()
        .skip(1)
        .step_by(2)
        .copied()
        .filter(|s| !s.contains('\n'))
        .collect()
}

fn words(s: &str) -> impl Iterator<Item = &str> {
    s.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .filter(|w| !w.is_empty())
}

/// A word with a capital first and another capital after a lower-case letter: `ControlLoop`,
/// `RobotDescription` (not `Trial`, `RMS` or `W_out`).
fn type_like(w: &str) -> bool {
    let b = w.as_bytes();
    b[0].is_ascii_uppercase()
        && b.windows(2)
            .any(|p| p[0].is_ascii_lowercase() && p[1].is_ascii_uppercase())
        && w.chars().all(|c| c.is_ascii_alphanumeric())
}

fn source_words() -> BTreeSet<String> {
    fn walk(dir: &Path, out: &mut BTreeSet<String>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().to_string();
            if p.is_dir() {
                if !(name == "target" || name.starts_with('.')) {
                    walk(&p, out);
                }
            } else if ["rs", "py", "pyi", "urdf", "toml"]
                .iter()
                .any(|x| p.extension().is_some_and(|e| e == *x))
            {
                let text = std::fs::read_to_string(&p).unwrap();
                out.extend(words(&text).map(str::to_string));
            }
        }
    }
    let mut out = BTreeSet::new();
    for d in ["crates", "xtask", "python"] {
        walk(&root().join(d), &mut out);
    }
    out
}

#[test]
fn every_note_is_linked_and_every_link_resolves() {
    let mut sources: Vec<PathBuf> = notes();
    sources.push("README.md".into());
    let mut linked: BTreeMap<PathBuf, Vec<PathBuf>> = BTreeMap::new();
    let mut dangling = Vec::new();
    for from in &sources {
        let text = std::fs::read_to_string(root().join(from)).unwrap();
        let dir = from.parent().unwrap_or(Path::new(""));
        for t in links(&text) {
            let target = normalize(&dir.join(t));
            if !root().join(&target).exists() {
                dangling.push(format!("{}: ({t})", from.display()));
            }
            linked.entry(target).or_default().push(from.clone());
        }
    }
    let unlinked: Vec<String> = notes()
        .into_iter()
        .filter(|n| linked.get(n).is_none_or(|f| f.iter().all(|f| f == n)))
        .map(|n| n.display().to_string())
        .collect();
    assert!(
        unlinked.is_empty(),
        "notes no other note or the README links to: {unlinked:?}"
    );
    assert!(dangling.is_empty(), "links to no file: {dangling:?}");
}

#[test]
fn every_type_a_note_names_exists() {
    let known = source_words();
    let mut missing = Vec::new();
    let mut sources: Vec<PathBuf> = notes();
    sources.push("README.md".into());
    for from in &sources {
        let text = std::fs::read_to_string(root().join(from)).unwrap();
        for span in code_spans(&text) {
            for w in words(span).filter(|w| type_like(w)) {
                if !known.contains(w) && !EXTERNAL.iter().any(|(n, _)| n == &w) {
                    missing.push(format!("{}: `{w}`", from.display()));
                }
            }
        }
    }
    missing.sort();
    missing.dedup();
    assert!(
        missing.is_empty(),
        "names no source defines or uses any more: {missing:?}"
    );
}

#[test]
fn the_checks_see_what_they_look_for() {
    assert_eq!(
        links("see [a](a.md#x), [w](https://x.org) and [b](../b.md)"),
        ["a.md", "../b.md"]
    );
    assert_eq!(code_spans("a `X` b `Y::Zz`\n`c"), ["X", "Y::Zz"]);
    assert!(type_like("ControlLoop") && type_like("TrialSpec"));
    assert!(!type_like("Trial") && !type_like("RMS") && !type_like("W_out"));
    assert_eq!(
        normalize(Path::new("docs/../README.md")),
        PathBuf::from("README.md")
    );
}
