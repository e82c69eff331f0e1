//! The rooms of the crate depend one way (`docs/crates.md`): a module may use only rooms of a
//! lower layer, its own room, and the crate-wide `error` and `paper`. Read from the sources, so
//! a backward edge fails the suite.
use std::path::Path;

/// Rooms from the bottom up; a room may use the rooms before it.
const LAYERS: [&[&str]; 8] = [
    &["io"],
    &["analysis", "plot"],
    &["data"],
    &["sim"],
    &["observer"],
    &["jobs"],
    &["studies"],
    &["sweep"],
];

fn layer(room: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&room))
}

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn rooms_depend_one_way() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut violations = Vec::new();
    let mut checked = 0;
    for f in &files {
        let rel = f.strip_prefix(&src).unwrap();
        let room = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        let Some(own) = layer(&room) else {
            continue; // lib.rs, error.rs, paper.rs: the crate-wide roots
        };
        checked += 1;
        let text = std::fs::read_to_string(f).unwrap();
        for (i, line) in text.lines().enumerate() {
            let mut rest = line;
            while let Some(k) = rest.find("crate::") {
                rest = &rest[k + 7..];
                let used: String = rest
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if let Some(l) = layer(&used) {
                    if l > own || (l == own && used != room) {
                        violations.push(format!(
                            "{}:{}: {room} uses crate::{used}",
                            rel.display(),
                            i + 1
                        ));
                    }
                }
            }
        }
    }
    assert!(checked > 20, "only {checked} files checked");
    assert!(
        violations.is_empty(),
        "backward edges:\n{}",
        violations.join("\n")
    );
}
