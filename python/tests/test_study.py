"""Observer and the protocol trial (Trial, run_trial)."""

from __future__ import annotations

import numpy as np
import pytest

import pvrnn_hri as ph

# A short trial: the regressor's window and iterations reduced so a step is cheap.
FAST = {"steps": 6, "regressor": {"window": 3, "iterations": 2}, "playback_preroll": 2}


def test_observer_classifies_the_primitives(observer, dataset, tmp_path):
    assert observer.labels == ["A", "B", "C"] and observer.n_inputs == 12
    for k, label in enumerate(dataset.labels):
        seq = dataset.sequence(label)
        classes = observer.classify_rows(seq)
        assert classes.shape == (dataset.steps,)
        assert np.mean(classes == k) > 0.9, label
        assert observer.classify(seq[10]) == classes[10]
        out = observer.outputs(seq[10])
        assert out.shape == (3,) and np.all((out > 0) & (out < 1))
    p = tmp_path / "observer.json"
    observer.save(p)
    again = ph.Observer.load(p)
    seq = dataset.sequence("B")
    assert np.array_equal(again.classify_rows(seq), observer.classify_rows(seq))


def test_observer_errors(observer, tmp_path):
    with pytest.raises(ValueError, match=r"theta: expected shape \(12,\)"):
        observer.classify(np.zeros(11))
    with pytest.raises(ValueError, match="finite"):
        observer.classify(np.full(12, np.nan))
    with pytest.raises(FileNotFoundError, match="nope.json"):
        ph.Observer.load(tmp_path / "nope.json")


def test_trial_steps_equal_run_trial(model, observer, dataset):
    t = ph.Trial(model, observer, dataset, "B", "C", kind="human", trial=1, seed=3, config=FAST)
    assert t.class_labels == ["A", "B", "C"] and t.model_labels == model.labels
    rows = [t.step() for _ in range(6)]
    assert t.steps_taken == 6
    r = rows[-1]
    assert r["theta_net"].shape == (12,) and r["theta_hat"].shape == (12,)
    assert r["class_net"] in range(3) and r["effort"] >= 0 and 0 <= r["compliant"] <= 12
    assert r["regressed"] and not rows[0]["regressed"]
    assert any(x["human_force"] > 0 for x in rows)
    whole = ph.run_trial(model, observer, dataset, "B", "C", trial=1, seed=3, config=FAST)
    assert whole["theta_net"].shape == (6, 12)
    assert np.array_equal(whole["theta_net"], np.stack([x["theta_net"] for x in rows]))
    assert np.array_equal(whole["effort"], [x["effort"] for x in rows])
    assert whole["class_hat"].tolist() == [x["class_hat"] for x in rows]


def test_playback_trial_and_run(model, observer, dataset):
    t = ph.Trial(model, observer, dataset, "A", "B", kind="playback", trial=0, seed=1, config=FAST)
    rec = t.run(4)
    assert rec["theta_net"].shape == (4, 12) and np.all(rec["human_force"] == 0)
    shorter = ph.run_trial(model, observer, dataset, "A", "B", kind="playback", trial=0, seed=1,
                           config=FAST, steps=4)
    assert np.array_equal(shorter["theta_net"], rec["theta_net"])


def test_trial_errors(model, observer, dataset):
    with pytest.raises(ValueError, match="target: no primitive 'Z'"):
        ph.Trial(model, observer, dataset, "B", "Z")
    with pytest.raises(ValueError, match="kind"):
        ph.Trial(model, observer, dataset, "B", "C", kind="robot")
    with pytest.raises(ValueError, match="trial: 0"):
        ph.Trial(model, observer, dataset, "B", "C", trial=0)
    with pytest.raises(ValueError, match="unknown field"):
        ph.Trial(model, observer, dataset, "B", "C", config={"stepz": 3})
    with pytest.raises(ValueError, match="steps"):
        ph.run_trial(model, observer, dataset, "B", "C", config=FAST, steps=0)
