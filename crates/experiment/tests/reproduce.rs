//! The main job on a tiny configuration: it trains the three profiles, runs every study, writes
//! every figure and table, prints the tables a person reads, and a second call resumes the
//! finished runs instead of training again and rewrites the same tables.
use experiment::studies::reproduce::{reproduce, ReproduceConfig};

fn tiny(dir: &std::path::Path) -> ReproduceConfig {
    let mut cfg = ReproduceConfig {
        dataset: concat!(env!("CARGO_MANIFEST_DIR"), "/../../datasets/primitives").into(),
        runs: dir.join("runs"),
        figures: dir.join("figures"),
        generation_seeds: 1,
        ..ReproduceConfig::default()
    };
    cfg.train.train.epochs = 20;
    cfg.train.train.log_every = 10;
    cfg.train.train.checkpoint_every = 10;
    cfg.simulate.seeds = 1;
    cfg.simulate.steps = 12;
    cfg.simulate.preroll = 4;
    cfg.protocol.steps = 12;
    cfg.protocol.trials = 1;
    cfg.protocol.playback_preroll = 4;
    cfg.protocol.regressor.window = 6;
    cfg.protocol.regressor.iterations = 4;
    cfg.protocol.observer.epochs = 50;
    cfg
}

#[test]
fn reproduce_writes_every_study_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny(dir.path());
    let report = reproduce(&cfg, None).unwrap();
    assert_eq!(report.trainings.len(), 3);
    assert!(report.trainings.iter().all(|t| t.finished && t.epoch == 20));
    for f in [
        "fig4_training.png",
        "fig5_generation.csv",
        "fig6_pca.svg",
        "fig7_congruent.png",
        "fig7_incongruent.csv",
        "fig8_pca.png",
        "protocol_table2.csv",
        "protocol_table3.csv",
        "sim_row.csv",
    ] {
        assert!(cfg.figures.join(f).is_file(), "{f} missing");
    }
    let md = report.markdown();
    for section in ["Fig. 7", "Table II", "Table III", "| push |"] {
        assert!(md.contains(section), "report lacks {section}:\n{md}");
    }
    assert!(
        !md.contains("ConditionSummary {"),
        "a Debug dump in the report"
    );
    let table2 = std::fs::read(cfg.figures.join("protocol_table2.csv")).unwrap();
    let again = reproduce(&cfg, None).unwrap();
    assert_eq!(
        again
            .trainings
            .iter()
            .map(|t| &t.params)
            .collect::<Vec<_>>(),
        report
            .trainings
            .iter()
            .map(|t| &t.params)
            .collect::<Vec<_>>()
    );
    assert_eq!(
        std::fs::read(cfg.figures.join("protocol_table2.csv")).unwrap(),
        table2
    );
}
