"""The declared analysis of docs/fidelity-plan.md (issue 23), run on the sweep's raw results.

    python3 docs/fidelity50/analyze.py DIR [--out OUTDIR] [--allow-partial]

DIR is a sweep output directory of docs/configs/fidelity50.toml (or the committed copy
docs/fidelity50/raw): it reads `sim/<job>/manifest.json` and `sim/<job>/results.json` only.
Writes OUTDIR/tests.md (every declared test of sections 4-5), OUTDIR/per_model.csv (one row per
trained model), OUTDIR/variance.md (section 6) and OUTDIR/strip_<outcome>.{png,svg}. Without
--allow-partial it refuses to test an incomplete grid (section 10: no optional stopping).
Needs numpy, scipy, matplotlib.
"""
import argparse
import csv
import json
import math
import os
import sys
from collections import defaultdict

import numpy as np
from scipy import stats

PROFILES = ["rigid", "mod", "flex"]
NAMES = {"rigid": "rigid", "mod": "moderate", "flex": "flexible"}
VARIANTS = ["nrl", "exact"]
VNAME = {"nrl": "default (free-running, NRL's gradient)", "exact": "exact (free-running, exact gradient)"}
SEEDS = list(range(21, 71))
PAPER = {"sim": {"rigid": 0.466, "mod": 0.761, "flex": 0.843},
         "effort": {"rigid": 1.84, "mod": 1.83, "flex": 1.97},
         # Table II, trials 1-3 with the one subject: the mean of the three trials
         "human": {"rigid": (0.122 + 0.274 + 0.302) / 3, "mod": (0.562 + 0.705 + 0.590) / 3,
                   "flex": (0.245 + 0.394 + 0.405) / 3}}
OUTCOMES = {
    "sim": "Sim p(I)",
    "proto": "Protocol Sim p(I)",
    "human": "Human p(I)",
    "human1": "Human p(I), trial 1",
    "human2": "Human p(I), trial 2",
    "human3": "Human p(I), trial 3",
    "effort": "Effort (N m)",
}


def load(root):
    """{(variant, profile, seed): record} from the done jobs under root/sim."""
    models = {}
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
        keys = man.get("values") or {}
        variant = str(keys.get("network.gradient", "")).strip('"')
        profile = res.get("profile")
        seed = int(res["train_seed"])
        if variant not in VARIANTS or profile not in PROFILES:
            continue
        rec = {"job": job, "sim": res["p_i"], "runs": res["runs"],
               "final": res.get("train_final") or {}}
        proto = res.get("protocol")
        rec["proto"] = proto["p_i"] if proto else math.nan
        rec["proto_trials"] = (proto or {}).get("trials", [])
        ht = res.get("human_trials", [])
        for t in (1, 2, 3):
            v = [h["p_i"] for h in ht if h["trial"] == t]
            rec[f"human{t}"] = float(np.mean(v)) if v else math.nan
        rec["human"] = float(np.mean([rec[f"human{t}"] for t in (1, 2, 3)]))
        rec["effort"] = float(np.mean([h["effort_mean"] for h in ht])) if ht else math.nan
        models[(variant, profile, seed)] = rec
    return models


def complete_seeds(models, variant):
    return [s for s in SEEDS if all((variant, p, s) in models for p in PROFILES)]


def holm(pvals):
    """Holm-adjusted p-values, in the input order."""
    m = len(pvals)
    order = sorted(range(m), key=lambda i: pvals[i])
    adj = [0.0] * m
    run = 0.0
    for k, i in enumerate(order):
        run = max(run, min(1.0, (m - k) * pvals[i]))
        adj[i] = run
    return adj


def paired(d):
    """Mean, 95 % CI, t, p (two-sided paired t) and the Wilcoxon p of differences d."""
    d = np.asarray(d, float)
    n = len(d)
    m = float(d.mean())
    sd = float(d.std(ddof=1)) if n > 1 else math.nan
    se = sd / math.sqrt(n) if n > 1 else math.nan
    h = stats.t.ppf(0.975, n - 1) * se if n > 1 else math.nan
    if n > 1 and sd > 0:
        t = m / se
        p = 2 * stats.t.sf(abs(t), n - 1)
    else:
        t, p = math.nan, (1.0 if m == 0 else 0.0)
    try:
        pw = float(stats.wilcoxon(d).pvalue) if np.any(d != 0) else 1.0
    except ValueError:
        pw = math.nan
    return {"n": n, "mean": m, "sd": sd, "lo": m - h, "hi": m + h, "t": t, "p": p, "p_wilcoxon": pw}


def diff(models, variant, outcome, a, b, seeds):
    return [models[(variant, a, s)][outcome] - models[(variant, b, s)][outcome] for s in seeds]


def declared_tests(models):
    """Sections 4's families P and S and section 5's verdicts."""
    seeds = {v: complete_seeds(models, v) for v in VARIANTS}
    P = []
    for v, o, name in [("nrl", "proto", "P1"), ("nrl", "sim", "P2"),
                       ("exact", "proto", "P3"), ("exact", "sim", "P4")]:
        P.append((name, v, o, "flex", "rigid"))
    S = []
    k = 1
    for a, b in [("mod", "rigid"), ("flex", "mod")]:
        for v in VARIANTS:
            for o in ("sim", "proto"):
                S.append((f"S{k}", v, o, a, b))
                k += 1
    for a, b in [("mod", "flex"), ("mod", "rigid")]:
        for v in VARIANTS:
            S.append((f"S{k}", v, "human", a, b))
            k += 1
    trend = []
    for v in VARIANTS:
        trend.append((f"S{k}", v))
        k += 1
    for v in VARIANTS:
        S.append((f"S{k}", v, "effort", "mod", "flex"))
        k += 1
    out = {}
    for fam, tests in (("P", P), ("S", S)):
        rows = []
        for name, v, o, a, b in tests:
            r = paired(diff(models, v, o, a, b, seeds[v]))
            rows.append(dict(r, name=name, variant=v, outcome=o, a=a, b=b))
        if fam == "S":
            for name, v in trend:
                d = [np.mean([models[(v, p, s)]["human3"] - models[(v, p, s)]["human1"] for p in PROFILES])
                     for s in seeds[v]]
                r = paired(d)
                rows.append(dict(r, name=name, variant=v, outcome="human3-human1", a="trial 3", b="trial 1"))
            rows.sort(key=lambda r: int(r["name"][1:]))
        adj = holm([r["p"] for r in rows])
        for r, q in zip(rows, adj):
            r["p_holm"] = q
            r["significant"] = q < 0.05
        out[fam] = rows
    return out, seeds


def verdicts(tests):
    P = {r["name"]: r for r in tests["P"]}
    S = {(r["variant"], r["outcome"], r["a"], r["b"]): r for r in tests["S"]}
    out = {}
    for v, (pa, pb) in (("nrl", ("P1", "P2")), ("exact", ("P3", "P4"))):
        prim = [P[pa], P[pb]]
        if any(r["significant"] and r["mean"] < 0 for r in prim):
            out[v] = "contradicted"
        elif not all(r["significant"] and r["mean"] > 0 for r in prim):
            out[v] = "not reproduced"
        else:
            order = [S[(v, "proto", "mod", "rigid")], S[(v, "proto", "flex", "mod")]]
            if all(r["significant"] and r["mean"] > 0 for r in order) and P[pa]["mean"] >= 0.377 / 2:
                out[v] = "reproduced"
            else:
                out[v] = "weak"
        h = [S[(v, "human", "mod", "flex")], S[(v, "human", "mod", "rigid")]]
        if any(r["significant"] and r["mean"] < 0 for r in h):
            out[v + " human"] = "contradicted"
        elif all(r["significant"] and r["mean"] > 0 for r in h):
            out[v + " human"] = "reproduced"
        else:
            out[v + " human"] = "not reproduced"
        e = S[(v, "effort", "mod", "flex")]
        out[v + " effort"] = ("reproduced" if e["significant"] and e["mean"] < 0 else
                              "contradicted" if e["significant"] and e["mean"] > 0 else "not reproduced")
    return out


def wilson(k, n):
    if n == 0:
        return (math.nan, math.nan)
    z = 1.959964
    c = (k + z * z / 2) / (n + z * z)
    h = z * math.sqrt(k * (n - k) / n + z * z / 4) / (n + z * z)
    return (c - h, c + h)


def describe(models, seeds):
    lines = []
    for v in VARIANTS:
        ss = seeds[v]
        lines.append(f"\n### {VNAME[v]}: {len(ss)} seeds with all three profiles\n")
        lines.append("| outcome | rigid | moderate | flexible | most compliant r / m / f (Wilson 95 %) | r < m < f |")
        lines.append("|---|---|---|---|---|---|")
        for o, oname in OUTCOMES.items():
            cells = []
            for p in PROFILES:
                x = np.array([models[(v, p, s)][o] for s in ss])
                if len(x) > 1:
                    h = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
                    cells.append(f"{x.mean():.3f} ± {x.std(ddof=1):.3f} [{x.mean() - h:.3f}, {x.mean() + h:.3f}]")
                else:
                    cells.append("-")
            best = defaultdict(int)
            order = 0
            for s in ss:
                vals = [models[(v, p, s)][o] for p in PROFILES]
                if o == "effort":
                    continue
                top = max(vals)
                winners = [p for p, x in zip(PROFILES, vals) if x == top]
                for p in winners:
                    best[p] += 1 / len(winners)
                order += vals[0] < vals[1] < vals[2]
            if o == "effort":
                most, strict = "-", "-"
            else:
                n = len(ss)
                most = " / ".join(
                    f"{best[p]:.0f} ({wilson(round(best[p]), n)[0]:.2f}-{wilson(round(best[p]), n)[1]:.2f})"
                    for p in PROFILES)
                strict = f"{order}/{n}"
            lines.append(f"| {oname} | " + " | ".join(cells) + f" | {most} | {strict} |")
    return "\n".join(lines)


def variance(models, seeds, rng):
    """Section 6: variance components of one run's p(I) and of a model's mean."""
    lines = ["| variant | outcome | profile | training seed | seed x pair | within (regression or trial seed) | share of the model mean's variance from the training seed [95 % bootstrap] |",
             "|---|---|---|---|---|---|---|"]
    for v in VARIANTS:
        ss = seeds[v]
        for o in ("sim", "proto"):
            for p in PROFILES:
                y = []
                for s in ss:
                    m = models[(v, p, s)]
                    if o == "sim":
                        runs = [(r["intention"] + r["evidence"], r["p_i"]) for r in m["runs"]
                                if r["intention"] != r["evidence"]]
                    else:
                        runs = [(t["intention"] + t["target"], t["p_i"]) for t in m["proto_trials"]]
                    by = defaultdict(list)
                    for k, x in runs:
                        by[k].append(x)
                    y.append([by[k] for k in sorted(by)])
                if not y or not y[0] or any(len(c) < 2 for row in y for c in row):
                    lines.append(f"| {v} | {OUTCOMES[o]} | {NAMES[p]} | - | - | - | no per-run data |")
                    continue
                try:
                    arr = np.array(y, float)  # seeds x pairs x reps
                except ValueError:
                    lines.append(f"| {v} | {OUTCOMES[o]} | {NAMES[p]} | - | - | - | unequal designs |")
                    continue

                def comps(a):
                    n_s, n_p, n_r = a.shape
                    a = a - a.mean(axis=(0, 2), keepdims=True)  # the pair as a fixed effect
                    within = a.var(axis=2, ddof=1).mean()
                    cell = a.mean(axis=2)
                    seed_m = cell.mean(axis=1)
                    inter = (cell - seed_m[:, None]).var(ddof=1) * (n_s * n_p - 1) / ((n_s - 1) * (n_p - 1)) \
                        if n_p > 1 else 0.0
                    inter = max(inter - within / n_r, 0.0)
                    seed = max(seed_m.var(ddof=1) - inter / n_p - within / (n_p * n_r), 0.0)
                    mean_var = seed + inter / n_p + within / (n_p * n_r)
                    return seed, inter, within, seed / mean_var if mean_var > 0 else math.nan

                s0, i0, w0, sh = comps(arr)
                boot = []
                for _ in range(2000):
                    idx = rng.integers(0, arr.shape[0], arr.shape[0])
                    boot.append(comps(arr[idx])[3])
                lo, hi = np.nanpercentile(boot, [2.5, 97.5])
                lines.append(f"| {v} | {OUTCOMES[o]} | {NAMES[p]} | {s0:.4f} | {i0:.4f} | {w0:.4f} | "
                             f"{sh:.2f} [{lo:.2f}, {hi:.2f}] |")
    return "\n".join(lines)


def strip(models, seeds, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    colors = {"rigid": "#d62728", "mod": "#2ca02c", "flex": "#1f77b4"}
    for o in ("sim", "proto", "human", "effort"):
        fig, axes = plt.subplots(2, 2, figsize=(11, 8))
        for col, v in enumerate(VARIANTS):
            ss = seeds[v]
            ax = axes[0][col]
            rng = np.random.default_rng(0)
            for i, p in enumerate(PROFILES):
                x = np.array([models[(v, p, s)][o] for s in ss])
                ax.scatter(i + rng.uniform(-0.15, 0.15, len(x)), x, s=12, color=colors[p], alpha=0.7)
                if len(x) > 1:
                    h = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
                    ax.errorbar(i + 0.3, x.mean(), yerr=h, fmt="o", color="black", capsize=4)
                key = "sim" if o == "proto" else o
                ax.scatter([i + 0.3], [PAPER[key][p]], marker="*", s=120, color="gold",
                           edgecolor="black", zorder=3, label="paper" if i == 0 else None)
            ax.set_xticks(range(3), [NAMES[p] for p in PROFILES])
            ax.set_title(f"{OUTCOMES[o]}: {VNAME[v]}, n = {len(ss)} seeds", fontsize=9)
            ax.legend(fontsize=8)
            ax = axes[1][col]
            pairs = [("flex", "rigid"), ("mod", "rigid"), ("flex", "mod")]
            for i, (a, b) in enumerate(pairs):
                d = np.array(diff(models, v, o, a, b, ss))
                ax.scatter(i + np.random.default_rng(1).uniform(-0.15, 0.15, len(d)), d, s=12, color="gray", alpha=0.7)
                if len(d) > 1:
                    r = paired(d)
                    ax.errorbar(i + 0.3, r["mean"], yerr=[[r["mean"] - r["lo"]], [r["hi"] - r["mean"]]],
                                fmt="o", color="black", capsize=4)
            ax.axhline(0, color="black", lw=0.8)
            ax.set_xticks(range(3), [f"{NAMES[a]} - {NAMES[b]}" for a, b in pairs])
            ax.set_title("paired differences over seeds, mean and paired 95 % CI", fontsize=9)
        fig.tight_layout()
        for ext in ("png", "svg"):
            fig.savefig(os.path.join(out, f"strip_{o}.{ext}"), dpi=110)
        plt.close(fig)


def exploratory():
    """Plan section 4, descriptive: the exploratory seeds beside the confirmatory ones (no test).

    Seeds 1-10 from docs/fidelity/default/per_seed.csv (the spec's regression pass); seeds
    11-20 were measured for issue 23 and only their summary is on record (the issue's table)."""
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fidelity", "default", "per_seed.csv")
    try:
        rows = [r for r in csv.DictReader(open(path)) if r["simulate.regressor.pass"] == "spec"]
    except OSError:
        return ""
    by = {(r["profile"], int(r["train_seed"])): r for r in rows}
    seeds = sorted({s for _, s in by if all((p, s) in by for p in PROFILES)})
    lines = ["\n### Exploratory seeds (default model, never pooled with the above)\n",
             "| seeds | outcome | rigid | moderate | flexible | flexible - rigid (paired) |", "|---|---|---|---|---|---|"]
    for col, oname in (("p_i", "Sim p(I)"), ("protocol_p_i", "Protocol Sim p(I)")):
        x = {p: np.array([float(by[(p, s)][col]) for s in seeds]) for p in PROFILES}
        r = paired(x["flex"] - x["rigid"])
        lines.append(f"| {seeds[0]}-{seeds[-1]} ({len(seeds)}) | {oname} | " +
                     " | ".join(f"{x[p].mean():.3f}" for p in PROFILES) +
                     f" | {r['mean']:+.3f} [{r['lo']:+.3f}, {r['hi']:+.3f}], t = {r['t']:.2f} |")
    lines.append("| 11-20 (10; issue 23) | Protocol Sim p(I) | 0.639 | 0.680 | 0.762 | +0.123 [-0.043, +0.289], t = 1.68 |")
    return "\n".join(lines)


def fmt_test(r):
    return (f"| {r['name']} | {r['variant']} | {OUTCOMES.get(r['outcome'], r['outcome'])} | "
            f"{NAMES.get(r['a'], r['a'])} - {NAMES.get(r['b'], r['b'])} | {r['n']} | "
            f"{r['mean']:+.3f} [{r['lo']:+.3f}, {r['hi']:+.3f}] | {r['t']:.2f} | {r['p']:.2g} | "
            f"{r['p_holm']:.2g} | {'yes' if r['significant'] else 'no'} | {r['p_wilcoxon']:.2g} |")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--out", default=None)
    ap.add_argument("--allow-partial", action="store_true")
    a = ap.parse_args()
    out = a.out or os.path.join(a.dir, "analysis")
    os.makedirs(out, exist_ok=True)
    models = load(a.dir)
    seeds = {v: complete_seeds(models, v) for v in VARIANTS}
    n_done = len(models)
    if not a.allow_partial and any(len(seeds[v]) < len(SEEDS) for v in VARIANTS):
        sys.exit(f"{a.dir}: {n_done} of {len(SEEDS) * 6} models done "
                 f"({', '.join(f'{v}: {len(seeds[v])} complete seeds' for v in VARIANTS)}); "
                 "the plan tests only the complete grid (--allow-partial to override)")
    with open(os.path.join(out, "per_model.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["variant", "profile", "train_seed", "job_id"] + list(OUTCOMES) +
                   ["final_recon", "final_kl_1", "final_kl_2", "final_gen_mse"])
        for (v, p, s), m in sorted(models.items()):
            fin = m["final"]
            kl = fin.get("kl", [math.nan, math.nan])
            w.writerow([v, p, s, m["job"]] + [m[o] for o in OUTCOMES] +
                       [fin.get("recon"), kl[0], kl[1] if len(kl) > 1 else "", fin.get("gen_mse")])
    tests, seeds = declared_tests(models)
    head = ("| test | variant | outcome | difference | n | mean [95 % CI] | t | p | p (Holm) | "
            "significant | p (Wilcoxon) |\n|---|---|---|---|---|---|---|---|---|---|---|")
    text = ["# Declared tests (docs/fidelity-plan.md)", "",
            f"{n_done} models; complete seeds: " + ", ".join(f"{v} {len(seeds[v])}" for v in VARIANTS), "",
            "## Primary family P (Holm over 4)", "", head] + [fmt_test(r) for r in tests["P"]] + \
           ["", "## Secondary family S (Holm over 16)", "", head] + [fmt_test(r) for r in tests["S"]] + \
           ["", "## Verdicts (section 5)", ""] + [f"- {k}: **{v}**" for k, v in verdicts(tests).items()] + \
           ["", "## Descriptive", describe(models, seeds), exploratory()]
    open(os.path.join(out, "tests.md"), "w").write("\n".join(text) + "\n")
    open(os.path.join(out, "variance.md"), "w").write(
        "# Variance components (docs/fidelity-plan.md section 6)\n\n" +
        variance(models, seeds, np.random.default_rng(0)) + "\n")
    strip(models, seeds, out)
    print(open(os.path.join(out, "tests.md")).read())


if __name__ == "__main__":
    main()
