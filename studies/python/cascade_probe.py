"""A cascade against the repeat of one model (issue 42, item 4): pass 1 with the built-in
model, then the later passes with the cascade's second model (`training/gen4/cascade.sh`),
against the built-in model alone for the same pass count, and against its defaults. E_a per
mesh and noise, seed 0, CPU backend, no relaxation (both arms see the same input to pass 2).

    python studies/python/cascade_probe.py training/gen4/cascade.safetensors cow,joint,star normal:0.1,iso:0.4 [3]
"""

import sys

import numpy as np

import fcl_gpu

from validation_mesh import find


def main():
    second_path, meshes, noises = sys.argv[1], sys.argv[2].split(","), sys.argv[3].split(",")
    passes = int(sys.argv[4]) if len(sys.argv) > 4 else 3
    first = fcl_gpu.Denoiser(backend="cpu")
    second = fcl_gpu.Denoiser(fcl_gpu.Model.load(second_path), backend="cpu")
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
                f"cascade 1+{passes - 1}": e_a(second.denoise(one, F, passes=str(passes - 1), relax="0")),
            }
            print(mesh, noise, " ".join(f"{k}={v:.2f}" for k, v in row.items()), flush=True)


if __name__ == "__main__":
    main()
