"""Load the three trained profiles, regress intention B against evidence C, and plot the
latent PCA (the High layer's d at the window end, Fig. 6 style) and the joint trajectories.

    python python/examples/regress_b_against_c.py [--runs DIR] [--out docs/figures/python_example.png]

The models are the ones the repository commits (`pvrnn_hri.load_committed`:
crates/experiment/tests/fixtures/models/{rigid,mod,flex}.bin), so the script runs on a fresh
clone; `--runs DIR` takes `DIR/train-{rigid,mod,flex}/model.bin` instead (the run directories
of `cargo xtask reproduce` or `cargo xtask train --all`). The evidence is the recording of
primitive C played back: the first `preroll` calls show B itself (the robot performs its
intention), then C (docs/decisions.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import pvrnn_hri as ph  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
COLORS = {"rigid": "#d62728", "mod": "#2ca02c", "flex": "#1f77b4"}


def regress(
    model: ph.Model, ds: ph.Dataset, steps: int, preroll: int, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """theta_net (steps, 12), the High layer's d at the window end (steps, d), regressed flags."""
    reg = ph.Regressor(model, "B", window=20, iterations=28, w=1e-5, seed=seed)
    own, evidence = ds.sequence("B"), ds.sequence("C")
    thetas: list[np.ndarray] = []
    high: list[np.ndarray] = []
    regressed: list[bool] = []
    for n in range(1, steps + 1):
        src = own if n <= preroll else evidence
        # hri_sim::trial::playback::playback_posture: P[(n + T - 2) % T], the FIFO's
        # phase alignment (docs/error-regression.md), looped.
        theta_hat = src[(n + len(src) - 2) % len(src)]
        thetas.append(reg.step(theta_hat))
        s = reg.state()
        high.append(s["d_window_end"][-1])
        regressed.append(s["regressed"])
    return np.array(thetas), np.array(high), np.array(regressed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default=None,
                    help="run directories DIR/train-<profile>/ (default: the committed models)")
    ap.add_argument("--dataset", default=str(ROOT / "datasets" / "primitives"))
    ap.add_argument("--out", default=str(ROOT / "docs" / "figures" / "python_example.png"))
    ap.add_argument("--steps", type=int, default=120)
    ap.add_argument("--preroll", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()

    ds = ph.Dataset.load(args.dataset)
    models = ph.load_profiles(args.runs) if args.runs else ph.load_committed(ROOT)
    obs, _ = ph.Observer.train(ds)
    results = {p: regress(m, ds, args.steps, args.preroll, args.seed) for p, m in models.items()}

    # A PCA per profile (each network has its own latent space), as in Fig. 6.
    fig = plt.figure(figsize=(15, 8.4))
    grid = fig.add_gridspec(2, 3)
    for i, (p, (theta, high, regressed)) in enumerate(results.items()):
        ax = fig.add_subplot(grid[0, i])
        xy, _, ratio = ph.pca(high, 2)
        pre = slice(0, args.preroll)
        post = slice(args.preroll, None)
        ax.plot(xy[pre, 0], xy[pre, 1], "-", color="0.6", lw=1, label="evidence B (preroll)")
        ax.plot(xy[post, 0], xy[post, 1], "-", color=COLORS[p], lw=1, label="evidence C")
        ax.plot(*xy[args.preroll], "o", color=COLORS[p], ms=6)
        ax.plot(*xy[-1], "s", color=COLORS[p], ms=6)
        ax.set_title(f"{p}: High-layer d at the window end\n(o: evidence turns to C; square: end)")
        ax.set_xlabel(f"PC1 ({ratio[0]:.0%})")
        ax.set_ylabel(f"PC2 ({ratio[1]:.0%})")
        ax.legend(fontsize=8)
    axes = [fig.add_subplot(grid[1, 0:2]), fig.add_subplot(grid[1, 2])]

    t = np.arange(1, args.steps + 1)
    joint = ds.joint_names.index("right_arm_joint4") if "right_arm_joint4" in ds.joint_names else 9
    ax = axes[0]
    for p, (theta, _, _) in results.items():
        ax.plot(t, np.degrees(theta[:, joint]), color=COLORS[p], lw=1.2, label=p)
    for lab, ls in (("B", ":"), ("C", "--")):
        seq = ds.sequence(lab)
        idx = (t + len(seq) - 2) % len(seq)  # the playback's phase (see regress())
        ax.plot(t, np.degrees(seq[idx, joint]), "k", ls=ls, lw=0.8, label=f"{lab} recording")
    ax.axvline(args.preroll, color="grey", lw=0.6)
    ax.set_title(f"theta_net of {ds.joint_names[joint]}")
    ax.set_xlabel("network step (4 Hz)")
    ax.set_ylabel("deg")
    ax.legend(fontsize=8)

    ax = axes[1]
    labels = obs.labels
    for i, (p, (theta, _, _)) in enumerate(results.items()):
        cls = obs.classify_rows(theta)
        ax.plot(t, cls + 0.08 * (i - 1), ".", color=COLORS[p], ms=3, label=p)
        after = cls[args.preroll :]
        print(f"{p:>5}: p(C) after the preroll = {np.mean(after == labels.index('C')):.2f}, "
              f"p(B) = {np.mean(after == labels.index('B')):.2f}")
    ax.set_yticks(range(len(labels)), labels)
    ax.axvline(args.preroll, color="grey", lw=0.6)
    ax.set_title("observer class of theta_net")
    ax.set_xlabel("network step (4 Hz)")
    ax.legend(fontsize=8)

    fig.suptitle("Intention B, evidence C: error regression from Python (pvrnn_hri)")
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(args.out).with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
