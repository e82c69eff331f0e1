"""pvrnn-hri from Python: the PV-RNN, the simulated Torobo, the hybrid controller and one
protocol trial, numpy arrays in and out (docs/python.md).

Everything here is implemented in Rust (the extension module ``pvrnn_hri._core``, built with
PyO3 from ``python/src``); this package re-exports it and adds the loaders of the trained
models (``load_committed``: the ones the repository commits; ``load_profiles``: run
directories) and a PCA.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Dict, Optional, Sequence, Tuple, Union

import numpy as np

from ._core import PROFILES as _PROFILES
from ._core import (
    Controller,
    Dataset,
    Model,
    Observer,
    PvrnnError,
    Regressor,
    Robot,
    Trial,
    __version__,
    run_trial,
    train,
)

__all__ = [
    "Controller",
    "Dataset",
    "Model",
    "Observer",
    "PvrnnError",
    "Regressor",
    "Robot",
    "Trial",
    "__version__",
    "COMMITTED_MODELS",
    "load_committed",
    "load_profiles",
    "pca",
    "run_trial",
    "train",
]

PROFILES: Tuple[str, ...] = _PROFILES
"""The three cognitive profiles of the study by their short names (meta-prior w = 0.01,
0.001, 0.0001): ``hri_sim::paper::Profile``'s."""


COMMITTED_MODELS = "crates/experiment/tests/fixtures/models"
"""Where the repository keeps the study's three trained models, ``<profile>.bin`` (relative to
the root of the clone)."""


def load_committed(
    repo: Union[str, os.PathLike] = ".", profiles: Sequence[str] = PROFILES
) -> Dict[str, Model]:
    """The trained models committed in the repository, by profile name:
    ``<repo>/crates/experiment/tests/fixtures/models/<profile>.bin``, the default study's
    trainings (training seed 10, 50,000 epochs; the files ``cargo xtask reproduce`` writes to
    ``runs/train-<profile>/model.bin``). `repo` is the root of the clone; nothing needs to be
    trained first."""
    folder = Path(repo) / COMMITTED_MODELS
    if not folder.is_dir():
        raise FileNotFoundError(
            f"repo: {folder}: no such folder; pass repo= the root of the pvrnn-hri clone "
            f"(the committed models are in {COMMITTED_MODELS}/<profile>.bin)"
        )
    return {p: Model.load(folder / f"{p}.bin") for p in profiles}


def load_profiles(
    runs: Union[str, os.PathLike] = "runs", profiles: Sequence[str] = PROFILES
) -> Dict[str, Model]:
    """The trained models ``runs/train-<profile>/model.bin`` of `profiles`, by profile name
    (the run directories of ``cargo xtask reproduce`` or ``cargo xtask train --all``; for the
    models the repository commits, see :func:`load_committed`)."""
    return {p: Model.load(Path(runs) / f"train-{p}" / "model.bin") for p in profiles}


def pca(x: np.ndarray, components: int = 2) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Principal components of the rows of `x` ``(n, features)``: returns the projections
    ``(n, components)``, the components ``(components, features)`` and the explained
    variance ratio of each. The sign of each component is fixed so that its largest-magnitude
    coefficient is positive."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError(f"pca: expected an (n >= 2, features) array, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("pca: every value must be finite")
    k = min(components, x.shape[1])
    xc = x - x.mean(axis=0)
    _, s, vt = np.linalg.svd(xc, full_matrices=False)
    vt = vt[:k]
    signs = np.sign(vt[np.arange(k), np.argmax(np.abs(vt), axis=1)])
    signs[signs == 0] = 1.0
    vt = vt * signs[:, None]
    var = s**2
    return xc @ vt.T, vt, var[:k] / var.sum()
