//! The rooms of the crate depend one way (`docs/crates.md`): a module may use only rooms of a
//! lower layer and its own room. `paper` (the paper's constants) is at the bottom; `error` (the
//! crate's one error type) sits below the rooms that return it and above those whose errors it
//! wraps, so no room imports it back. Read from the sources, `error` included.
use std::path::Path;

/// Rooms from the bottom up; a room may use the rooms before it.
const LAYERS: [&[&str]; 9] = [
    &["paper"],
    &["io"],
    &["data"],
    &["sim"],
    &["observer"],
    &["error"],
    &["models"],
    &["train"],
    &["trial"],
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

/// The crates that run the simulated world without the study (`docs/crates.md`): neither they
/// nor hri-sim itself may depend on `experiment`, in any dependency table.
#[test]
fn the_world_s_users_do_not_depend_on_the_study() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for manifest in [
        "crates/hri-sim/Cargo.toml",
        "crates/hri-ros2/Cargo.toml",
        "python/Cargo.toml",
    ] {
        let path = root.join(manifest);
        let text = std::fs::read_to_string(&path).unwrap();
        let doc: toml::Table = toml::from_str(&text).unwrap();
        for table in ["dependencies", "dev-dependencies", "build-dependencies"] {
            let deps = doc.get(table).and_then(|t| t.as_table());
            assert!(
                deps.is_none_or(|d| !d.contains_key("experiment")),
                "{manifest} [{table}] depends on experiment"
            );
        }
        let sim = doc.get("dependencies").and_then(|t| t.as_table());
        if manifest != "crates/hri-sim/Cargo.toml" {
            assert!(
                sim.is_some_and(|d| d.contains_key("hri-sim")),
                "{manifest} does not depend on hri-sim"
            );
        }
    }
}
