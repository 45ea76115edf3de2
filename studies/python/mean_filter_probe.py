"""The spec's mean-filter angle a^M (20 rounds of edge-neighbour mean normals and one vertex
update each), recomputed in numpy, unweighted and area-weighted, on clean and noisy copies:
why the noise estimator reads a clean sliver-made CAD part as heavy noise
(docs/evaluation.md, "The 38 validation meshes").

    python studies/python/mean_filter_probe.py star,prusa-mk3-psu-cover-delta,octagonal-pocket,wingnut
"""
import numpy as np, fcl_gpu, sys
from collections import defaultdict
from validation_mesh import find
def fn(V, F):
    n = np.cross(V[F[:,1]]-V[F[:,0]], V[F[:,2]]-V[F[:,0]]); return n, n/np.maximum(np.linalg.norm(n,axis=1,keepdims=True),1e-30)
def mean_filter(V, F, weight=None, iters=20):
    em = defaultdict(list)
    for f, t in enumerate(F):
        for a, b in ((t[0],t[1]),(t[1],t[2]),(t[2],t[0])): em[(min(a,b),max(a,b))].append(f)
    rows, cols = [], []
    for fs in em.values():
        for a in fs:
            for b in fs:
                if a != b: rows.append(a); cols.append(b)
    rows = np.array(rows); cols = np.array(cols)
    X = V.copy()
    vf = np.bincount(F.ravel(), minlength=len(V)).astype(float)
    for _ in range(iters):
        raw, n = fn(X, F)
        w = np.linalg.norm(raw, axis=1, keepdims=True) if weight == "area" else np.ones((len(F), 1))
        s = n * w
        acc = s.copy(); np.add.at(acc, rows, s[cols])
        nf = acc / np.maximum(np.linalg.norm(acc, axis=1, keepdims=True), 1e-30)
        c = X[F].mean(1)
        d = np.zeros_like(X)
        for k in range(3):
            vi = F[:, k]
            step = nf * ((nf * (c - X[vi])).sum(1, keepdims=True))
            np.add.at(d, vi, step)
        X = X + d / np.maximum(vf[:, None], 1)
    return X
for m in sys.argv[1].split(","):
    f = fcl_gpu.read(find(m)); C = f.vertices.astype(np.float64); F = f.faces
    for nz in ["clean", "normal:0.2"]:
        V0 = C if nz == "clean" else fcl_gpu.add_noise(C, F, nz, seed=0)
        _, n0 = fn(V0, F)
        for w in (None, "area"):
            _, nm = fn(mean_filter(V0, F, w), F)
            am = np.degrees(np.arccos(np.clip((n0 * nm).sum(1), -1, 1)))
            print(f"{m:28s} {nz:10s} weight={w}: a^M mean {am.mean():6.2f}  median {np.median(am):6.2f}", flush=True)
