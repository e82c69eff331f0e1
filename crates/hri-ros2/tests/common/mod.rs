//! Shared set-up of the integration tests: the committed moderate model, the observer and the
//! primitives.
#![allow(dead_code)]

use hri_sim::data::dataset::Dataset;
use hri_sim::observer::{Observer, ObserverConfig};
use mtrnn_cells::model_file::{load_model, Model};

pub struct Setup {
    pub model: Model,
    pub observer: Observer,
    pub prims: Vec<Vec<f64>>,
}

pub fn setup() -> Setup {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let ds = Dataset::load(format!("{root}/datasets/primitives")).unwrap();
    let (observer, _) = Observer::train(&ds, &ObserverConfig::default()).unwrap();
    let prims = observer
        .labels()
        .iter()
        .map(|l| ds.sequence(l).unwrap().values().to_vec())
        .collect();
    let model = load_model(format!(
        "{root}/crates/experiment/tests/fixtures/models/mod.bin"
    ))
    .unwrap();
    Setup {
        model,
        observer,
        prims,
    }
}

impl Setup {
    /// Index of `label` among the observer's classes (and the primitives).
    pub fn class(&self, label: &str) -> usize {
        self.observer
            .labels()
            .iter()
            .position(|l| l == label)
            .unwrap()
    }

    /// Index of `label` among the model's sequences.
    pub fn sequence(&self, label: &str) -> usize {
        self.model.labels.iter().position(|l| l == label).unwrap()
    }
}
