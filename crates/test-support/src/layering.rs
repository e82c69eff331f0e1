//! The one-way layering of a crate's rooms (its top-level modules, `docs/crates.md`), read
//! from the sources: a room may use only rooms of a lower layer and its own. Every `crate::`
//! path counts (`use`, a path in code, an intra-doc link), also inside `use crate::{a, b}`.

use std::path::{Path, PathBuf};

/// The result of [`check`]: the files read and the backward edges found.
#[derive(Debug, Default)]
pub struct Layering {
    /// Source files read (those of a listed room).
    pub checked: usize,
    /// One line per backward edge: `file:line: room uses crate::other`.
    pub violations: Vec<String>,
}

/// Reads every `.rs` file under `src` and checks it against `layers` (rooms from the bottom
/// up; a room may use the rooms of the layers before its own). The room of a file is its first
/// path component under `src` (`error.rs` and `error/` are both room `error`); files of no
/// listed room (`lib.rs`) are skipped. Panics on an unreadable tree (a test helper).
pub fn check(src: &Path, layers: &[&[&str]]) -> Layering {
    let layer = |room: &str| layers.iter().position(|l| l.contains(&room));
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files.sort();
    let mut out = Layering::default();
    for f in &files {
        let rel = f.strip_prefix(src).expect("under src");
        let room = rel
            .components()
            .next()
            .expect("a file name")
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        let Some(own) = layer(&room) else {
            continue;
        };
        out.checked += 1;
        let text = std::fs::read_to_string(f).expect("a readable source file");
        for (i, line) in text.lines().enumerate() {
            for used in crate_paths(line) {
                if let Some(l) = layer(&used) {
                    if l > own || (l == own && used != room) {
                        out.violations.push(format!(
                            "{}:{}: {room} uses crate::{used}",
                            rel.display(),
                            i + 1
                        ));
                    }
                }
            }
        }
    }
    out
}

/// The first segment of every `crate::` path of `line`; for `crate::{a, b::c}`, each
/// top-level name of the group (`a`, `b`).
fn crate_paths(line: &str) -> Vec<String> {
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    let mut out = Vec::new();
    let mut rest = line;
    while let Some(k) = rest.find("crate::") {
        rest = &rest[k + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 0usize;
            let mut start = true;
            for (j, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => start = true,
                    c if start && !c.is_whitespace() => {
                        start = false;
                        let name = ident(&group[j..]);
                        if !name.is_empty() {
                            out.push(name);
                        }
                    }
                    _ => {}
                }
            }
        } else {
            let name = ident(rest);
            if !name.is_empty() {
                out.push(name);
            }
        }
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("a readable directory") {
        let p = e.expect("a directory entry").path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_and_groups_are_read() {
        assert_eq!(crate_paths("use crate::io::run::RunDir;"), ["io"]);
        assert_eq!(
            crate_paths("use crate::{error::Error, sim::{human, control_loop}};"),
            ["error", "sim"]
        );
        assert_eq!(
            crate_paths("/// [`x`](crate::a::X) and crate::b"),
            ["a", "b"]
        );
        assert!(crate_paths("use super::x;").is_empty());
    }

    #[test]
    fn a_cycle_through_an_error_file_is_a_backward_edge() {
        let dir = tempfile::tempdir().unwrap();
        let src = dir.path();
        std::fs::create_dir(src.join("sim")).unwrap();
        std::fs::write(src.join("lib.rs"), "pub mod error; pub mod sim;").unwrap();
        std::fs::write(src.join("error.rs"), "use crate::sim::SimError;").unwrap();
        std::fs::write(src.join("sim/mod.rs"), "use crate::error::Error;").unwrap();
        let below: &[&[&str]] = &[&["error"], &["sim"]];
        let r = check(src, below);
        assert_eq!(r.checked, 2);
        assert_eq!(r.violations, ["error.rs:1: error uses crate::sim"]);
        let above: &[&[&str]] = &[&["sim"], &["error"]];
        assert_eq!(
            check(src, above).violations,
            ["sim/mod.rs:1: sim uses crate::error"]
        );
    }
}
