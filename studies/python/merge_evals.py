"""A 38-mesh eval with some meshes' FCL rows taken from another run: the per-mesh FCL rows
of PATCH.md replace those of BASE.md, and the group rows' FCL E_a (and E_v) are recomputed
as the plain mean over each group's meshes (named in BASE.md's group rows), as
`fcl-gpu eval` forms them. For a change that can only alter some meshes (the sliver guard
fires only on meshes over a tenth slivers), so that only those need re-running. Writes the
merged per-mesh and group tables to stdout, in the form compare_evals.py reads.

    python studies/python/merge_evals.py BASE.md PATCH.md > MERGED.md
"""
import sys
from collections import OrderedDict

from compare_evals import cells


def main(base, patch):
    rows, groups = OrderedDict(), OrderedDict()
    header = None
    for line in open(base, encoding="utf-8"):
        c = cells(line)
        if len(c) < 4:
            continue
        if c[0] == "noise" and c[1] == "group":
            header = c
        elif header is None and c[2] in ("FCL", "noisy", "BNF", "Taubin"):
            rows[(c[0], c[1], c[2])] = c[3:6]
        elif header is not None and not c[0].startswith("---"):
            name = c[1]
            members = name.split(" (", 1)[1].rstrip(")").split(", ") if " (" in name else None
            groups[(c[0], name.split(" (")[0])] = members
    patched = 0
    for line in open(patch, encoding="utf-8"):
        c = cells(line)
        if len(c) >= 6 and c[2] == "FCL" and (c[0], c[1], "FCL") in rows:
            rows[(c[0], c[1], "FCL")] = c[3:6]
            patched += 1
    meshes = list(OrderedDict.fromkeys(m for m, _, _ in rows))
    print("| mesh | noise | method | E_a (°) | E_v (×1e-3) | E_s (×1e-3) |\n|---|---|---|---|---|---|")
    for (m, k, meth), v in rows.items():
        print(f"| {m} | {k} | {meth} | " + " | ".join(v) + " |")
    print("\n| noise | group | FCL E_a | FCL E_v |\n|---|---|---|---|")
    for (noise, group), members in groups.items():
        members = members or meshes
        vals = [rows[(m, noise, "FCL")] for m in members if (m, noise, "FCL") in rows]
        if len(vals) != len(members):
            continue
        ea = sum(float(v[0]) for v in vals) / len(vals)
        ev = sum(float(v[1]) for v in vals) / len(vals)
        print(f"| {noise} | {group} ({', '.join(members)}) | {ea:.2f} | {ev:.4f} |")
    print(f"merged {patched} FCL rows from {patch}", file=sys.stderr)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
