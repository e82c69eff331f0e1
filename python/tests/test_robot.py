"""Robot (rnea, gravity, crba, aba, fk, jacobian) and Controller."""

from __future__ import annotations

import numpy as np
import pytest

import pvrnn_hri as ph
from conftest import ROOT

DEG = np.pi / 180
# crates/torobo-model/tests/validation.rs: the vendor's validation targets (g = 9.81).
ARM_G0 = [0.0, -15.903, 0.0, -3.999, 0.0, -0.062]
ARM_M_DIAG = [0.0130, 0.5787, 0.00511, 0.0897, 0.00186, 0.00456]
TOL_G = 0.003


@pytest.fixture()
def robot():
    return ph.Robot.load_default()


def test_gravity_and_rnea_meet_the_rust_validation_values(robot):
    assert robot.nq == 16 and len(robot.joint_names) == 16
    z = np.zeros(16)
    g = robot.gravity(z)
    tau = robot.rnea(z, z, z)
    assert np.array_equal(g, tau)
    assert np.all(np.abs(g[0:6] - ARM_G0) <= TOL_G)
    assert np.all(np.abs(g[6:12] - ARM_G0) <= TOL_G)
    assert np.all(np.abs(g[12:16] - [0.0, 0.384, 0.0, -0.230]) <= TOL_G)
    q = np.zeros(16)
    q[[0, 1, 6, 7]] = 90 * DEG
    g = robot.gravity(q)
    assert abs(g[0] - 17.374) <= TOL_G and abs(g[13] + 34.365) <= TOL_G


def test_crba_diagonal_and_consistency(robot):
    rng = np.random.default_rng(1)
    m0 = robot.crba(np.zeros(16))
    assert m0.shape == (16, 16) and np.allclose(m0, m0.T)
    rel = np.abs(np.diag(m0)[:6] - ARM_M_DIAG) / ARM_M_DIAG
    assert np.all(rel <= 0.02), rel
    q, v, a = rng.uniform(-1, 1, (3, 16))
    m = robot.crba(q)
    h = robot.rnea(q, v, np.zeros(16))
    assert np.allclose(robot.rnea(q, v, a), m @ a + h, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(m) > 0)
    # aba inverts rnea
    tau = robot.rnea(q, v, a)
    assert np.allclose(robot.aba(q, v, tau), a, atol=1e-8)


def test_fk_and_jacobian(robot):
    rng = np.random.default_rng(2)
    frame = "right_arm/flange"
    assert frame in robot.frame_names
    q = rng.uniform(-0.5, 0.5, 16)
    t = robot.fk(q, frame)
    assert t.shape == (4, 4) and np.allclose(t[3], [0, 0, 0, 1])
    assert np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-12)
    j = robot.jacobian(q, frame)
    assert j.shape == (6, 16)
    # finite differences of the flange position
    eps = 1e-6
    for i in range(16):
        dq = np.zeros(16)
        dq[i] = eps
        fd = (robot.fk(q + dq, frame)[:3, 3] - robot.fk(q - dq, frame)[:3, 3]) / (2 * eps)
        assert np.allclose(fd, j[:3, i], atol=1e-7), i
    # the left-arm joints do not move the right flange
    assert np.all(j[:, 0:6] == 0)
    jp = robot.jacobian(q, frame, point=[0.0, 0.0, 0.1])
    assert not np.allclose(jp[:3], j[:3]) and np.allclose(jp[3:], j[3:])


def test_robot_errors(robot, tmp_path):
    with pytest.raises(ValueError, match=r"q: expected shape \(16,\), got shape \(3,\).*16 joints"):
        robot.gravity([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"expected shape \(16,\), got shape \(2, 16\)"):
        robot.gravity(np.zeros((2, 16)))
    q = np.zeros(16)
    q[2] = np.inf
    with pytest.raises(ValueError, match="element 2 .* inf"):
        robot.rnea(q, np.zeros(16), np.zeros(16))
    with pytest.raises(ValueError, match="no_such_frame"):
        robot.fk(np.zeros(16), "no_such_frame")
    with pytest.raises(FileNotFoundError, match="missing.urdf"):
        ph.Robot.from_urdf(tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint")
    with pytest.raises(ph.PvrnnError, match="bad.urdf"):
        ph.Robot.from_urdf(bad)


def test_from_urdf_equals_the_bundled_model():
    urdf = ROOT / "crates" / "torobo-model" / "robots" / "torobo" / "torobo.urdf"
    if not urdf.exists():
        pytest.skip(f"{urdf} not in this checkout")
    r = ph.Robot.from_urdf(urdf)
    d = ph.Robot.load_default()
    q = np.linspace(-0.4, 0.4, 16)
    assert r.nq == 16
    assert np.allclose(r.gravity(q), d.gravity(q), atol=1e-12)
    assert np.allclose(r.crba(q), d.crba(q), atol=1e-12)


def test_controller_ticks(robot):
    ctrl = ph.Controller(limits_lo=robot.q_min, limits_hi=robot.q_max)
    assert ctrl.robot_mode == "inter" and ctrl.calibrating
    q = np.zeros(16)
    tau_act = robot.gravity(q)
    out = None
    for _ in range(600):
        out = ctrl.tick(np.zeros(12), q, tau_act, tau_act)
    assert not ctrl.calibrating
    assert out["theta_star"].shape == (16,) and out["tick"] == 599
    assert set(out["mode"][:12]) <= {"active", "compliant"} and out["mode"][12:] == ["held"] * 4
    assert not out["any_fault"]
    # a sustained push on the right elbow switches it to the compliant scheme
    push = tau_act.copy()
    push[9] += 8.0
    for _ in range(300):
        out = ctrl.tick(np.zeros(12), q, push, tau_act)
    assert out["mode"][9] == "compliant" and abs(out["tau_ext_hat"][9]) > 1.0
    ctrl.robot_mode = "teach"
    assert ctrl.robot_mode == "teach"
    assert ctrl.config()["tick_rate_hz"] > 0


def test_controller_errors():
    with pytest.raises(ValueError, match="unknown field"):
        ph.Controller({"no_such_key": 1})
    ctrl = ph.Controller()
    with pytest.raises(ValueError, match=r"theta_net: expected shape \(12,\)"):
        ctrl.tick(np.zeros(16), np.zeros(16), np.zeros(16), np.zeros(16))
    with pytest.raises(ValueError, match="tau_hat"):
        ctrl.tick(np.zeros(12), np.zeros(16), np.zeros(15), np.zeros(16))
    # A non-finite sensor value is the controller's to handle (spec 5: the joint faults and
    # holds its last safe target), so it is passed through, not rejected.
    for _ in range(60):
        ctrl.tick(np.zeros(12), np.zeros(16), np.zeros(16), np.zeros(16))
    bad = np.zeros(16)
    bad[3] = np.nan
    out = ctrl.tick(np.zeros(12), np.zeros(16), bad, np.zeros(16))
    assert out["any_fault"] and out["mode"][3] == "fault" and out["faults"][3] != 0
    assert np.all(np.isfinite(out["theta_star"]))
    with pytest.raises(ValueError, match="robot_mode"):
        ctrl.robot_mode = "dance"


def test_controller_on_the_panda():
    panda = ROOT / "crates/torobo-model/robots/panda/panda.toml"
    ctrl = ph.Controller(robot=panda)
    assert (ctrl.n_joints, ctrl.n_learned) == (7, 7)
    torobo = ph.Controller()
    assert (torobo.n_joints, torobo.n_learned) == (16, 12)
    q = np.zeros(7)
    out = ctrl.tick(q, q, q, q)
    assert out["theta_star"].shape == (7,)
    assert len(out["mode"]) == 7
    with pytest.raises(ValueError, match="theta_hat"):
        ctrl.tick(q, np.zeros(16), q, q)
    with pytest.raises(FileNotFoundError):
        ph.Controller(robot=ROOT / "no-such-robot.toml")
