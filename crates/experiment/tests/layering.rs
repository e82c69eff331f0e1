//! The rooms of the crate depend one way (`docs/crates.md`): a module may use only rooms of a
//! lower layer and its own room. `paper` (the paper's constants) is at the bottom; `error` (the
//! crate's one error type) sits below the rooms that return it and above those whose errors it
//! wraps, so no room imports it back. Read from the sources, `error` included, so a backward
//! edge (a folder-level cycle) fails the suite.
use std::path::Path;

/// Rooms from the bottom up; a room may use the rooms before it.
const LAYERS: [&[&str]; 10] = [
    &["paper"],
    &["io"],
    &["analysis", "plot"],
    &["data"],
    &["sim"],
    &["observer"],
    &["error"],
    &["jobs"],
    &["studies"],
    &["sweep"],
];

#[test]
fn rooms_depend_one_way() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let r = test_support::layering::check(&src, &LAYERS);
    assert!(r.checked > 20, "only {} files checked", r.checked);
    assert!(
        r.violations.is_empty(),
        "backward edges:\n{}",
        r.violations.join("\n")
    );
}
