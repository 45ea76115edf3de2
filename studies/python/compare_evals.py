"""Compares the FCL column of `fcl-gpu eval` group rows across runs.

Reads the group tables (`| noise | group | ... FCL E_a ...`) of each markdown file that
`scripts/eval-validation` wrote, and prints, per noise and group (all 38, CAD, organic,
scanned), each run's FCL E_a, its ratio to the first run's, and its ratio to min(BNF,
Taubin) where some file carries the classic filters (a full-method run).

    python studies/python/compare_evals.py BASE.md CANDIDATE.md [MORE.md ...]
"""

import sys

GROUPS = ("all 38", "CAD", "organic", "scanned")


def cells(line):
    """The cells of one markdown table row, bold marks removed."""
    return [c.strip().strip("*") for c in line.strip().strip("|").split("|")]


def read(path):
    """{(noise, group): {column: value}} from one eval markdown file's group tables."""
    rows, header = {}, None
    for line in open(path, encoding="utf-8"):
        c = cells(line)
        if len(c) < 3:
            continue
        if c[0] == "noise" and c[1] == "group":
            header = c
            continue
        if header is None or c[0].startswith("---"):
            continue
        group = c[1].split(" (")[0]
        if group not in GROUPS:
            continue
        try:
            rows[(c[0], group)] = {h: float(v) for h, v in zip(header[2:], c[2:])}
        except ValueError:
            continue
    return rows


def main(paths):
    runs = [read(p) for p in paths]
    classic = {}
    for run in runs:
        for key, cols in run.items():
            if "BNF E_a" in cols and "Taubin E_a" in cols:
                classic[key] = min(cols["BNF E_a"], cols["Taubin E_a"])
    names = [p.rsplit("/", 1)[-1].removesuffix(".md") for p in paths]
    head = ["noise", "group", "min(BNF,Taubin)"]
    for i, n in enumerate(names):
        head += [n] if i == 0 else [n, "÷ first"]
    head += [f"{n} ÷ classic" for n in names]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    noises = []
    for key in runs[0]:
        if key[0] not in noises:
            noises.append(key[0])
    for noise in noises:
        for group in GROUPS:
            key = (noise, group)
            if any(key not in r for r in runs):
                continue
            vals = [r[key]["FCL E_a"] for r in runs]
            c = classic.get(key)
            cells = [noise, group, f"{c:.2f}" if c else "–"]
            for i, v in enumerate(vals):
                cells += [f"{v:.2f}"] if i == 0 else [f"{v:.2f}", f"{v / vals[0]:.3f}"]
            cells += [f"{v / c:.3f}" if c else "–" for v in vals]
            print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(sys.argv[1:])
