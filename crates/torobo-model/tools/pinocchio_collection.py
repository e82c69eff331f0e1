"""Compare torobo-model's loader and dynamics with Pinocchio on a collection of URDF files.

    python3 pinocchio_collection.py OURS.json [--table]

OURS.json is the output of `cargo run -p torobo-model --example urdf_dynamics --
--lenient FILE...` (the loader's error, or the joints and g, M, rnea, aba, the pose and Jacobian of every
link frame at seeded random states). Every file is loaded with Pinocchio as a fixed-base model
(`pinocchio.buildModelFromUrdf(file, mimic=True)`: `<mimic>` joints coupled, as ours), the same
states are evaluated, and the largest relative difference max|ours - pin| / max|pin| of each
algorithm is reported, per file (`--table`) and over the collection. Pinocchio's ABA does not
support mimic joints: for those models its reference is solve(M, tau - nle). Exit status 1 when
a file Pinocchio loads is refused by ours (except for a mass matrix that is singular in Pinocchio
too) or a difference exceeds 1e-9.
"""

import json
import sys

import numpy as np
import pinocchio as pin

ALGOS = ("g", "M", "rnea", "aba", "fk", "jac")
BAR = 1e-9


def rel(ours, ref):
    ours, ref = np.asarray(ours, float), np.asarray(ref, float)
    scale = np.max(np.abs(ref)) if ref.size else 0.0
    err = np.max(np.abs(ours - ref)) if ref.size else 0.0
    return err / scale if scale > 0 else err


def pin_load(path):
    try:
        return pin.buildModelFromUrdf(path, mimic=True), None
    except Exception as e:  # Pinocchio raises ValueError / RuntimeError
        return None, str(e).splitlines()[0]


def pin_singular(model):
    """Whether Pinocchio's mass matrix is singular at a random configuration."""
    if model.nv == 0:
        return False
    data = model.createData()
    lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    bad = ~(np.isfinite(lo) & np.isfinite(hi))
    lo[bad], hi[bad] = -1.0, 1.0
    q = pin.randomConfiguration(model, lo, hi)
    M = pin.crba(model, data, q)
    ev = np.linalg.eigvalsh(np.triu(M) + np.triu(M, 1).T)
    return ev[0] <= 1e-12 * ev[-1]


def compare(model, robot):
    """Largest relative difference per algorithm over the robot's cases."""
    data = model.createData()
    names = robot["joints"]
    joints = [model.joints[model.getJointId(n)] for n in names]
    mimic = any(j.shortname() == "JointModelMimic" for j in model.joints)
    vidx = [j.idx_v for j in joints]
    worst = dict.fromkeys(ALGOS, 0.0)

    def to_q(x):
        q = pin.neutral(model)
        for j, xi in zip(joints, x):
            if j.nq == 2:  # continuous joints: (cos, sin)
                q[j.idx_q : j.idx_q + 2] = (np.cos(xi), np.sin(xi))
            else:
                q[j.idx_q] = xi
        return q

    def to_v(x):
        v = np.zeros(model.nv)
        v[vidx] = x
        return v

    singular = pin_singular(model)
    for c in robot["cases"]:
        q, v, a, tau = to_q(c["q"]), to_v(c["v"]), to_v(c["a"]), to_v(c["tau_in"])
        g = pin.computeGeneralizedGravity(model, data, q)[vidx]
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        t = pin.rnea(model, data, q, v, a)[vidx]
        if mimic:
            nle = pin.nonLinearEffects(model, data, q, v)
            qdd = np.linalg.solve(M, tau - nle)[vidx]
        else:
            qdd = pin.aba(model, data, q, v, tau)[vidx]
        Mo = M[np.ix_(vidx, vidx)]
        for k, ref in (("g", g), ("M", Mo), ("rnea", t), ("aba", qdd)):
            if k == "aba" and singular:
                continue  # ABA divides by a zero pivot on both sides: not compared
            worst[k] = max(worst[k], rel(c[k], ref))
        pin.framesForwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        pos, pos_ref, jac, jac_ref = [], [], [], []
        for fr in c["frames"]:
            if not model.existFrame(fr["name"], pin.BODY):
                continue
            fid = model.getFrameId(fr["name"], pin.BODY)
            o = data.oMf[fid]
            pos += fr["pos"] + fr["rot"]
            pos_ref += list(o.translation) + list(o.rotation.flatten())
            if model.nv == 0:
                continue  # Pinocchio's getFrameJacobian crashes on a model without joints
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            jac.append(np.array(fr["jac"]).reshape(6, -1))
            jac_ref.append(J[:, vidx])
        worst["fk"] = max(worst["fk"], rel(pos, pos_ref))
        if jac:
            worst["jac"] = max(worst["jac"], rel(np.hstack(jac), np.hstack(jac_ref)))
    if singular:
        worst["aba"] = float("nan")
    return worst


def main():
    ours = json.load(open(sys.argv[1]))["robots"]
    table = "--table" in sys.argv
    n_pin = n_ours = n_strict = n_singular = 0
    strict_refusals = []
    worst = dict.fromkeys(ALGOS, 0.0)
    worst_file = dict.fromkeys(ALGOS, "")
    failures = []
    if table:
        print("| file | nq | Pinocchio | ours | " + " | ".join(ALGOS) + " |")
        print("|---|---|---|---|" + "---|" * len(ALGOS))
    for r in ours:
        model, pin_err = pin_load(r["file"])
        n_pin += model is not None
        loaded = "error" not in r
        n_ours += loaded
        n_strict += loaded and "strict_error" not in r
        if "strict_error" in r:
            strict_refusals.append(r["strict_error"].split("/")[-1])
        short = "/".join(r["file"].split("/")[-3:])
        if model is None:
            row = f"| {short} | | refused: {pin_err} | " + (
                "loads" if loaded else r["error"].split(": ", 1)[-1]
            )
            if table:
                print(row + " |" + " |" * len(ALGOS))
            continue
        if not loaded:
            if "not positive definite" in r["error"] and pin_singular(model):
                n_singular += 1
                if table:
                    print(f"| {short} | {model.nv} | loads, M singular | refused: {r['error'].split(': ', 1)[-1]} |" + " |" * len(ALGOS))
                continue
            failures.append(f"{short}: Pinocchio loads it, ours refuses: {r['error']}")
            if table:
                print(f"| {short} | {model.nv} | loads | refused: {r['error']} |" + " |" * len(ALGOS))
            continue
        if pin_singular(model):
            n_singular += 1
        w = compare(model, r)
        for k in ALGOS:
            if w[k] > worst[k]:
                worst[k], worst_file[k] = w[k], short
            if w[k] > BAR:
                failures.append(f"{short}: {k} differs by {w[k]:.2e} relative")
        if table:
            cells = " | ".join("M singular" if np.isnan(w[k]) else f"{w[k]:.1e}" for k in ALGOS)
            print(f"| {short} | {len(r['joints'])} | loads | loads | {cells} |")
    print(
        f"pinocchio {pin.__version__}: {len(ours)} files, Pinocchio loads {n_pin}, ours loads "
        f"{n_ours} ({n_strict} with the default physical inertia check, the others with "
        f"InertiaCheck::Lenient)"
    )
    print(f"  loaded with a singular mass matrix (Pinocchio's too; ABA not compared): {n_singular}")
    for s in strict_refusals:
        print("  physical check refuses:", s)
    for k in ALGOS:
        print(f"  {k:5s} max relative difference {worst[k]:.2e}  ({worst_file[k]})")
    for f in failures:
        print("FAIL", f)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
