#!/usr/bin/env python3
"""Writes NRL's data set for the side-by-side timing: datasets/primitives' A, B, C as
`primitive_{0,1,2}_0.csv` (degrees, no header, the 12 learned joints), and `props.d` with
NRLDATA replaced by the output directory.

    python3 crates/mtrnn-cells/tools/nrl_bench/data.py OUT
"""
import csv
import math
import os
import sys

here = os.path.dirname(os.path.abspath(__file__))
root = os.path.abspath(os.path.join(here, "../../../.."))


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = os.path.abspath(sys.argv[1])
    os.makedirs(os.path.join(out, "dataset"), exist_ok=True)
    os.makedirs(os.path.join(out, "model"), exist_ok=True)
    for i, name in enumerate("ABC"):
        path = os.path.join(root, "datasets", "primitives", f"{name}.csv")
        with open(path) as f:
            rows = list(csv.reader(f))
        header, rows = rows[0], rows[1:]
        if len(header) != 12 or any(len(r) != 12 for r in rows):
            sys.exit(f"{path}: expected 12 columns (the learned joints) in every row")
        dst = os.path.join(out, "dataset", f"primitive_{i}_0.csv")
        with open(dst + ".tmp", "w") as f:
            for r in rows:
                f.write(",".join(repr(math.degrees(float(v))) for v in r) + "\n")
        os.replace(dst + ".tmp", dst)
    with open(os.path.join(here, "props.d")) as f:
        props = f.read().replace("NRLDATA", out)
    with open(os.path.join(out, "props.d"), "w") as f:
        f.write(props)
    print(f"wrote {out}/dataset/primitive_{{0,1,2}}_0.csv and {out}/props.d")


if __name__ == "__main__":
    main()
