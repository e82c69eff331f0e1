#!/usr/bin/env python3
"""The tables of docs/fidelity.md from a sweep's per_seed.csv (standard library only).

    python3 docs/fidelity/tables.py docs/fidelity/map/per_seed.csv > tables.md

Groups the simulate jobs by every grid key except the training seed and the profile (or
`network.w`), and reports per group: p(I) after the preroll per profile (mean +- sd
[Student-t 95 % CI] over training seeds), how many training seeds order the profiles as the
paper does (rigid < moderate < flexible) and put the rigid agent lowest, the paired
difference flexible - rigid (mean, 95 % CI, t) over the seeds that have all three profiles,
and the mean switch latency per profile.
"""

import csv
import math
import sys
from collections import defaultdict

# Student-t 0.975 quantiles for 1..30 degrees of freedom.
T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
        2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
        2.060, 2.056, 2.052, 2.048, 2.045, 2.042]
PROFILES = ["rigid", "mod", "flex"]
W_OF = {"0.01": "rigid", "0.001": "mod", "1e-4": "flex", "0.0001": "flex"}
PAIRS = ["AB", "AC", "BA", "BC", "CA", "CB"]


def stats(xs):
    n = len(xs)
    if n == 0:
        return None
    m = sum(xs) / n
    if n == 1:
        return m, float("nan"), float("nan")
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1))
    return m, sd, T975[min(n - 1, 30) - 1] * sd / math.sqrt(n)


def fmt(s, digits=3):
    if s is None:
        return "-"
    m, sd, h = s
    if math.isnan(sd):
        return f"{m:.{digits}f}"
    return f"{m:.{digits}f} ± {sd:.{digits}f} [{m - h:.{digits}f}, {m + h:.{digits}f}]"


def paired(d, short=False):
    """Mean, 95 % CI and t of paired differences over training seeds."""
    ds = stats(d)
    if ds is None or math.isnan(ds[1]):
        return "-"
    if ds[1] > 0:
        tt = f"t = {ds[0] / (ds[1] / math.sqrt(len(d))):.2f}"
    elif ds[0] == 0:
        tt = "no difference in any seed, t undefined"
    else:
        tt = "the same difference in every seed, t undefined"
    if short:
        return f"{ds[0]:+.3f} ({tt})"
    return f"{ds[0]:+.3f} [{ds[0] - ds[2]:+.3f}, {ds[0] + ds[2]:+.3f}], {tt}"


def main(path, measure="p_i_after"):
    rows = [r for r in csv.DictReader(open(path)) if r["status"] == "done"]
    skip = {"job_id", "train_id", "status", "w", "train_seed", "preroll", "train.seed",
            "profile", "network.w"}
    keys = [k for k in rows[0].keys() if "." in k and k not in skip]
    groups = defaultdict(lambda: defaultdict(dict))
    for r in rows:
        prof = r.get("profile") or W_OF.get(r.get("network.w", ""), r.get("network.w"))
        g = tuple(r[k] for k in keys)
        groups[g][int(r["train_seed"])][prof] = r
    print("| " + " | ".join(keys) + " | rigid | moderate | flexible | r < m < f | rigid lowest "
          "| paired: f - r [95 % CI]; m - r; f - m | latency r / m / f |")
    print("|" + "---|" * (len(keys) + 7))
    for g in sorted(groups):
        seeds = groups[g]
        cells = []
        for p in PROFILES:
            cells.append(fmt(stats([float(s[p][measure]) for s in seeds.values() if p in s])))
        full = [s for s in seeds.values() if all(p in s for p in PROFILES)]
        v = [[float(s[p][measure]) for p in PROFILES] for s in full]
        strict = sum(1 for r, m, f in v if r < m < f)
        lowest = sum(1 for r, m, f in v if r < m and r < f)
        diff = paired([f - r for r, _, f in v])
        diff += "; m - r " + paired([m - r for r, m, _ in v], short=True)
        diff += "; f - m " + paired([f - m for _, m, f in v], short=True)
        lat = []
        for p in PROFILES:
            xs = [float(s[p]["median_latency"]) for s in seeds.values()
                  if p in s and s[p]["median_latency"] not in ("", "NaN")]
            lat.append(f"{sum(xs) / len(xs):.0f}" if xs else "-")
        print("| " + " | ".join(g) + " | " + " | ".join(cells)
              + f" | {strict}/{len(v)} | {lowest}/{len(v)} | {diff} | {' / '.join(lat)} |")
    print()
    print("Transitions: training seeds whose regression seeds end on the evidence in the "
          "majority, k/n per pair (rigid; moderate; flexible).")
    print()
    print("| " + " | ".join(keys) + " | " + " | ".join(PAIRS) + " |")
    print("|" + "---|" * (len(keys) + len(PAIRS)))
    for g in sorted(groups):
        seeds = groups[g]
        cells = []
        for pair in PAIRS:
            parts = []
            for p in PROFILES:
                rs = [s[p] for s in seeds.values() if p in s]
                k = sum(1 for r in rs if r[f"{pair}_k"] and 2 * int(r[f"{pair}_k"]) > int(r[f"{pair}_n"]))
                parts.append(f"{k}/{len(rs)}")
            cells.append("; ".join(parts))
        print("| " + " | ".join(g) + " | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    try:
        main(*sys.argv[1:])
    except BrokenPipeError:
        pass
