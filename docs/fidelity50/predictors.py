#!/usr/bin/env python3
"""What makes a model compliant: the exploratory analysis of docs/fidelity-plan.md section 7.

Reads only committed files: the raw results (docs/fidelity50/raw/sim/*/results.json and their
manifests: the trained model's final KL per layer, reconstruction error and generation MSE,
and its Sim p(I)) and docs/fidelity50/predictors_window.csv (the prior's sigma per layer where
the evidence changes and the mean a-update over the first window after it, per job: `cargo
xtask sweep predictors docs/fidelity50/raw --out docs/fidelity50/predictors_window.csv`), and
writes docs/fidelity50/predictors.{md,csv,png,svg}:

- Spearman's rho of each predictor with Sim p(I), pooled over every model and within each
  profile (pooled over the variants), Holm over the predictors within each scope;
- the best predictor (largest pooled |rho|): Sim p(I) against it, coloured by w;
- mediation over the default model (free-running prior, NRL's gradient): p ~ log10 w and
  p ~ log10 w + log10 KL (top layer, then both layers); the indirect effect (total - direct)
  with a bootstrap 95 % CI over training seeds (2,000 resamples, seed 7).

Exploratory, as the plan declares: explanations, not confirmations. A job missing from
predictors_window.csv is an error (rerun the command above after copying new jobs).

    python3 docs/fidelity50/predictors.py [--raw docs/fidelity50/raw] [--out docs/fidelity50]
"""

import argparse
import csv
import glob
import json
import math
import os
import sys
from collections import defaultdict

import numpy as np
from scipy import stats

PROFILES = ["rigid", "mod", "flex"]
PROFILE_NAMES = {"rigid": "rigid", "mod": "moderate", "flex": "flexible"}
PREDICTORS = [
    ("log10_kl_low", "log10 final KL, Low layer"),
    ("log10_kl_high", "log10 final KL, High layer"),
    ("recon", "final reconstruction error"),
    ("gen_mse", "generation MSE"),
    ("sigma_p_low", "prior sigma at the change, Low layer"),
    ("sigma_p_high", "prior sigma at the change, High layer"),
    ("a_update", "mean a-update, first window after the change"),
]
DEFAULT_VARIANT = "nrl"


def load(raw):
    models = []
    for path in sorted(glob.glob(os.path.join(raw, "sim", "*", "results.json"))):
        d = os.path.dirname(path)
        with open(os.path.join(d, "manifest.json")) as f:
            man = json.load(f)
        if man.get("status") != "done":
            continue
        with open(path) as f:
            r = json.load(f)
        tf = r["train_final"]
        kl = tf["kl"]
        if len(kl) != 2 or min(kl) <= 0:
            sys.exit(f"{path}: expected two positive final KL values, got {kl}")
        models.append(
            {
                "job_id": r["job_id"],
                "variant": man["values"]["network.gradient"],
                "profile": r["profile"],
                "w": float(r["w"]),
                "seed": int(r["train_seed"]),
                "p_i": float(r["p_i"]),
                "log10_kl_low": math.log10(kl[0]),
                "log10_kl_high": math.log10(kl[1]),
                "recon": float(tf["recon"]),
                "gen_mse": float(tf["gen_mse"]),
            }
        )
    if not models:
        sys.exit(f"{raw}: no finished simulate jobs")
    window = os.path.join(os.path.dirname(os.path.abspath(raw)), "predictors_window.csv")
    with open(window) as f:
        rows = {r["job_id"]: r for r in csv.DictReader(f)}
    for m in models:
        r = rows.get(m["job_id"])
        if r is None:
            sys.exit(f"{window}: no row for job {m['job_id']} (rerun `cargo xtask sweep predictors`)")
        m["sigma_p_low"] = float(r["sigma_p_0"])
        m["sigma_p_high"] = float(r["sigma_p_1"])
        m["a_update"] = float(r["a_update"])
    return models


def holm(pvals):
    order = sorted(range(len(pvals)), key=lambda i: pvals[i])
    out, run = [0.0] * len(pvals), 0.0
    for rank, i in enumerate(order):
        run = max(run, min(1.0, (len(pvals) - rank) * pvals[i]))
        out[i] = run
    return out


def correlations(models):
    rows = []
    scopes = [("pooled", models)] + [
        (PROFILE_NAMES[p], [m for m in models if m["profile"] == p]) for p in PROFILES
    ]
    for scope, ms in scopes:
        y = [m["p_i"] for m in ms]
        for key, name in PREDICTORS:
            rho, p = stats.spearmanr([m[key] for m in ms], y)
            rows.append({"scope": scope, "predictor": key, "name": name, "n": len(ms),
                         "rho": float(rho), "p": float(p)})
    pooled = [r for r in rows if r["scope"] == "pooled"]
    within = [r for r in rows if r["scope"] != "pooled"]
    for group in (pooled, within):
        for r, h in zip(group, holm([r["p"] for r in group])):
            r["holm"] = h
    return rows


def ols(y, cols):
    x = np.column_stack([np.ones(len(y))] + cols)
    beta, *_ = np.linalg.lstsq(x, np.asarray(y), rcond=None)
    return beta


def mediation(models, rng, resamples=2000):
    ms = [m for m in models if m["variant"] == DEFAULT_VARIANT]
    by_seed = defaultdict(list)
    for m in ms:
        by_seed[m["seed"]].append(m)
    seeds = sorted(s for s, v in by_seed.items() if len(v) == len(PROFILES))

    def effects(sample):
        y = [m["p_i"] for m in sample]
        lw = [math.log10(m["w"]) for m in sample]
        hi = [m["log10_kl_high"] for m in sample]
        lo = [m["log10_kl_low"] for m in sample]
        total = ols(y, [lw])[1]
        direct_hi = ols(y, [lw, hi])[1]
        direct_both = ols(y, [lw, lo, hi])[1]
        return total, direct_hi, direct_both

    sample = [m for s in seeds for m in by_seed[s]]
    t, dh, db = effects(sample)
    boot = []
    for _ in range(resamples):
        pick = rng.choice(seeds, size=len(seeds), replace=True)
        boot.append(effects([m for s in pick for m in by_seed[s]]))
    boot = np.array(boot)
    ci = lambda v: (float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5)))
    out = {"n_models": len(sample), "n_seeds": len(seeds), "total": t, "total_ci": ci(boot[:, 0])}
    for name, direct, col in (("top layer", dh, 1), ("both layers", db, 2)):
        ind = boot[:, 0] - boot[:, col]
        out[name] = {"direct": direct, "direct_ci": ci(boot[:, col]),
                     "indirect": t - direct, "indirect_ci": ci(ind)}
    return out


def verdict(m):
    ind_out = not (m["indirect_ci"][0] <= 0 <= m["indirect_ci"][1])
    dir_out = not (m["direct_ci"][0] <= 0 <= m["direct_ci"][1])
    if ind_out and not dir_out:
        return "mediated"
    if ind_out and dir_out:
        return "partly mediated"
    return "not mediated"


def figure(models, best, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    name = dict(PREDICTORS)[best]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ws = sorted({m["w"] for m in models})
    cmap = plt.get_cmap("viridis")
    for ax, variant in zip(axes, sorted({m["variant"] for m in models})):
        ms = [m for m in models if m["variant"] == variant]
        for i, w in enumerate(ws):
            sel = [m for m in ms if m["w"] == w]
            ax.scatter([m[best] for m in sel], [m["p_i"] for m in sel], s=18,
                       color=cmap(i / max(1, len(ws) - 1)), label=f"w = {w:g}", alpha=0.8)
        rho, p = stats.spearmanr([m[best] for m in ms], [m["p_i"] for m in ms])
        ax.set_title(f"gradient {variant}: {len(ms)} models, Spearman rho {rho:+.2f}")
        if best.startswith("sigma") or best == "a_update":
            ax.set_xscale("log")
        ax.set_xlabel(name + (" (log scale)" if ax.get_xscale() == "log" else ""))
        ax.set_ylabel("Sim p(I)")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Compliance against the best predictor (exploratory, plan section 7)")
    fig.tight_layout()
    for ext in ("png", "svg"):
        fig.savefig(os.path.join(out, f"predictors.{ext}"), dpi=110)


def write_atomic(path, text):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--raw", default=os.path.join(here, "raw"))
    ap.add_argument("--out", default=here)
    args = ap.parse_args()
    models = load(args.raw)
    rows = correlations(models)
    pooled = [r for r in rows if r["scope"] == "pooled"]
    best = max(pooled, key=lambda r: abs(r["rho"]))["predictor"]
    med = mediation(models, np.random.default_rng(7))
    figure(models, best, args.out)

    lines = []
    with open(os.path.join(args.out, "predictors.csv.tmp"), "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=["scope", "predictor", "n", "rho", "p", "holm"])
        wr.writeheader()
        for r in rows:
            wr.writerow({k: r[k] for k in wr.fieldnames})
    os.replace(os.path.join(args.out, "predictors.csv.tmp"), os.path.join(args.out, "predictors.csv"))

    variants = defaultdict(int)
    for m in models:
        variants[m["variant"]] += 1
    lines.append("# What makes a model compliant (exploratory; docs/fidelity-plan.md section 7)\n")
    lines.append(
        f"{len(models)} trained models of the confirmatory sweep with their simulate job done "
        f"({', '.join(f'{v}: {n}' for v, n in sorted(variants.items()))}; of the grid's 300), read "
        "from docs/fidelity50/raw. Exploratory: explanations, not confirmations. Written by "
        "`python3 docs/fidelity50/predictors.py`.\n"
    )
    lines.append("## Spearman's rho with Sim p(I)\n")
    lines.append(f"Pooled: every model (both variants, all profiles), Holm over the {len(PREDICTORS)} "
                 "predictors. Within profile: the models of one profile (both variants), Holm over "
                 f"the {3 * len(PREDICTORS)} within-profile tests.\n")
    lines.append("| predictor | scope | n | rho | p | Holm p |")
    lines.append("|---|---|---|---|---|---|")
    for r in rows:
        lines.append(f"| {r['name']} | {r['scope']} | {r['n']} | {r['rho']:+.3f} | "
                     f"{r['p']:.2g} | {r['holm']:.2g} |")
    lines.append("")
    lines.append(f"Best predictor (largest pooled |rho|): **{dict(PREDICTORS)[best]}** "
                 "(figure: predictors.png).\n")
    lines.append("## Mediation by the final KL (default model)\n")
    lines.append(
        f"Models of the default variant (free-running prior, NRL's gradient) whose seed has all "
        f"three profiles: {med['n_models']} models, {med['n_seeds']} seeds. Least squares; "
        "indirect effect = total - direct effect of log10 w; bootstrap over training seeds "
        "(2,000 resamples, numpy seed 7), 95 % percentile CIs.\n"
    )
    lo, hi = med["total_ci"]
    lines.append(f"Total effect of log10 w on Sim p(I): {med['total']:+.3f} [{lo:+.3f}, {hi:+.3f}] "
                 "per decade of w.\n")
    lines.append("| KL in the model | direct effect of log10 w [95 % CI] | indirect (via KL) [95 % CI] | reading |")
    lines.append("|---|---|---|---|")
    for name in ("top layer", "both layers"):
        m = med[name]
        lines.append(
            f"| {name} | {m['direct']:+.3f} [{m['direct_ci'][0]:+.3f}, {m['direct_ci'][1]:+.3f}] | "
            f"{m['indirect']:+.3f} [{m['indirect_ci'][0]:+.3f}, {m['indirect_ci'][1]:+.3f}] | "
            f"{verdict(m)} |"
        )
    lines.append("")
    lines.append(
        "The prior's sigma is the mean over a layer's units of Eq. 4's sigma at the window-end "
        "state of the first call given the new evidence; the a-update is the mean absolute "
        "change of the window's a-variables by one call's regression, over the W calls after the "
        "change; both averaged over the job's 6 pairs and its regression seeds. Not computed: "
        "the fidelity-w grid's models (their committed per-seed table has no final KL).\n"
    )
    write_atomic(os.path.join(args.out, "predictors.md"), "\n".join(lines))
    print(f"wrote predictors.md, predictors.csv, predictors.png, predictors.svg ({len(models)} models)")


if __name__ == "__main__":
    main()
