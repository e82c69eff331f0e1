"""pvrnn-hri from Python: the PV-RNN, the simulated Torobo, the hybrid controller and one
protocol trial, numpy arrays in and out (docs/python.md).

Everything here is implemented in Rust (the extension module ``pvrnn_hri._core``, built with
PyO3 from ``python/src``); this package re-exports it and adds two small numpy helpers.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Dict, Optional, Sequence, Tuple, Union

import numpy as np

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
    "load_profiles",
    "pca",
    "run_trial",
    "train",
]

PROFILES: Tuple[str, ...] = ("rigid", "mod", "flex")
"""The three cognitive profiles of the study (meta-prior w = 0.01, 0.001, 0.0001)."""


def load_profiles(
    runs: Union[str, os.PathLike] = "runs", profiles: Sequence[str] = PROFILES
) -> Dict[str, Model]:
    """The trained models ``runs/train-<profile>/model.bin`` of `profiles`, by profile name."""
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
