//! The modules of the crate depend one way (`docs/crates.md`): the configuration at the
//! bottom, then the network, the cell and the file formats, the three schedules of the cell
//! (generation, training workspace), the window and the trainer, the regressor on top. A
//! module may use only modules of a lower layer and its own; no import cycle.
use std::path::Path;

/// Modules from the bottom up; a module may use the modules before it.
const LAYERS: [&[&str]; 6] = [
    &["config"],
    &["network"],
    &["cell", "io"],
    &["nrl_io", "generate", "workspace"],
    &["window", "train"],
    &["regressor"],
];

#[test]
fn modules_depend_one_way() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let r = test_support::layering::check(&src, &LAYERS);
    assert!(r.checked > 15, "only {} files checked", r.checked);
    assert!(
        r.violations.is_empty(),
        "backward edges:\n{}",
        r.violations.join("\n")
    );
}
