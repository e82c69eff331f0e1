"""Shared fixtures: the repository's data set, a small model trained once per session, the
Rust CLI binary (for the bit-for-bit comparisons) and the default robot."""

from __future__ import annotations

import os
import shutil
import sys
from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path

import pytest

# The tests are of the installed package. `python -m pytest` inside python/ puts python/ first
# on sys.path, and its pvrnn_hri/ is the package's source, without the compiled extension
# (`_core`; only `maturin develop` builds it in place): then that folder leaves the path, so
# that `import pvrnn_hri` finds the installed wheel.
SRC = Path(__file__).resolve().parents[1]
if not any((SRC / "pvrnn_hri" / f"_core{s}").exists() for s in EXTENSION_SUFFIXES):
    sys.path[:] = [p for p in sys.path if Path(p or os.curdir).resolve() != SRC]

import pvrnn_hri as ph  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
DATASET = ROOT / "datasets" / "primitives"

# A training job small enough for a test (the paper's network, 200 epochs): a fixed seed, so
# every session trains the same model.
SMALL_TRAIN = {
    "train": {"epochs": 200, "seed": 3, "log_every": 50, "checkpoint_every": 50},
}


@pytest.fixture(scope="session")
def dataset() -> ph.Dataset:
    return ph.Dataset.load(DATASET)


@pytest.fixture(scope="session")
def trained(tmp_path_factory, dataset):
    """(run directory, model) of the small training job."""
    out = tmp_path_factory.mktemp("train") / "run"
    summary = ph.train(SMALL_TRAIN, dataset, out, profile="mod")
    assert summary["finished"] and summary["epoch"] == 200
    return out, ph.Model.load(out / "model.bin")


@pytest.fixture(scope="session")
def model(trained) -> ph.Model:
    return trained[1]


@pytest.fixture(scope="session")
def observer(dataset) -> ph.Observer:
    obs, report = ph.Observer.train(dataset)
    assert report["test_accuracy"] > 0.9
    return obs


def _xtask() -> Path | None:
    env = os.environ.get("PVRNN_XTASK")
    if env:
        return Path(env)
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    for profile in ("release", "debug"):
        p = target / profile / "xtask"
        if p.exists():
            return p
    found = shutil.which("xtask")
    return Path(found) if found else None


@pytest.fixture(scope="session")
def xtask() -> Path:
    """The `cargo xtask` binary (PVRNN_XTASK, or target/{release,debug}/xtask)."""
    p = _xtask()
    if p is None or not p.exists():
        if os.environ.get("PVRNN_REQUIRE_XTASK"):
            pytest.fail("PVRNN_REQUIRE_XTASK is set but no xtask binary was found")
        pytest.skip("no xtask binary: set PVRNN_XTASK (cargo build -p xtask)")
    return p
