"""Write the Pinocchio reference values that tests/pinocchio_fixtures.rs checks the crate against.

    .venv/bin/python crates/torobo-model/tools/pinocchio_fixtures.py   # from the repository root

For each fixture robot under crates/torobo-model/robots/<name>/ it loads the URDF with Pinocchio
4.1 (`buildModelFromUrdf(path, mimic=True)`, fixed base; locked joints with
`buildReducedModel`), draws a few seeded random states and writes `<name>.pinocchio.json`
beside the URDF: joint names (our q order is by name), q, v, a, tau, then g, M, rnea, aba
(`solve(M, tau - nle)` for models with mimic joints, which Pinocchio's ABA refuses), and the pose
and LOCAL_WORLD_ALIGNED Jacobian of a few link frames. Continuous joints are written as angles.
"""

import json
import os

import numpy as np
import pinocchio as pin

ROBOTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "robots")

# name, URDF (relative to robots/), joints locked at a value, frames to check
FIXTURES = [
    ("panda", "panda/panda.urdf", {}, ["panda_link7", "panda_hand_tcp", "panda_leftfinger", "panda_rightfinger"]),
    (
        "panda_locked",
        "panda/panda.urdf",
        {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02},
        ["panda_link4", "panda_hand_tcp", "panda_rightfinger"],
    ),
    ("ur5", "ur5/ur5_robot.urdf", {}, ["wrist_3_link", "ee_link", "forearm_link"]),
    ("kinova", "kinova/kinova.urdf", {}, ["j2s6s200_link_6", "j2s6s200_end_effector", "j2s6s200_link_finger_tip_2"]),
]
STATES = 4
MIMIC_FOLLOWERS = {"panda_finger_joint2"}


def listed(x):
    return [float(v) for v in np.ravel(x)]


def fixture(name, urdf, locked, frames, rng):
    path = os.path.join(ROBOTS, urdf)
    model = pin.buildModelFromUrdf(path, mimic=not locked)
    if locked:
        ids = [model.getJointId(j) for j in locked]
        qref = pin.neutral(model)
        for j, x in locked.items():
            qref[model.joints[model.getJointId(j)].idx_q] = x
        model = pin.buildReducedModel(model, ids, qref)
    data = model.createData()
    joints = [
        (n, j)
        for n, j in zip(model.names, model.joints)
        if n != "universe" and j.nv == 1 and j.shortname() != "JointModelMimic"
    ]
    mimic = any(j.shortname() == "JointModelMimic" for j in model.joints)
    vidx = [j.idx_v for _, j in joints]
    cases = []
    for _ in range(STATES):
        x = []
        for _, j in joints:
            lo, hi = model.lowerPositionLimit[j.idx_q], model.upperPositionLimit[j.idx_q]
            if j.nq == 2 or not (np.isfinite(lo) and np.isfinite(hi)) or hi - lo > 1e10:
                lo, hi = -np.pi, np.pi
            x.append(rng.uniform(lo, hi))
        q = pin.neutral(model)
        for xi, (_, j) in zip(x, joints):
            if j.nq == 2:
                q[j.idx_q : j.idx_q + 2] = (np.cos(xi), np.sin(xi))
            else:
                q[j.idx_q] = xi
        v, a, tau = (rng.uniform(-1.5, 1.5, model.nv) for _ in range(3))
        g = pin.computeGeneralizedGravity(model, data, q)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        t = pin.rnea(model, data, q, v, a)
        if mimic:
            qdd = np.linalg.solve(M, tau - pin.nonLinearEffects(model, data, q, v))
        else:
            qdd = pin.aba(model, data, q, v, tau)
        pin.framesForwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        fr = []
        for f in frames:
            fid = model.getFrameId(f, pin.BODY)
            o = data.oMf[fid]
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:, vidx]
            fr.append({"name": f, "pos": listed(o.translation), "rot": listed(o.rotation), "jac": [listed(r) for r in J]})
        cases.append(
            {
                "q": x,
                "v": listed(v[vidx]),
                "a": listed(a[vidx]),
                "tau": listed(tau[vidx]),
                "g": listed(g[vidx]),
                "M": [listed(r) for r in M[np.ix_(vidx, vidx)]],
                "rnea": listed(t[vidx]),
                "aba": listed(qdd[vidx]),
                "frames": fr,
            }
        )
    out = {
        "robot": name,
        "urdf": urdf,
        "locked": locked,
        # ours: a locked mimic leader locks its followers, so only the leaders are named
        "locked_leaders": {j: x for j, x in locked.items() if j not in MIMIC_FOLLOWERS},
        "generator": f"crates/torobo-model/tools/pinocchio_fixtures.py, pinocchio {pin.__version__}",
        "joints": [n for n, _ in joints],
        "cases": cases,
    }
    dest = os.path.join(ROBOTS, os.path.dirname(urdf), f"{name}.pinocchio.json")
    tmp = dest + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(out, fh, indent=1)
        fh.write("\n")
    os.replace(tmp, dest)
    print(f"{dest}: {len(joints)} joints, {STATES} states")


def main():
    rng = np.random.default_rng(20261223)
    for f in FIXTURES:
        fixture(*f, rng)


if __name__ == "__main__":
    main()
