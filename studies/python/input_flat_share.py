"""The sliver guard's two signals on noisy copies of validation meshes: the share of long
thin faces (longest edge over its height > 10) and the share of edge-adjacent face pairs
whose *input* normals lie within 2° (no network involved). Noisy copies come from
`fcl-gpu noise --seed 0` (FCL_GPU_BIN, default target/release/fcl-gpu); one line per mesh
and kind ("clean" first), then, per kind, the range over the sliver-made meshes (over a
tenth slivers) and over the rest (docs/method.md, "Long thin triangles and the auto rules").

    python studies/python/input_flat_share.py cow,star,adis16480 normal:0.1,view:0.6@10
"""
import os, subprocess, sys, tempfile
from collections import defaultdict
import numpy as np
from validation_mesh import find

BIN = os.environ.get("FCL_GPU_BIN", "target/release/fcl-gpu")


def load(path):
    v, f = [], []
    for line in open(path):
        if line.startswith("v "):
            v.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            idx = [int(x.split("/")[0]) - 1 for x in line.split()[1:]]
            f += [[idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1)]
    return np.array(v), np.array(f)


def signals(v, f):
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    raw = np.cross(b - a, c - a)
    twice = np.linalg.norm(raw, axis=1)
    ok = twice > 0
    longest = np.max([((a - b) ** 2).sum(1), ((b - c) ** 2).sum(1), ((c - a) ** 2).sum(1)], axis=0)
    slivers = float((longest[ok] / twice[ok] > 10).mean())
    n = np.zeros_like(raw)
    n[ok] = raw[ok] / twice[ok, None]
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    face = np.tile(np.arange(len(f)), 3)
    key = e[:, 0] * (len(v) + 1) + e[:, 1]
    order = np.argsort(key, kind="stable")
    key, face = key[order], face[order]
    same = key[1:] == key[:-1]
    p, q = face[:-1][same], face[1:][same]
    keep = ok[p] & ok[q]
    cos = (n[p[keep]] * n[q[keep]]).sum(1)
    return slivers, float((cos >= np.cos(np.radians(2.0))).mean())


def main(meshes, kinds):
    rows = defaultdict(dict)
    with tempfile.TemporaryDirectory() as tmp:
        noisy = os.path.join(tmp, "noisy.obj")
        for m in meshes:
            clean = find(m)
            sl, flat = signals(*load(clean))
            rows[m]["clean"] = (sl, flat)
            print(f"{m} clean slivers {sl:.3f} flat {flat:.3f}", flush=True)
            for k in kinds:
                subprocess.run([BIN, "-q", "noise", clean, "--noise", k, "--seed", "0", "-o", noisy, "--force"], check=True)
                s, fl = signals(*load(noisy))
                rows[m][k] = (s, fl)
                print(f"{m} {k} slivers {s:.3f} flat {fl:.3f}", flush=True)
    print("\n| kind | sliver-made: flat share | the rest: flat share | the rest: most slivers |\n|---|---|---|---|")
    made = {m for m in rows if rows[m]["clean"][0] > 0.1}
    for k in ["clean"] + kinds:
        a = [rows[m][k][1] for m in made]
        b = [rows[m][k][1] for m in rows if m not in made]
        s = [rows[m][k][0] for m in rows if m not in made]
        fmt = lambda x: f"{min(x):.3f}–{max(x):.3f}" if x else "–"
        print(f"| {k} | {fmt(a)} | {fmt(b)} | {max(s) if s else 0:.3f} |")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1].split(","), sys.argv[2].split(","))
