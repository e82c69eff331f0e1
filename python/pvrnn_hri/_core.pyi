"""Type stubs of the extension module ``pvrnn_hri._core`` (python/src/*.rs).

Every bad argument raises ValueError (a value out of range, an unknown label or option, any bad
array) or TypeError (another type), the message naming the argument (docs/python.md)."""

import os
from typing import Any, Callable, Dict, List, Literal, Optional, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

_Path = Union[str, os.PathLike]
_Vec = npt.ArrayLike
_F64 = npt.NDArray[np.float64]

__version__: str
PROFILES: Tuple[str, str, str]

class PvrnnError(Exception):
    """An error of the Rust core that is neither a bad argument (ValueError, TypeError) nor a
    file-system error (OSError); the message is the Rust error's."""

class Model:
    """A trained PV-RNN: network, adaptive variables and sequence labels (``model.bin``)."""

    @staticmethod
    def load(path: _Path) -> "Model":
        """Loads a model file; raises FileNotFoundError / PvrnnError naming the file."""
    def save(self, path: _Path) -> None:
        """Saves the model atomically (the ``model.bin`` format)."""
    def export_safetensors(self, path: _Path) -> None:
        """Writes network and adaptive variables as safetensors (names of ``parameters()``)."""
    @property
    def labels(self) -> List[str]:
        """The primitive label of each training sequence."""
    @property
    def joint_names(self) -> List[str]:
        """Names of the coded joints, in output order."""
    @property
    def n_joints(self) -> int:
        """Number of coded joints."""
    @property
    def n_layers(self) -> int:
        """Number of layers (bottom first)."""
    @property
    def steps(self) -> int:
        """Training steps of the adaptive variables."""
    def config(self) -> Dict[str, Any]:
        """``{"network": {...layers, prior, gradient}, "code": {...joints, dsoft, sigma}}``."""
    def parameters(self) -> Dict[str, npt.NDArray[np.float32]]:
        """Every parameter and adaptive-variable tensor (float32), by safetensors name."""
    @overload
    def generate(
        self,
        intention: Union[str, int],
        steps: int,
        seed: int = 1,
        latent: Literal[False] = False,
        posterior_steps: int = 3,
    ) -> _F64:
        """``(steps, joints)`` postures (rad); ``cargo xtask generate``'s numbers."""
    @overload
    def generate(
        self,
        intention: Union[str, int],
        steps: int,
        seed: int = 1,
        latent: Literal[True] = True,
        posterior_steps: int = 3,
    ) -> Tuple[_F64, Dict[str, Any]]:
        """Postures and the latent states: ``d``, ``h``, ``z``, ``mu``, ``sigma`` (one
        ``(steps, units)`` array per layer) and ``posterior`` (bool per step)."""

class Dataset:
    """A data set of primitives: ``manifest.toml`` and one CSV per sequence."""

    @staticmethod
    def load(dir: _Path) -> "Dataset":
        """Loads and validates the data set in `dir`."""
    @property
    def path(self) -> str:
        """The directory it was loaded from."""
    @property
    def labels(self) -> List[str]:
        """Sequence labels, manifest order."""
    @property
    def joint_names(self) -> List[str]:
        """Joint names, column order."""
    @property
    def steps(self) -> int:
        """Steps per sequence."""
    @property
    def rate_hz(self) -> float:
        """Sampling rate, Hz."""
    def joint_limits(self) -> _F64:
        """``(joints, 2)`` lower and upper limits, rad."""
    def sequence(self, label: str) -> _F64:
        """``(steps, joints)`` postures of sequence `label`, rad."""
    def __len__(self) -> int: ...

def train(
    config: Union[Dict[str, Any], _Path],
    dataset: Union[Dataset, _Path],
    out_dir: _Path,
    progress: Optional[Callable[[int, int], Any]] = None,
    resume: bool = False,
    profile: Optional[str] = None,
) -> Dict[str, Any]:
    """Runs (or resumes) a training job into `out_dir`; Ctrl-C raises KeyboardInterrupt after
    the job stopped at its next checkpoint. Returns ``dir``, ``epoch``, ``finished``, ``log``.
    An unknown `profile` or a config value out of range raises ValueError before any file is
    written; a run that cannot continue raises PvrnnError."""

class Regressor:
    """Error regression with a trained model: ``step(theta_hat) -> theta_net`` per network step."""

    def __init__(
        self,
        model: Model,
        intention: Union[str, int],
        window: int = 20,
        iterations: int = 28,
        w: float = 1e-5,
        seed: int = 1,
        posterior_steps: int = 3,
        er_pass: Literal["spec", "model"] = "spec",
        alpha: float = 0.1,
    ) -> None: ...
    def step(self, theta_hat: _Vec) -> _F64:
        """The measured posture (rad) in, the next intended posture out."""
    def reset(self, seed: int) -> None:
        """Starts a new trial with noise seed `seed`."""
    @property
    def steps_taken(self) -> int: ...
    @property
    def fifo_len(self) -> int: ...
    @property
    def intention(self) -> str: ...
    def config(self) -> Dict[str, Any]: ...
    def state(self) -> Dict[str, Any]:
        """The last step: theta_net, regressed, loss, recon, kl, d_window_end, d_generated..."""
    def window_a(self) -> Dict[str, List[_F64]]:
        """``a_mu``, ``a_sigma``: one ``(window, z_k)`` array per layer."""

class Robot:
    """A robot model (URDF) with RNEA, gravity, CRBA, ABA, forward kinematics and Jacobians."""

    @staticmethod
    def load_default() -> "Robot":
        """The bundled 16-joint Torobo."""
    @staticmethod
    def from_urdf(path: _Path) -> "Robot":
        """A robot from a URDF file (and ``<stem>.armature.toml`` beside it)."""
    @property
    def nq(self) -> int: ...
    @property
    def joint_names(self) -> List[str]: ...
    @property
    def frame_names(self) -> List[str]: ...
    @property
    def q_min(self) -> _F64: ...
    @property
    def q_max(self) -> _F64: ...
    @property
    def tau_max(self) -> _F64: ...
    @property
    def total_mass(self) -> float: ...
    def rnea(self, q: _Vec, v: _Vec, a: _Vec) -> _F64:
        """Inverse dynamics, N m."""
    def gravity(self, q: _Vec) -> _F64:
        """Gravity torques, N m."""
    def crba(self, q: _Vec) -> _F64:
        """``(nq, nq)`` mass matrix."""
    def aba(self, q: _Vec, v: _Vec, tau: _Vec) -> _F64:
        """Forward dynamics: joint accelerations."""
    def fk(self, q: _Vec, frame: str) -> _F64:
        """4x4 world pose of `frame`."""
    def jacobian(self, q: _Vec, frame: str, point: Optional[_Vec] = None) -> _F64:
        """``(6, nq)`` Jacobian of a point of `frame` (linear rows first)."""

class Controller:
    """The hybrid intermittent controller of a robot (default the bundled 16-joint Torobo)."""

    def __init__(
        self,
        config: Optional[Union[Dict[str, Any], _Path]] = None,
        limits_lo: Optional[_Vec] = None,
        limits_hi: Optional[_Vec] = None,
        robot: Optional[_Path] = None,
    ) -> None: ...
    @property
    def n_joints(self) -> int: ...
    @property
    def n_learned(self) -> int: ...
    def tick(self, theta_net: _Vec, theta_hat: _Vec, tau_hat: _Vec, tau_act: _Vec) -> Dict[str, Any]:
        """One tick: theta_star, mode, tau_ext_hat, u_int, faults, any_fault, tick."""
    def reset(self, posture: Optional[_Vec] = None) -> None: ...
    robot_mode: Literal["inter", "teach"]
    @property
    def calibrating(self) -> bool: ...
    def config(self) -> Dict[str, Any]: ...

class Observer:
    """The regression observer: posture (12 arm angles) -> primitive class."""

    @staticmethod
    def train(dataset: Dataset, config: Optional[Dict[str, Any]] = None) -> Tuple["Observer", Dict[str, Any]]: ...
    @staticmethod
    def load(path: _Path) -> "Observer": ...
    def save(self, path: _Path) -> None: ...
    @property
    def labels(self) -> List[str]: ...
    @property
    def n_inputs(self) -> int: ...
    def classify(self, theta: _Vec) -> int: ...
    def classify_rows(self, thetas: npt.ArrayLike) -> npt.NDArray[np.int64]: ...
    def outputs(self, theta: _Vec) -> _F64: ...

class Trial:
    """One protocol trial, one network step per ``step()``."""

    def __init__(
        self,
        model: Model,
        observer: Observer,
        dataset: Dataset,
        intention: Union[str, int],
        target: str,
        kind: Literal["human", "playback"] = "human",
        trial: int = 1,
        seed: int = 1,
        config: Optional[Union[Dict[str, Any], _Path]] = None,
    ) -> None: ...
    def step(self) -> Dict[str, Any]:
        """theta_net, theta_hat, class_net, class_hat, effort, compliant, human_force, regressed."""
    def run(self, n: int) -> Dict[str, Any]:
        """`n` steps, stacked into arrays."""
    @property
    def steps_taken(self) -> int: ...
    @property
    def class_labels(self) -> List[str]: ...
    @property
    def model_labels(self) -> List[str]: ...

def run_trial(
    model: Model,
    observer: Observer,
    dataset: Dataset,
    intention: Union[str, int],
    target: str,
    kind: Literal["human", "playback"] = "human",
    trial: int = 1,
    seed: int = 1,
    config: Optional[Union[Dict[str, Any], _Path]] = None,
    steps: Optional[int] = None,
) -> Dict[str, Any]:
    """One whole trial, as ``cargo xtask protocol`` runs it; stacked records."""
