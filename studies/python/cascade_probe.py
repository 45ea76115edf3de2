"""A cascade against the repeat of one model (issue 42, item 4): pass 1 with the first
model (the built-in one unless FIRST is given), then the later passes with the second
(`training/gen4/cascade.sh`'s, or any model), against each model alone for the same pass
count, and against the first's defaults. E_a per mesh and noise, seed 0, CPU backend, no
relaxation (every arm sees the same input to pass 2).

    python studies/python/cascade_probe.py SECOND cow,joint,star normal:0.1,iso:0.4 [PASSES [FIRST]]
"""

import sys

import numpy as np

import fcl_gpu

from validation_mesh import find


def denoiser(path):
    """A CPU denoiser with the model at `path`, or the built-in one for `builtin`."""
    return fcl_gpu.Denoiser(None if path == "builtin" else fcl_gpu.Model.load(path), backend="cpu")


def main():
    second_path, meshes, noises = sys.argv[1], sys.argv[2].split(","), sys.argv[3].split(",")
    passes = int(sys.argv[4]) if len(sys.argv) > 4 else 3
    first_path = sys.argv[5] if len(sys.argv) > 5 else "builtin"
    first, second = denoiser(first_path), denoiser(second_path)
    for mesh in meshes:
        f = fcl_gpu.read(find(mesh))
        C, F = f.vertices.astype(np.float64), f.faces
        for noise in noises:
            V0 = fcl_gpu.add_noise(C, F, noise, seed=0)
            e_a = lambda V: fcl_gpu.metrics(V, C, F)["E_a"]
            one = first.denoise(V0, F, passes="1", relax="0")
            row = {
                "noisy": e_a(V0),
                "defaults": e_a(first.denoise(V0, F)),
                "pass 1": e_a(one),
                f"repeat x{passes}": e_a(first.denoise(V0, F, passes=str(passes), relax="0")),
                f"second x{passes}": e_a(second.denoise(V0, F, passes=str(passes), relax="0")),
                f"cascade 1+{passes - 1}": e_a(second.denoise(one, F, passes=str(passes - 1), relax="0")),
            }
            print(mesh, noise, " ".join(f"{k}={v:.2f}" for k, v in row.items()), flush=True)


if __name__ == "__main__":
    main()
