//! Unit tests of the shard partition and syntax.

use super::*;

use std::path::Path;

use crate::sweep::grid::Grid;

fn grid(text: &str) -> Grid {
    Grid::parse(text, Path::new("g.toml")).unwrap()
}

#[test]
fn shards_cover_every_training_once_whatever_the_axis_order() {
    let a = grid(
        "[axes]\nprofile = [\"rigid\", \"mod\", \"flex\"]\n\"train.seed\" = [1, 2, 3, 4]\n\"simulate.preroll\" = [0, 20]\n",
    );
    let b = grid(
        "[axes]\n\"simulate.preroll\" = [20, 0]\n\"train.seed\" = [4, 3, 2, 1]\nprofile = [\"flex\", \"rigid\", \"mod\"]\n",
    );
    let all: Vec<String> = shard_train_ids(&a, (0, 1));
    assert_eq!(all.len(), 12);
    for n in [1, 2, 3, 5, 12, 20] {
        let mut seen: Vec<String> = (0..n).flat_map(|i| shard_train_ids(&a, (i, n))).collect();
        seen.sort();
        assert_eq!(seen, all, "{n} shards");
        for i in 0..n {
            assert_eq!(shard_train_ids(&a, (i, n)), shard_train_ids(&b, (i, n)));
        }
    }
}

#[test]
fn shard_syntax() {
    assert_eq!(parse_shard("0/4"), Ok((0, 4)));
    assert_eq!(parse_shard(" 3 / 4 "), Ok((3, 4)));
    for bad in ["4/4", "1", "a/b", "0/0", "-1/2"] {
        assert!(parse_shard(bad).is_err(), "{bad}");
    }
}

#[test]
fn bad_run_options_are_typed_errors_with_the_old_messages() {
    let dir = tempfile::tempdir().unwrap();
    let g = grid("[axes]\nprofile = [\"rigid\"]\n");
    let mut opts = RunOptions::new(dir.path());
    opts.progress = false;
    opts.jobs = 0;
    let e = run_grid(&g, &opts).unwrap_err();
    assert!(
        matches!(
            e,
            crate::sweep::SweepError::Option {
                option: "--jobs",
                ..
            }
        ),
        "{e:?}"
    );
    assert_eq!(e.to_string(), "--jobs 0: must be in 1..=1024");
    opts.jobs = 1;
    opts.shard = (2, 2);
    let e = run_grid(&g, &opts).unwrap_err();
    assert!(
        matches!(
            e,
            crate::sweep::SweepError::Option {
                option: "shard",
                ..
            }
        ),
        "{e:?}"
    );
    assert_eq!(e.to_string(), "shard 2/2: expected 0 <= I < N");
    assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none());
}

#[test]
fn a_failed_training_s_jobs_carry_its_error() {
    let train = crate::sweep::JobError::Dir {
        path: "out/train/x".into(),
        source: std::io::Error::other("disk full"),
    };
    let job = crate::sweep::JobError::TrainingFailed(std::sync::Arc::new(train));
    assert_eq!(
        job.to_string(),
        "its training failed: out/train/x: disk full"
    );
}
