"""Model, generate (+ latent states), Dataset, train (+ interrupt and resume), Regressor."""

from __future__ import annotations

import json
import signal
import struct
import subprocess

import numpy as np
import pytest

import pvrnn_hri as ph
from conftest import DATASET, SMALL_TRAIN


def safetensors_header(path):
    """The JSON header of a safetensors file (8-byte little-endian length, then JSON)."""
    with open(path, "rb") as f:
        (n,) = struct.unpack("<Q", f.read(8))
        header = json.loads(f.read(n))
        data = f.read()
    return header, data


# ---------------------------------------------------------------- Dataset


def test_dataset_load(dataset):
    assert dataset.labels == ["A", "B", "C"]
    assert len(dataset) == 3
    assert len(dataset.joint_names) == 12
    b = dataset.sequence("B")
    assert b.dtype == np.float64 and b.shape == (dataset.steps, 12)
    lim = dataset.joint_limits()
    assert lim.shape == (12, 2) and np.all(lim[:, 0] < lim[:, 1])
    assert np.all((b >= lim[:, 0] - 1e-9) & (b <= lim[:, 1] + 1e-9))


def test_dataset_errors(tmp_path, dataset):
    with pytest.raises(OSError, match="manifest"):
        ph.Dataset.load(tmp_path / "nowhere")
    with pytest.raises(ValueError, match="no sequence 'Z'"):
        dataset.sequence("Z")


# ---------------------------------------------------------------- Model


def test_model_properties_and_config(model, dataset):
    assert model.labels == ["A", "B", "C"]
    assert model.n_joints == 12 and model.joint_names == dataset.joint_names
    cfg = model.config()
    layers = cfg["network"]["layers"]
    assert [(l["d"], l["z"]) for l in layers] == [(40, 4), (10, 1)]
    assert all(l["w"] == 0.001 for l in layers)  # profile "mod"
    assert model.n_layers == 2 and model.steps == dataset.steps
    assert "Model(" in repr(model)


def test_save_load_round_trip(tmp_path, model):
    p = tmp_path / "copy.bin"
    model.save(p)
    again = ph.Model.load(p)
    a, b = model.parameters(), again.parameters()
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == np.float32
        assert np.array_equal(a[k], b[k]), k
    assert again.config() == model.config() and again.labels == model.labels


def test_parameters_are_the_safetensors_tensors(tmp_path, model):
    p = tmp_path / "net.safetensors"
    model.export_safetensors(p)
    header, data = safetensors_header(p)
    params = model.parameters()
    names = {k for k in header if k != "__metadata__"}
    assert names == set(params)
    assert "layer0.W_dd" in names and "out.b_x" in names and "a.layer1.a_sigma" in names
    for name, arr in params.items():
        h = header[name]
        assert h["dtype"] == "F32" and list(arr.shape) == h["shape"], name
        lo, hi = h["data_offsets"]
        stored = np.frombuffer(data[lo:hi], dtype="<f4").reshape(h["shape"])
        assert np.array_equal(stored, arr), name


def test_model_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.bin"):
        ph.Model.load(tmp_path / "missing.bin")
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"not a model file at all")
    with pytest.raises(ph.PvrnnError, match="bad.bin"):
        ph.Model.load(bad)


# ---------------------------------------------------------------- generate


def test_generate_shape_and_determinism(model):
    g = model.generate("B", 30, seed=4)
    assert g.shape == (30, 12) and g.dtype == np.float64
    assert np.array_equal(g, model.generate(1, 30, seed=4))
    assert not np.array_equal(g, model.generate("B", 30, seed=5))
    with pytest.raises(ValueError, match="no sequence 'Q'"):
        model.generate("Q", 10)
    with pytest.raises(ValueError, match="steps"):
        model.generate("B", 0)


def test_generate_equals_the_cli_bit_for_bit(tmp_path, trained, xtask):
    run, model = trained
    csv = tmp_path / "gen.csv"
    subprocess.run(
        [str(xtask), "generate", "--model", str(run / "model.bin"), "--intention", "C",
         "--steps", "40", "--seed", "7", "--out", str(csv)],
        check=True, capture_output=True,
    )
    header = csv.read_text().splitlines()[0].split(",")
    cli = np.loadtxt(csv, delimiter=",", skiprows=1)
    py = model.generate("C", 40, seed=7)
    assert header == model.joint_names
    assert cli.shape == py.shape
    assert np.array_equal(cli, py), np.abs(cli - py).max()


def test_generate_latent_states_are_consistent(model):
    theta, lat = model.generate("A", 12, seed=2, latent=True)
    assert np.array_equal(theta, model.generate("A", 12, seed=2))
    assert lat["posterior"].tolist() == [True] * 3 + [False] * 9
    p = {k: v.astype(np.float64) for k, v in model.parameters().items()}
    cfg = model.config()["network"]["layers"]
    for k, l in enumerate(cfg):
        for name, width in [("d", l["d"]), ("h", l["d"]), ("z", l["z"]), ("mu", l["z"]),
                            ("sigma", l["z"])]:
            assert lat[name][k].shape == (12, width)
        assert np.all(lat["sigma"][k] > 0)
        assert np.allclose(np.tanh(lat["h"][k]), lat["d"][k], atol=1e-5)
    # The recurrent update of each layer from the recorded z and the previous d's (spec
    # section 3): h_t = (1 - 1/tau) h_{t-1} + (1/tau) (W_dd d_{t-1} + W_zd z_t + W_bu d^{k-1}_{t-1}
    # + W_td d^{k+1}_{t-1} + b_h). It only holds if z is the z the generator used.
    n = len(cfg)
    for t in range(12):
        for k, l in enumerate(cfg):
            prev = lambda j: lat["d"][j][t - 1] if t > 0 else np.zeros(cfg[j]["d"])
            h_prev = lat["h"][k][t - 1] if t > 0 else np.zeros(l["d"])
            x = p[f"layer{k}.W_dd"] @ prev(k) + p[f"layer{k}.W_zd"] @ lat["z"][k][t]
            if k > 0:
                x += p[f"layer{k}.W_bu"] @ prev(k - 1)
            if k + 1 < n:
                x += p[f"layer{k}.W_td"] @ prev(k + 1)
            h = (1 - 1 / l["tau"]) * h_prev + (x + p[f"layer{k}.b_h"]) / l["tau"]
            assert np.allclose(h, lat["h"][k][t], atol=1e-4), (t, k)
    # mu of the prior steps is tanh of the prior head on d_{t-1}.
    for t in range(3, 12):
        for k, l in enumerate(cfg):
            mu = np.tanh(p[f"layer{k}.W_mu_p"] @ lat["d"][k][t - 1] + p[f"layer{k}.b_mu_p"])
            assert np.allclose(mu, lat["mu"][k][t], atol=1e-5)


# ---------------------------------------------------------------- train


def test_train_from_toml_path_and_progress(tmp_path, dataset):
    toml = tmp_path / "t.toml"
    toml.write_text("[train]\nepochs = 20\nseed = 1\nlog_every = 10\ncheckpoint_every = 10\n")
    seen = []
    s = ph.train(str(toml), DATASET, tmp_path / "run", progress=lambda e, n: seen.append((e, n)))
    assert s["finished"] and s["epoch"] == 20
    assert seen[-1] == (20, 20) and all(n == 20 for _, n in seen)
    assert s["log"]["epoch"] == [10.0, 20.0]
    assert s["log"]["kl"].shape == (2, 2) and np.all(np.isfinite(s["log"]["loss"]))
    assert (tmp_path / "run" / "model.bin").exists()


def test_train_errors(tmp_path, dataset):
    with pytest.raises(ValueError, match="unknown field"):
        ph.train({"train": {"epochz": 3}}, dataset, tmp_path / "a")
    with pytest.raises(OSError, match="t.toml"):
        ph.train(str(tmp_path / "t.toml"), dataset, tmp_path / "b")
    with pytest.raises(ValueError, match=r"train config: `train.epochs` = 0: must be >= 1"):
        ph.train({"train": {"epochs": 0}}, dataset, tmp_path / "c")
    assert not (tmp_path / "c").exists()
    with pytest.raises(OSError):
        ph.train(SMALL_TRAIN, tmp_path / "no-dataset", tmp_path / "d")
    ph.train({"train": {"epochs": 2, "checkpoint_every": 1}}, dataset, tmp_path / "e")
    with pytest.raises(ph.PvrnnError, match="already there"):
        ph.train({"train": {"epochs": 2, "checkpoint_every": 1}}, dataset, tmp_path / "e")


def test_progress_exception_stops_the_job(tmp_path, dataset):
    def boom(epoch, total):
        if epoch > 0:
            raise RuntimeError("stop here")

    cfg = {"train": {"epochs": 100, "checkpoint_every": 10, "log_every": 10}}
    with pytest.raises(RuntimeError, match="stop here"):
        ph.train(cfg, dataset, tmp_path / "run", progress=boom)
    assert not (tmp_path / "run" / "model.bin").exists()
    s = ph.train(cfg, dataset, tmp_path / "run", resume=True)
    assert s["finished"] and s["epoch"] == 100


@pytest.fixture
def ctrl_c_handler():
    """Python's own SIGINT handler, as in an interactive session: a process started in the
    background by a non-interactive shell inherits SIGINT ignored, and Python then installs no
    handler, so Ctrl-C would do nothing at all."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_keyboard_interrupt_leaves_a_resumable_run(tmp_path, dataset, ctrl_c_handler):
    cfg = {"train": {"epochs": 300, "seed": 5, "log_every": 25, "checkpoint_every": 50}}
    whole = ph.train(cfg, dataset, tmp_path / "whole", profile="flex")

    def interrupt(epoch, total):
        if epoch >= 50:
            signal.raise_signal(signal.SIGINT)

    with pytest.raises(KeyboardInterrupt):
        ph.train(cfg, dataset, tmp_path / "cut", profile="flex", progress=interrupt)
    cut = tmp_path / "cut"
    assert (cut / "checkpoint.bin").exists() and not (cut / "model.bin").exists()
    resumed = ph.train(cfg, dataset, cut, profile="flex", resume=True)
    assert resumed["finished"] and resumed["epoch"] == 300
    a = ph.Model.load(tmp_path / "whole" / "model.bin").parameters()
    b = ph.Model.load(cut / "model.bin").parameters()
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    assert np.array_equal(whole["log"]["loss"], resumed["log"]["loss"])


# ---------------------------------------------------------------- Regressor


def test_regressor_steps_and_state(model, dataset):
    reg = ph.Regressor(model, "B", window=5, iterations=3, seed=2)
    assert reg.intention == "B" and reg.config()["window"] == 5
    c = dataset.sequence("C")
    outs = []
    for t in range(8):
        th = reg.step(c[t])
        assert th.shape == (12,) and th.dtype == np.float64
        outs.append(th)
    s = reg.state()
    assert reg.steps_taken == 8 and reg.fifo_len == 5
    assert s["regressed"] and np.isfinite(s["loss"]) and s["step"] == 8
    assert np.array_equal(s["theta_net"], outs[-1])
    assert len(s["d_window_end"]) == 2 and s["d_window_end"][0].shape == (40,)
    assert s["best_iteration"] in range(3)
    a = reg.window_a()
    assert a["a_mu"][0].shape == (5, 4) and a["a_sigma"][1].shape == (5, 1)
    assert np.any(a["a_mu"][0] != 0)
    # reset with the same seed replays the same outputs
    reg.reset(2)
    again = [reg.step(c[t]) for t in range(8)]
    assert all(np.array_equal(x, y) for x, y in zip(outs, again))


def test_regressor_errors(model):
    reg = ph.Regressor(model, "A", window=3, iterations=2)
    with pytest.raises(ValueError, match=r"theta_hat: expected shape \(12,\), got shape \(3,\)$"):
        reg.step([0.0, 1.0, 2.0])
    bad = np.zeros(12)
    bad[4] = np.nan
    with pytest.raises(ValueError, match="(?i)element 4 .* nan"):
        reg.step(bad)
    assert reg.steps_taken == 0
    with pytest.raises(ValueError, match="window"):
        ph.Regressor(model, "A", window=0)
    with pytest.raises(ValueError, match="er_pass"):
        ph.Regressor(model, "A", er_pass="other")
    with pytest.raises(ValueError, match="index 9"):
        ph.Regressor(model, 9)


def test_ctrl_c_from_outside_stops_at_a_checkpoint(tmp_path, dataset):
    """A real SIGINT (as Ctrl-C sends it) while `train` runs in Rust without a progress
    callback: Python gets KeyboardInterrupt, the run resumes to the uninterrupted result."""
    import sys
    import time

    out = tmp_path / "run"
    script = (
        "import signal\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "import pvrnn_hri as ph\n"
        f"ph.train({{'train': {{'epochs': 1000000, 'seed': 2, 'log_every': 20, "
        f"'checkpoint_every': 20}}}}, {str(DATASET)!r}, {str(out)!r}, profile='rigid')\n"
    )
    # cwd: not python/ (where `-c` would import the source folder pvrnn_hri/, not the wheel).
    proc = subprocess.Popen(
        [sys.executable, "-c", script], stderr=subprocess.PIPE, text=True, cwd=tmp_path
    )
    try:
        deadline = time.time() + 120
        while not (out / "checkpoint.bin").exists():
            assert proc.poll() is None and time.time() < deadline
            time.sleep(0.05)
        t0 = time.time()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        # A failed check must not leave the million-epoch job running after the test.
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode != 0 and "KeyboardInterrupt" in err, err
    assert time.time() - t0 < 30
    assert not (out / "model.bin").exists()
    log = (out / "log.csv").read_text().splitlines()
    stopped = int(log[-1].split(",")[0])
    assert stopped % 20 == 0 and stopped < 1000000
    n = stopped + 40
    cfg = {"train": {"epochs": n, "seed": 2, "log_every": 20, "checkpoint_every": 20}}
    resumed = ph.train(cfg, dataset, out, profile="rigid", resume=True)
    assert resumed["finished"] and resumed["epoch"] == n
    whole = ph.train(cfg, dataset, tmp_path / "whole", profile="rigid")
    a = ph.Model.load(out / "model.bin").parameters()
    b = ph.Model.load(tmp_path / "whole" / "model.bin").parameters()
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert np.array_equal(whole["log"]["loss"], resumed["log"]["loss"])
