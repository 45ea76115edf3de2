"""Models side by side at one pass, no relaxation (the network alone, whatever its noise
estimator would make `--passes auto` and `--relax auto` decide): E_a per mesh and noise kind,
seed 0, CPU backend, the built-in model first. Used for the data ablation's first look at the
sliver-made CAD parts (docs/training.md, "Generation 4").

    fcl-gpu model convert training/gen4/ablation-169.ckpt.safetensors -o abl-169.safetensors
    python studies/python/one_pass_models.py hand-prismatic,star view:0.6@10,normal:0.2 abl-169.safetensors ...
"""

import os
import sys

import numpy as np

import fcl_gpu

from validation_mesh import find


def main():
    meshes, noises = sys.argv[1].split(","), sys.argv[2].split(",")
    models = {"builtin": fcl_gpu.Denoiser(backend="cpu")}
    for path in sys.argv[3:]:
        name = os.path.basename(path).replace(".safetensors", "")
        models[name] = fcl_gpu.Denoiser(fcl_gpu.Model.load(path), backend="cpu")
    for mesh in meshes:
        f = fcl_gpu.read(find(mesh))
        C, F = f.vertices.astype(np.float64), f.faces
        for noise in noises:
            V0 = fcl_gpu.add_noise(C, F, noise, seed=0)
            row = [f"noisy {fcl_gpu.metrics(V0, C, F)['E_a']:.2f}"]
            for name, den in models.items():
                V = den.denoise(V0, F, passes="1", relax="0")
                row.append(f"{name} {fcl_gpu.metrics(V, C, F)['E_a']:.2f}")
            print(mesh, noise, *row, flush=True)


if __name__ == "__main__":
    main()
