//! Unit tests of grid parsing, resolution and ids.

use super::*;

use std::path::Path;

use serde_json::Value as Json;

use crate::jobs::train::TrainFile;
use crate::sweep::SweepError;
use mtrnn_cells::regress::RegressorConfig;

fn parse(text: &str) -> Result<Grid, SweepError> {
    Grid::parse(text, Path::new("sweep.toml"))
}

#[test]
fn cartesian_product_with_exclude_and_include() {
    let g = parse(
        r#"
[base.train.train]
epochs = 30
[base.simulate]
steps = 40
preroll = 10
seeds = 1

[axes]
profile = ["rigid", "mod", "flex"]
"train.seed" = [1, 2]
"simulate.preroll" = [0, 20]

[[exclude]]
profile = "rigid"
"simulate.preroll" = 20

[[include]]
"network.w" = 3e-3
"train.seed" = 7
"#,
    )
    .unwrap();
    assert_eq!(g.cells.len(), 3 * 2 * 2 - 2 + 1);
    assert!(g
        .cells
        .iter()
        .all(|c| c.train.train.epochs == 30 && c.simulate.steps == 40));
    assert!(!g
        .cells
        .iter()
        .any(|c| c.profile.as_deref() == Some("rigid") && c.simulate.preroll == 20));
    let inc = g.cells.last().unwrap();
    assert_eq!((inc.w(), inc.train.train.seed), (3e-3, 7));
    assert_eq!(inc.profile, None);
    assert_eq!(
        inc.simulate.preroll, 10,
        "base value where the include is silent"
    );
    assert_eq!(inc.value_of("simulate.preroll"), "10");
    assert_eq!(inc.value_of("network.w"), "0.003");
    let rigid = &g.cells[0];
    assert_eq!(rigid.w(), 0.01);
    assert!(rigid.train.network.layers.iter().all(|l| l.w == 0.01));
    assert_eq!(
        g.keys(),
        vec!["profile", "simulate.preroll", "train.seed", "network.w"]
    );
    // cells that share the training config share the training id
    let ids: std::collections::HashSet<String> = g.cells.iter().map(Cell::train_id).collect();
    assert_eq!(ids.len(), 3 * 2 + 1);
    let jobs: std::collections::HashSet<String> = g.cells.iter().map(Cell::job_id).collect();
    assert_eq!(jobs.len(), g.cells.len());
}

#[test]
fn ids_do_not_depend_on_the_order_of_axes_or_keys() {
    let a = parse(
        r#"
[base.train.train]
epochs = 30
log_every = 10
[axes]
"train.seed" = [1, 2]
profile = ["rigid", "flex"]
"#,
    )
    .unwrap();
    let b = parse(
        r#"
[axes]
profile = ["flex", "rigid"]
train = { seed = [2, 1] }
[base.train.train]
log_every = 10
epochs = 30
"#,
    )
    .unwrap();
    let ids = |g: &Grid| {
        let mut v: Vec<(String, String)> =
            g.cells.iter().map(|c| (c.job_id(), c.train_id())).collect();
        v.sort();
        v
    };
    assert_eq!(ids(&a), ids(&b));
    // and a different config has a different id
    let c = parse("[axes]\n\"train.seed\" = [1, 2]\nprofile = [\"rigid\", \"mod\"]\n[base.train.train]\nepochs = 30\nlog_every = 10\n").unwrap();
    assert_ne!(ids(&a), ids(&c));
    // canonical JSON sorts keys at every level
    let x: Json =
        serde_json::from_str(r#"{"b": {"y": 1, "x": [2, {"d": 1, "c": 2}]}, "a": 0.5}"#).unwrap();
    assert_eq!(
        canonical_json(&x),
        r#"{"a":0.5,"b":{"x":[2,{"c":2,"d":1}],"y":1}}"#
    );
    assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
}

#[test]
fn unknown_keys_and_bad_values_name_the_file_and_the_key() {
    let e = |text: &str| parse(text).unwrap_err().to_string();
    let m = e("[axes]\n\"train.sed\" = [1, 2]\n");
    assert!(m.contains("sweep.toml") && m.contains("train.sed"), "{m}");
    let m = e("[axes]\n\"simulate.prerol\" = [1]\n");
    assert!(m.contains("simulate.prerol"), "{m}");
    let m = e("[base.train.train]\nepochs = 10\nbogus = 1\n");
    assert!(m.contains("base.train.train.bogus"), "{m}");
    let m = e("[base.simulate]\nwindow = 3\n");
    assert!(m.contains("base.simulate.window"), "{m}");
    let m = e("[bases]\n");
    assert!(m.contains("bases"), "{m}");
    let m = e("[axes]\nprofile = [\"stiff\"]\n");
    assert!(m.contains("profile") && m.contains("stiff"), "{m}");
    let m = e("[axes]\n\"train.seed\" = [\"one\"]\n");
    assert!(m.contains("train.seed"), "{m}");
    let m = e("[axes]\n\"simulate.preroll\" = [400]\n");
    assert!(m.contains("`simulate.preroll` = 400 "), "{m}");
    let m = e("[axes]\n\"train.epochs\" = 3\n");
    assert!(m.contains("train.epochs") && m.contains("array"), "{m}");
    let m = e("[axes]\nprofile = [\"rigid\"]\n\"network.w\" = [0.1]\n");
    assert!(m.contains("network.w") && m.contains("both"), "{m}");
    let m = e("[axes]\nprofile = [\"rigid\"]\n[[exclude]]\n\"train.seed\" = 1\n");
    assert!(m.contains("exclude[0].train.seed"), "{m}");
    let m = e("[[include]]\n\"train.sed\" = 1\n");
    assert!(m.contains("include[0].train.sed"), "{m}");
}

#[test]
fn an_empty_grid_is_one_cell_of_the_base() {
    let g = parse("").unwrap();
    assert_eq!(g.cells.len(), 1);
    assert_eq!(g.cells[0].train, TrainFile::default());
    assert_eq!(g.cells[0].dataset, DEFAULT_DATASET);
}

#[test]
fn burn_in_and_freeze_are_simulate_keys_left_out_of_default_ids() {
    // Off, they are not in the job's config: the ids of earlier grids stay.
    let plain = parse("[axes]\n\"train.seed\" = [1]\n").unwrap();
    let off = parse(
        "[base.simulate]\nburn_in = 0\nfreeze_first_a = false\n[axes]\n\"train.seed\" = [1]\n",
    )
    .unwrap();
    assert_eq!(plain.cells[0].job_id(), off.cells[0].job_id());
    let sim = &plain.cells[0].config()["simulate"];
    assert!(sim.get("burn_in").is_none() && sim.get("freeze_first_a").is_none());
    // As axes: each value is its own job on the same training, read into the regression.
    let g = parse(
        "[axes]\n\"train.seed\" = [1]\n\"simulate.burn_in\" = [0, 20]\n\
         \"simulate.freeze_first_a\" = [false, true]\n[[exclude]]\n\"simulate.burn_in\" = 20\n\
         \"simulate.freeze_first_a\" = true\n",
    )
    .unwrap();
    assert_eq!(g.cells.len(), 3);
    let train: std::collections::BTreeSet<_> = g.cells.iter().map(|c| c.train_id()).collect();
    assert_eq!(train.len(), 1);
    let b = g
        .cells
        .iter()
        .find(|c| c.simulate.burn_in == 20)
        .expect("burn-in cell");
    assert_eq!(b.value_of("simulate.burn_in"), "20");
    assert_eq!(b.simulate.study_regressor().burn_in, 20);
    assert_eq!(b.config()["simulate"]["burn_in"], 20);
    let f = g
        .cells
        .iter()
        .find(|c| c.simulate.freeze_first_a)
        .expect("freeze cell");
    assert!(f.simulate.study_regressor().freeze_first_slot);
    assert!(!f.simulate.regressor.freeze_first_slot);
    assert_eq!(
        plain.cells[0].simulate.study_regressor(),
        plain.cells[0].simulate.regressor
    );
}

#[test]
fn bad_burn_in_and_freeze_values_name_the_file_and_the_key() {
    let e = |text: &str| parse(text).unwrap_err().to_string();
    let m = e("[base.simulate]\nburn_in = 100001\n");
    assert!(
        m.contains("sweep.toml") && m.contains("simulate.burn_in"),
        "{m}"
    );
    let m = e("[axes]\n\"simulate.burn_in\" = [-1]\n");
    assert!(
        m.contains("sweep.toml") && m.contains("simulate.burn_in"),
        "{m}"
    );
    let m = e("[axes]\n\"simulate.freeze_first_a\" = [1]\n");
    assert!(m.contains("simulate.freeze_first_a"), "{m}");
    let m = e("[base.simulate]\nburn_in = 20\nprotocol_seeds = 3\n");
    assert!(
        m.contains("`simulate.burn_in` = 20 (protocol_seeds = 3") && m.contains("protocol"),
        "{m}"
    );
    let m = e("[base.simulate]\nfreeze_first_a = true\nprotocol_trials = 1\n");
    assert!(m.contains("`simulate.freeze_first_a` = true"), "{m}");
    // the regressor's own fields are not grid keys: the study's keys are the ones above
    let m = e("[base.simulate.regressor]\nburn_in = 20\n");
    assert!(m.contains("base.simulate.regressor.burn_in"), "{m}");
    let bad = SimulateConfig {
        regressor: RegressorConfig {
            freeze_first_slot: true,
            ..Default::default()
        },
        ..Default::default()
    };
    let m = bad.validate().unwrap_err().to_string();
    assert!(m.contains("simulate.regressor.freeze_first_slot"), "{m}");
}
