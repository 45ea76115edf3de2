"""Rewrites the README's "all 38" rows with another model's FCL columns.

The classic filters' columns (noisy, BNF, Taubin) do not depend on the model, so they come
from a full-method 38-mesh run (CLASSIC.md, `scripts/eval-validation --noise …`), and the FCL
columns (E_a, E_v, mean P) from FCL-only runs of the model (`scripts/eval-validation
--methods fcl --model M --noise …`). The best of each metric is bold again, as `fcl-gpu eval`
marks it. Edits README.md in place; prints each row it wrote.

    python3 studies/python/readme_all38.py CLASSIC.md FCL.md [FCL2.md ...]
"""

import sys

from compare_evals import cells


def group_rows(path):
    """{noise: {column: value}} of the "all 38" group rows of one eval markdown file."""
    rows, header = {}, None
    for line in open(path, encoding="utf-8"):
        c = cells(line)
        if len(c) >= 3 and c[0] == "noise" and c[1] == "group":
            header = c
        elif header and len(c) == len(header) and c[1] == "all 38":
            rows[c[0]] = dict(zip(header, c))
    return rows


def bold_min(values):
    """The cells, the smallest number bold."""
    best = min(float(v) for v in values)
    return [f"**{v}**" if float(v) == best else v for v in values]


def main(classic_path, fcl_paths):
    classic = group_rows(classic_path)
    fcl = {}
    for p in fcl_paths:
        fcl.update(group_rows(p))
    lines = open("README.md", encoding="utf-8").read().split("\n")
    written = 0
    for i, line in enumerate(lines):
        c = cells(line)
        if len(c) < 6 or c[1] != "all 38" or c[0] not in fcl or c[0] not in classic:
            continue
        k, f = classic[c[0]], fcl[c[0]]
        ea = bold_min([k["noisy E_a"], k["BNF E_a"], k["Taubin E_a"], f["FCL E_a"]])
        if len(c) == 11:  # the per-vertex table: E_a, E_v and the mean pass count
            ev = bold_min([k["noisy E_v"], k["BNF E_v"], k["Taubin E_v"], f["FCL E_v"]])
            new = [c[0], "**all 38**", *ea, *ev, f["FCL mean P"]]
        elif len(c) == 6:  # the sensor-like table: E_a only
            new = [c[0], "**all 38**", *ea]
        else:
            continue
        lines[i] = "| " + " | ".join(new) + " |"
        print(lines[i])
        written += 1
    open("README.md", "w", encoding="utf-8").write("\n".join(lines))
    print(f"rewrote {written} rows", file=sys.stderr)


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2:])
