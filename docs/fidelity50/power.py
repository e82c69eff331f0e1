"""Power of the plan's primary test (docs/fidelity-plan.md, section 4).

A paired two-sided t-test over n training seeds of the difference flexible - rigid in p(I).
Effect sizes d_z = mean / sd of the paired differences, from issue 23's numbers for the
protocol's Simulation row of the default model:
  seeds 11-20: +0.123, t = 1.68  ->  sd = 0.123 * sqrt(10) / 1.68
  seeds 1-20:  +0.187, t = 3.35  ->  sd = 0.187 * sqrt(20) / 3.35
Run: python3 docs/fidelity50/power.py (needs scipy).
"""
import math

from scipy import stats


def sd_from_t(mean, t, n):
    return mean * math.sqrt(n) / t


def power(d, n, alpha):
    df = n - 1
    crit = stats.t.ppf(1 - alpha / 2, df)
    nc = d * math.sqrt(n)
    return stats.nct.sf(crit, df, nc) + stats.nct.cdf(-crit, df, nc)


def n_for(d, alpha, target):
    n = 3
    while power(d, n, alpha) < target:
        n += 1
    return n


effects = {
    "fresh seeds 11-20": 0.123 / sd_from_t(0.123, 1.68, 10),
    "seeds 1-20": 0.187 / sd_from_t(0.187, 3.35, 20),
    "half the fresh effect": 0.5 * 0.123 / sd_from_t(0.123, 1.68, 10),
}
alphas = {"Holm step 1 of 4 (0.0125)": 0.05 / 4, "unadjusted (0.05)": 0.05}
print("| effect | d_z | alpha | power n=10 | n=20 | n=50 | n for 80 % | n for 90 % |")
print("|---|---|---|---|---|---|---|---|")
for name, d in effects.items():
    for aname, a in alphas.items():
        print(
            f"| {name} | {d:.3f} | {aname} | {power(d, 10, a):.2f} | {power(d, 20, a):.2f} "
            f"| {power(d, 50, a):.2f} | {n_for(d, a, 0.8)} | {n_for(d, a, 0.9)} |"
        )
