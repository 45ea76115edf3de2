"""Reach probe (issue 42, item 3): can the built-in model see noise ten edges wide if it is
given more reach? Two cheap forms, measured before any kernel is written:

- ``proxy``: FCL on a coarse proxy (the noisy mesh simplified by quadric error to 1/R of its
  faces, ``fast_simplification``), the proxy's correction carried to the fine vertices
  (Gaussian weights over the 8 nearest proxy vertices), then FCL's usual passes;
- ``passes``: more work on the fine mesh (8 or 16 passes, 40 vertex iterations).

E_a (degrees) per mesh and noise kind, seed 0, CPU backend, against the noisy mesh, FCL's
defaults and Taubin. Results and the decision: docs/method.md, "Reach".

    pip install numpy scipy fast-simplification  (and the fcl_gpu wheel)
    python studies/python/reach_probe.py proxy joint,star corr:0.9@10,normal:0.2 [4,16]
    python studies/python/reach_probe.py passes star,girl corr:0.9@10,view:0.6@10
"""

import sys

import numpy as np

import fcl_gpu

from validation_mesh import find


def carry(fine, proxy, delta, k=8):
    """The proxy's per-vertex correction at the fine vertices (smooth weights, k nearest)."""
    from scipy.spatial import cKDTree

    dist, idx = cKDTree(proxy).query(fine, k=k)
    h = np.maximum(dist[:, -1:], 1e-12)
    w = np.exp(-2.0 * (dist / h) ** 2)
    w /= w.sum(1, keepdims=True)
    return (delta[idx] * w[..., None]).sum(1)


def main():
    mode, meshes, noises = sys.argv[1], sys.argv[2].split(","), sys.argv[3].split(",")
    ratios = [float(r) for r in (sys.argv[4] if len(sys.argv) > 4 else "4,16").split(",")]
    den = fcl_gpu.Denoiser(backend="cpu")
    e_a = lambda V, C, F: fcl_gpu.metrics(V, C, F)["E_a"]
    for mesh in meshes:
        f = fcl_gpu.read(find(mesh))
        C, F = f.vertices.astype(np.float64), f.faces
        for noise in noises:
            V0 = fcl_gpu.add_noise(C, F, noise, seed=0)
            row = {"noisy": e_a(V0, C, F), "fcl": e_a(den.denoise(V0, F), C, F),
                   "taubin": e_a(fcl_gpu.taubin(V0, F), C, F)}
            if mode == "proxy":
                import fast_simplification

                for r in ratios:
                    Vp, Fp = fast_simplification.simplify(V0.astype(np.float32), F.astype(np.int32), 1 - 1 / r)
                    V1 = V0 + carry(V0, Vp, den.denoise(Vp, Fp) - Vp)
                    row[f"proxy{r:g}-only"] = e_a(V1, C, F)
                    row[f"proxy{r:g}+fcl"] = e_a(den.denoise(V1, F), C, F)
            else:
                for passes, iters in (("8", None), ("8", 40), ("16", 40)):
                    kw = {"passes": passes, **({"vertex_iters": iters} if iters else {})}
                    row[f"P{passes}/v{iters or 'default'}"] = e_a(den.denoise(V0, F, **kw), C, F)
            print(mesh, len(F), noise, " ".join(f"{k}={v:.2f}" for k, v in row.items()), flush=True)


if __name__ == "__main__":
    main()
