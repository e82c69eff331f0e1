//! The modules of the crate depend one way (`docs/crates.md`): the configuration at the
//! bottom, then the network, the cell and the file formats, the one layer loop (`chain`),
//! generation, training (`train`: the workspace and the trainer), the regressor on top
//! (`regress`: the window pass and the regressor). A module may use only modules of a lower
//! layer and its own; no import cycle. Every file of `src/` belongs to a layer.
use std::path::Path;

/// Modules from the bottom up; a module may use the modules before it.
const LAYERS: [&[&str]; 7] = [
    &["config"],
    &["network"],
    &["cell", "io"],
    &["chain"],
    &["nrl_io", "generate"],
    &["train"],
    &["regress"],
];

#[test]
fn modules_depend_one_way() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let r = test_support::layering::check(&src, &LAYERS);
    let mut all = Vec::new();
    let mut dirs = vec![src.clone()];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") && !p.ends_with("lib.rs") {
                all.push(p);
            }
        }
    }
    assert_eq!(r.checked, all.len(), "files of src/ outside every layer");
    assert!(
        r.violations.is_empty(),
        "backward edges:\n{}",
        r.violations.join("\n")
    );
}
