"""Every bad argument raises the documented type with a message that names the argument
(docs/python.md, "Errors"): integers out of range, wrong types, None, unknown choices, and the
config values of train (issue 26, section 4)."""

from __future__ import annotations

import re

import numpy as np
import pytest

import pvrnn_hri as ph

FAST = {"steps": 6, "regressor": {"window": 3, "iterations": 2}, "playback_preroll": 2}


@pytest.fixture(scope="module")
def robot() -> ph.Robot:
    return ph.Robot.load_default()


def negative_int_calls(model, observer, dataset):
    """(argument name, call) for every integer argument of the package, given -1."""
    reg = ph.Regressor(model, "B", window=3, iterations=2)
    trial = ph.Trial(model, observer, dataset, "B", "C", config=FAST)
    return [
        ("steps", lambda v: model.generate("B", v)),
        ("seed", lambda v: model.generate("B", 5, seed=v)),
        ("posterior_steps", lambda v: model.generate("B", 5, posterior_steps=v)),
        ("intention", lambda v: model.generate(v, 5)),
        ("window", lambda v: ph.Regressor(model, "B", window=v)),
        ("iterations", lambda v: ph.Regressor(model, "B", iterations=v)),
        ("seed", lambda v: ph.Regressor(model, "B", seed=v)),
        ("posterior_steps", lambda v: ph.Regressor(model, "B", posterior_steps=v)),
        ("intention", lambda v: ph.Regressor(model, v)),
        ("seed", lambda v: reg.reset(v)),
        ("trial", lambda v: ph.Trial(model, observer, dataset, "B", "C", trial=v)),
        ("seed", lambda v: ph.Trial(model, observer, dataset, "B", "C", seed=v)),
        ("intention", lambda v: ph.Trial(model, observer, dataset, v, "C")),
        ("n", lambda v: trial.run(v)),
        ("trial", lambda v: ph.run_trial(model, observer, dataset, "B", "C", trial=v)),
        ("seed", lambda v: ph.run_trial(model, observer, dataset, "B", "C", seed=v)),
        ("steps", lambda v: ph.run_trial(model, observer, dataset, "B", "C", steps=v)),
    ]


def test_negative_integers_raise_value_error_naming_the_argument(model, observer, dataset):
    for name, call in negative_int_calls(model, observer, dataset):
        with pytest.raises(ValueError, match=rf"^{name}: must be >= 0, got -1\b"):
            call(-1)


def test_too_large_integers_raise_value_error_naming_the_argument(model, observer, dataset):
    for name, call in negative_int_calls(model, observer, dataset):
        with pytest.raises(ValueError, match=rf"^{name}: 18446744073709551616 is out of range"):
            call(2**64)


def test_non_integers_raise_type_error_naming_the_argument(model, observer, dataset):
    for name, call in negative_int_calls(model, observer, dataset):
        with pytest.raises(TypeError, match=rf"^{name}: expected .*, got float 1\.5"):
            call(1.5)


def test_numpy_integers_are_integers(model):
    a = model.generate("B", np.int64(4), seed=np.uint64(2))
    assert np.array_equal(a, model.generate("B", 4, seed=2))


def test_config_integers_are_named_by_their_key(tmp_path, dataset, model, observer):
    with pytest.raises(ValueError, match=r"^train config: train\.seed: must be >= 0, got -1$"):
        ph.train({"train": {"seed": -1}}, dataset, tmp_path / "a")
    with pytest.raises(ValueError, match=r"^train config: train\.epochs: must be >= 0, got -1$"):
        ph.train({"train": {"epochs": -1}}, dataset, tmp_path / "a")
    bad_layer = {"network": {"layers": [{"d": 40, "z": 4, "tau": 2.0, "w": 0.01},
                                        {"d": -10, "z": 1, "tau": 10.0, "w": 0.01}]}}
    with pytest.raises(ValueError, match=r"^train config: network\.layers\[1\]\.d: must be >= 0"):
        ph.train(bad_layer, dataset, tmp_path / "a")
    with pytest.raises(ValueError, match=r"^observer config: seed: must be >= 0, got -1$"):
        ph.Observer.train(dataset, {"seed": -1})
    with pytest.raises(ValueError, match=r"^protocol config: steps: must be >= 0, got -1$"):
        ph.Trial(model, observer, dataset, "B", "C", config={"steps": -1})
    with pytest.raises(ValueError, match=r"^train config: train\.epochz: unknown field `epochz`"):
        ph.train({"train": {"epochz": 3}}, dataset, tmp_path / "a")
    assert not (tmp_path / "a").exists()


def test_unknown_profile_and_zero_epochs_are_value_errors(tmp_path, dataset):
    """docs/python.md promises ValueError for an unknown option and a value out of range."""
    with pytest.raises(ValueError, match=r"^profile: 'moderato': expected 'rigid', 'mod' or 'flex'"):
        ph.train({"train": {"epochs": 2}}, dataset, tmp_path / "a", profile="moderato")
    with pytest.raises(ValueError, match=r"^train config: `train\.epochs` = 0: must be >= 1$"):
        ph.train({"train": {"epochs": 0}}, dataset, tmp_path / "a")
    with pytest.raises(ValueError, match=r"^train config: `train\.adam\.alpha` = -1: must be > 0"):
        ph.train({"train": {"adam": {"alpha": -1.0}}}, dataset, tmp_path / "a")
    with pytest.raises(ValueError, match=r"^train config: softmax code: sigma = 0"):
        ph.train({"sigma": 0.0, "train": {"epochs": 2}}, dataset, tmp_path / "b")
    toml = tmp_path / "t.toml"
    toml.write_text("[train]\nepochs = 0\n")
    with pytest.raises(ValueError, match=r"t\.toml.*train\.epochs"):
        ph.train(toml, dataset, tmp_path / "a")
    assert not (tmp_path / "a").exists()
    # A run-state failure stays a PvrnnError (docs: a job that refuses to resume).
    ph.train({"train": {"epochs": 2, "checkpoint_every": 1}}, dataset, tmp_path / "c")
    with pytest.raises(ph.PvrnnError) as e:
        ph.train({"train": {"epochs": 2, "checkpoint_every": 1}}, dataset, tmp_path / "c")
    assert not isinstance(e.value, ValueError)


def test_robot_errors_have_one_type_prefix(robot):
    """str(e) is the message alone; a traceback prints `ValueError: q: ...` exactly once."""
    for call in (lambda: robot.gravity([0.0, 1.0]), lambda: robot.rnea(None, None, None)):
        with pytest.raises(ValueError) as e:
            call()
        assert str(e.value).startswith("q: expected ") and "Error" not in str(e.value)
    with pytest.raises(ValueError) as e:
        robot.gravity("abc")
    assert re.fullmatch(r"q: expected an array of numbers of shape \(16,\), got str 'abc': "
                        r"could not convert string to float: 'abc' \(the robot 'torobo' has 16 "
                        r"joints\)", str(e.value)), str(e.value)
    with pytest.raises(ValueError, match=r"^frame: unknown frame 'nope'"):
        robot.fk(np.zeros(16), "nope")


def test_none_is_reported_as_none(robot, model, observer):
    reg = ph.Regressor(model, "B", window=3, iterations=2)
    ctrl = ph.Controller()
    z16 = np.zeros(16)
    cases = [
        ("q", r"\(16,\)", lambda: robot.gravity(None)),
        ("theta_hat", r"\(12,\)", lambda: reg.step(None)),
        ("theta", r"\(12,\)", lambda: observer.classify(None)),
        ("thetas", r"\(n, 12\)", lambda: observer.classify_rows(None)),
        ("theta_net", r"\(12,\)", lambda: ctrl.tick(None, z16, z16, z16)),
        ("point", r"\(3,\)", lambda: robot.jacobian(z16, "right_arm/flange", point=[1.0])),
    ]
    for name, shape, call in cases:
        with pytest.raises(ValueError) as e:
            call()
        msg = str(e.value)
        assert msg.startswith(f"{name}: expected ") and "got []" not in msg, msg
        if name != "point":
            assert re.match(rf"{name}: expected an array of shape {shape}, got None", msg), msg
    with pytest.raises(ValueError, match=r"^q: expected shape \(16,\), got a scalar float 3\.0"):
        robot.gravity(3.0)


def test_wrong_types_and_choices_name_the_argument(tmp_path, robot, model, observer, dataset):
    ctrl = ph.Controller()
    type_errors = [
        ("path", lambda: ph.Model.load(None)),
        ("dir", lambda: ph.Dataset.load(3)),
        ("label", lambda: dataset.sequence(None)),
        ("frame", lambda: robot.fk(np.zeros(16), 3)),
        ("model", lambda: ph.Regressor("mod", "B")),
        ("w", lambda: ph.Regressor(model, "B", w="small")),
        ("intention", lambda: model.generate(None, 3)),
        ("observer", lambda: ph.Trial(model, None, dataset, "B", "C")),
        ("dataset", lambda: ph.Observer.train("datasets/primitives")),
        ("progress", lambda: ph.train({}, dataset, tmp_path / "a", progress=3)),
        ("profile", lambda: ph.train({}, dataset, tmp_path / "a", profile=1)),
        ("robot_mode", lambda: setattr(ctrl, "robot_mode", 1)),
    ]
    for name, call in type_errors:
        with pytest.raises(TypeError, match=rf"^{name}: expected "):
            call()
    value_errors = [
        ("er_pass", lambda: ph.Regressor(model, "B", er_pass="other")),
        ("kind", lambda: ph.Trial(model, observer, dataset, "B", "C", kind="robot")),
        ("robot_mode", lambda: setattr(ctrl, "robot_mode", "dance")),
        ("label", lambda: dataset.sequence("Z")),
        ("intention", lambda: model.generate("Z", 3)),
        ("target", lambda: ph.Trial(model, observer, dataset, "B", "Z")),
    ]
    for name, call in value_errors:
        with pytest.raises(ValueError, match=rf"^{name}: "):
            call()
    assert not (tmp_path / "a").exists()


def test_controller_config_errors_name_the_key_once():
    with pytest.raises(ValueError) as e:
        ph.Controller({"tick_rate_hz": -1})
    msg = str(e.value)
    assert msg.count("controller config") == 1 and "`tick_rate_hz` = -1" in msg, msg
    with pytest.raises(ValueError) as e:
        ph.Controller({"tick_rate_hz": "fast"})
    assert "\n" not in str(e.value) and "tick_rate_hz" in str(e.value), str(e.value)


def test_the_defaults_are_unchanged():
    """The extractors keep the Python signatures (the defaults show in help())."""
    import inspect

    sig = inspect.signature(ph.Regressor)
    assert sig.parameters["window"].default == 20 and sig.parameters["er_pass"].default == "spec"
    assert sig.parameters["w"].default == 1e-5 and sig.parameters["seed"].default == 1
    sig = inspect.signature(ph.run_trial)
    assert sig.parameters["kind"].default == "human" and sig.parameters["steps"].default is None
    assert inspect.signature(ph.train).parameters["profile"].default is None
