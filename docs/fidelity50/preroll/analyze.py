"""Issue 23 section 4, the declared test of docs/fidelity-plan.md section 8: why the preroll is needed.

    python3 docs/fidelity50/preroll/analyze.py collect SWEEP_DIR   # writes per_seed.csv, runs.csv
    python3 docs/fidelity50/preroll/analyze.py                     # tests.md, sim_p_i.{png,svg}

`collect` reads a sweep output directory of docs/fidelity50/preroll/grid.toml
(`sim/<job>/manifest.json`, `results.json`) and writes, next to this script, per_seed.csv (one
row per trained model and condition: Sim p(I) = `p_i`, the fraction of the 300 measured steps
classed as the evidence, mean over 6 pairs x 3 regression seeds; `p_i_after`, the same after the
preroll) and runs.csv (one row per pair and regression seed). The analysis reads per_seed.csv
only: per condition the paired t-test of flexible - rigid over the training seeds (two-sided,
df = n - 1), Holm over (a)-(c), (d) beside them, and the plan's declared reading. Needs numpy,
scipy, matplotlib.
"""
import csv
import json
import math
import os
import sys

import numpy as np
from scipy import stats

HERE = os.path.dirname(os.path.abspath(__file__))
PROFILES = ["rigid", "mod", "flex"]
NAMES = {"rigid": "rigid", "mod": "moderate", "flex": "flexible"}
SEEDS = list(range(21, 41))
CONDITIONS = {
    "a": "(a) preroll 0",
    "b": "(b) preroll 0 + burn-in 20",
    "c": "(c) preroll 0 + first a-slot frozen",
    "d": "(d) preroll 20",
}
ALPHA = 0.05
WITHIN = 0.10


def condition(sim):
    """The condition of a job's simulate config, or None."""
    pre, burn, freeze = sim.get("preroll"), sim.get("burn_in", 0), sim.get("freeze_first_a", False)
    if pre == 0 and burn == 0 and not freeze:
        return "a"
    if pre == 0 and burn == 20 and not freeze:
        return "b"
    if pre == 0 and burn == 0 and freeze:
        return "c"
    if pre == 20 and burn == 0 and not freeze:
        return "d"
    return None


def collect(root):
    rows, runs = [], []
    sim = os.path.join(root, "sim")
    for job in sorted(os.listdir(sim)):
        d = os.path.join(sim, job)
        try:
            man = json.load(open(os.path.join(d, "manifest.json")))
            res = json.load(open(os.path.join(d, "results.json")))
        except (OSError, ValueError):
            continue
        if man.get("status") != "done":
            continue
        cfg = man["config"]
        if cfg["train"]["network"].get("gradient") != "nrl":
            continue
        c = condition(cfg["simulate"])
        seed = int(res["train_seed"])
        if c is None or seed not in SEEDS or res.get("profile") not in PROFILES:
            continue
        rows.append({"condition": c, "profile": res["profile"], "train_seed": seed,
                     "job_id": job, "train_id": res["train_id"], "commit": man.get("git_commit", ""),
                     "preroll": cfg["simulate"]["preroll"],
                     "burn_in": cfg["simulate"].get("burn_in", 0),
                     "freeze_first_a": str(cfg["simulate"].get("freeze_first_a", False)).lower(),
                     "p_i": repr(res["p_i"]), "p_i_after": repr(res["p_i_after"])})
        for r in res["runs"]:
            runs.append({"condition": c, "profile": res["profile"], "train_seed": seed,
                         "intention": r["intention"], "evidence": r["evidence"], "seed": r["seed"],
                         "p_i": repr(r["p_i"]), "p_i_after": repr(r["p_i_after"]),
                         "matched": str(r["matched"]).lower(),
                         "switch_step": "" if r.get("switch_step") is None else r["switch_step"]})
    key = lambda r: (r["condition"], PROFILES.index(r["profile"]), r["train_seed"])
    rows.sort(key=key)
    runs.sort(key=lambda r: key(r) + (r["intention"], r["evidence"], r["seed"]))
    for name, data in (("per_seed.csv", rows), ("runs.csv", runs)):
        with open(os.path.join(HERE, name), "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(data[0].keys()), lineterminator="\n")
            w.writeheader()
            w.writerows(data)
    print(f"{len(rows)} models, {len(runs)} runs")


def holm(pvals):
    """Holm-adjusted p-values, in the input order."""
    order = sorted(range(len(pvals)), key=lambda i: pvals[i])
    adj, run = [0.0] * len(pvals), 0.0
    for k, i in enumerate(order):
        run = max(run, (len(pvals) - k) * pvals[i])
        adj[i] = min(1.0, run)
    return adj


def paired(x, y):
    """Paired t of x - y: mean, sd, 95 % CI, t, p, Wilcoxon p, n."""
    d = np.asarray(x) - np.asarray(y)
    n = len(d)
    m, sd = float(d.mean()), float(d.std(ddof=1))
    half = stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n)
    t = m / (sd / math.sqrt(n)) if sd > 0 else math.nan
    p = float(2 * stats.t.sf(abs(t), n - 1)) if sd > 0 else math.nan
    wp = float(stats.wilcoxon(d).pvalue) if np.any(d != 0) else math.nan
    return {"mean": m, "sd": sd, "lo": m - half, "hi": m + half, "t": t, "p": p, "wp": wp, "n": n}


def describe(v):
    v = np.asarray(v)
    n = len(v)
    m, sd = float(v.mean()), float(v.std(ddof=1))
    half = stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n)
    return m, m - half, m + half


def analyze():
    data = {}
    with open(os.path.join(HERE, "per_seed.csv")) as f:
        for r in csv.DictReader(f):
            data[(r["condition"], r["profile"], int(r["train_seed"]))] = r
    missing = [(c, p, s) for c in CONDITIONS for p in PROFILES for s in SEEDS if (c, p, s) not in data]
    if missing:
        sys.exit(f"per_seed.csv lacks {len(missing)} models, e.g. {missing[:3]}: the test needs all")
    val = lambda c, p, col: [float(data[(c, p, s)][col]) for s in SEEDS]
    out = ["# Why the preroll is needed: the declared test (docs/fidelity-plan.md section 8)", "",
           "Default model (free-running prior, NRL's gradient), training seeds 21-40, Sim p(I) "
           "(fraction of the measured steps classed as the evidence h; mean over the 6 pairs x 3 "
           "regression seeds). Paired over the 20 seeds; t two-sided, df = 19; Holm over (a)-(c); "
           "Wilcoxon signed-rank beside it (no verdict). Written by "
           "`python3 docs/fidelity50/preroll/analyze.py`.", ""]
    for col, title in (("p_i", "Sim p(I) (`p_i`, all measured steps: the declared outcome)"),
                       ("p_i_after", "Sim p(I) after the preroll (`p_i_after`, descriptive)")):
        res = {c: paired(val(c, "flex", col), val(c, "rigid", col)) for c in CONDITIONS}
        adj = holm([res[c]["p"] for c in "abc"])
        for c, a in zip("abc", adj):
            res[c]["holm"] = a
        res["d"]["holm"] = math.nan
        out += [f"## {title}", "",
                "| condition | rigid | moderate | flexible | flexible - rigid [95 % CI] | sd | t | p | Holm p | Wilcoxon p | flex > rigid seeds |",
                "|---|---|---|---|---|---|---|---|---|---|---|"]
        for c, name in CONDITIONS.items():
            cells = []
            for p in PROFILES:
                m, lo, hi = describe(val(c, p, col))
                cells.append(f"{m:.3f} [{lo:.3f}, {hi:.3f}]")
            r = res[c]
            wins = sum(f > g for f, g in zip(val(c, "flex", col), val(c, "rigid", col)))
            holm_s = "-" if math.isnan(r["holm"]) else f"{r['holm']:.4f}"
            out.append(f"| {name} | {' | '.join(cells)} | {r['mean']:+.3f} [{r['lo']:+.3f}, {r['hi']:+.3f}] "
                       f"| {r['sd']:.3f} | {r['t']:.2f} | {r['p']:.4f} | {holm_s} | {r['wp']:.4f} | {wins}/20 |")
        out.append("")
        if col == "p_i":
            dm = res["d"]["mean"]
            out.append("Declared reading: a condition of (b), (c) counts when its flexible - rigid is "
                       f"significant after Holm (alpha {ALPHA}) with flexible > rigid and its mean is "
                       f"within {WITHIN:.2f} of (d)'s ({dm:+.3f}).")
            out.append("")
            hits = []
            for c in "bc":
                r = res[c]
                sig = r["holm"] < ALPHA and r["mean"] > 0
                close = abs(r["mean"] - dm) <= WITHIN
                out.append(f"- {CONDITIONS[c]}: significant after Holm: {'yes' if sig else 'no'} "
                           f"(Holm p = {r['holm']:.4f}); |difference - (d)| = {abs(r['mean'] - dm):.3f} "
                           f"({'within' if close else 'not within'} {WITHIN:.2f}).")
                if sig and close:
                    hits.append(c)
            verdict = ("the preroll is a workaround for the window start" if hits else
                       "the preroll is a protocol assumption (the robot must first perform its own intention)")
            out += ["", f"**Reading: {verdict}**" + (f" (condition {', '.join(hits)})." if hits else "."), ""]
            out.append("Descriptive: (b) against (d) per training seed (Pearson r; mean and largest |b - d|):")
            out.append("")
            for p in PROFILES:
                b, d = np.array(val("b", p, col)), np.array(val("d", p, col))
                out.append(f"- {NAMES[p]}: r = {np.corrcoef(b, d)[0, 1]:.3f}, mean |b - d| = "
                           f"{np.abs(b - d).mean():.3f}, largest {np.abs(b - d).max():.3f}")
            db = np.array(val("b", "flex", col)) - np.array(val("b", "rigid", col))
            dd = np.array(val("d", "flex", col)) - np.array(val("d", "rigid", col))
            out += [f"- flexible - rigid: r = {np.corrcoef(db, dd)[0, 1]:.3f}", ""]
            figure(val)
    with open(os.path.join(HERE, "tests.md"), "w") as f:
        f.write("\n".join(out) + "\n")
    print("\n".join(out))


def figure(val):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    colors = {"rigid": "#c0392b", "mod": "#7f8c8d", "flex": "#2471a3"}
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [3, 1.4]})
    rng = np.random.default_rng(0)
    for i, c in enumerate(CONDITIONS):
        for j, p in enumerate(PROFILES):
            x0 = i + (j - 1) * 0.25
            v = val(c, p, "p_i")
            ax.scatter(x0 + rng.uniform(-0.06, 0.06, len(v)), v, s=12, color=colors[p], alpha=0.7,
                       label=NAMES[p] if i == 0 else None)
            ax.plot([x0 - 0.1, x0 + 0.1], [np.mean(v)] * 2, color="black", lw=2)
        d = np.array(val(c, "flex", "p_i")) - np.array(val(c, "rigid", "p_i"))
        bx.scatter(i + rng.uniform(-0.1, 0.1, len(d)), d, s=12, color="#2471a3", alpha=0.7)
        m, lo, hi = describe(d)
        bx.errorbar(i + 0.25, m, yerr=[[m - lo], [hi - m]], fmt="o", color="black", capsize=3)
    labels = [CONDITIONS[c].replace(" + ", "\n+ ") for c in CONDITIONS]
    ax.set_xticks(range(len(CONDITIONS)), labels, fontsize=8)
    ax.set_ylabel("Sim p(I) (per training seed)")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("Sim p(I) per profile, training seeds 21-40 (bar: mean)", fontsize=10)
    bx.axhline(0, color="grey", lw=0.8)
    bx.set_xticks(range(len(CONDITIONS)), list(CONDITIONS), fontsize=9)
    bx.set_ylabel("flexible - rigid (paired)")
    bx.set_title("paired difference, mean [95 % CI]", fontsize=10)
    fig.tight_layout()
    for ext in ("png", "svg"):
        fig.savefig(os.path.join(HERE, f"sim_p_i.{ext}"), dpi=130)


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "collect":
        collect(sys.argv[2])
    elif len(sys.argv) == 1:
        analyze()
    else:
        sys.exit(__doc__)
