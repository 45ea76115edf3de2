"""Denoise every mesh file in a folder from Python, keeping everything else in each file.

    python examples/denoise_folder.py SCANS_DIR [OUT_DIR]

One `Denoiser` holds the model and the device for all the files; each output keeps the
input's materials, UVs and other data (only the positions are rewritten) and goes to
OUT_DIR (default: SCANS_DIR/denoised), never over an existing file. Needs the package:
`pip install ./python` (see the README, "Python").
"""

import sys
import time
from pathlib import Path

import fcl_gpu

EXTENSIONS = {".obj", ".ply", ".off", ".stl", ".glb", ".gltf"}


def main() -> int:
    if len(sys.argv) not in (2, 3):
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    src = Path(sys.argv[1])
    out_dir = Path(sys.argv[2]) if len(sys.argv) == 3 else src / "denoised"
    files = sorted(p for p in src.iterdir() if p.suffix.lower() in EXTENSIONS and p.is_file())
    if not files:
        print(f"no mesh files in {src}", file=sys.stderr)
        return 1
    out_dir.mkdir(parents=True, exist_ok=True)
    denoiser = fcl_gpu.Denoiser()  # the built-in model; backend "auto": a GPU if there is one
    print(f"{len(files)} files on {denoiser.adapter or 'the CPU'}")
    failed = 0
    for path in files:
        target = out_dir / path.name
        if target.exists():
            print(f"{path.name}: {target} exists, skipped")
            continue
        try:
            mesh = fcl_gpu.read(path)
            t0 = time.perf_counter()
            vertices = denoiser.denoise(mesh.vertices, mesh.faces)
            mesh.write(target, vertices)
        except (ValueError, OSError, RuntimeError) as e:
            print(f"{path.name}: {e}", file=sys.stderr)
            failed += 1
            continue
        print(f"{path.name}: {len(mesh.faces)} faces, {time.perf_counter() - t0:.1f} s -> {target}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
