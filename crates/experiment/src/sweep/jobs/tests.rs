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
