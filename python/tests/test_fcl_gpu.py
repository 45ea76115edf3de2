"""The Python package against the command line and its own contract (run by .ci/run)."""

import os
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import fcl_gpu

REPO = Path(__file__).resolve().parents[2]
CLI = Path(os.environ.get("FCL_GPU_BIN", REPO / "target" / "release" / "fcl-gpu"))


def skip_loudly(reason: str) -> None:
    """Skip, and record it where .ci/run lists every skipped test."""
    skips = os.environ.get("FCL_SKIPS_FILE")
    if skips:
        with open(skips, "a") as f:
            f.write(f"pytest {os.environ.get('PYTEST_CURRENT_TEST', '?').split(' ')[0]}: {reason}\n")
    print(f"\n*** SKIPPED: {reason} ***\n", file=sys.stderr)
    pytest.skip(reason)


def grid(n: int, seed: int = 0, noise: float = 0.2):
    """A bumpy n × n grid of triangles, jittered along z."""
    xs, ys = np.meshgrid(np.arange(n + 1, dtype=np.float64), np.arange(n + 1, dtype=np.float64))
    z = 0.3 * np.sin(xs / 3.0) * np.cos(ys / 4.0)
    v = np.stack([xs.ravel(), ys.ravel(), z.ravel()], axis=1)
    v[:, 2] += np.random.default_rng(seed).normal(0.0, noise, len(v))
    i = np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]
    i = i.ravel()
    f = np.concatenate(
        [np.stack([i, i + 1, i + n + 2], 1), np.stack([i, i + n + 2, i + n + 1], 1)]
    )
    return v.astype(np.float32), f.astype(np.int64)


def write_ply(path: Path, v: np.ndarray, f: np.ndarray) -> None:
    """Binary little-endian PLY: float32 vertices, uchar-counted int faces."""
    head = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    with open(path, "wb") as out:
        out.write(head.encode())
        out.write(np.ascontiguousarray(v, dtype="<f4").tobytes())
        for t in f:
            out.write(struct.pack("<B3i", 3, *(int(x) for x in t)))


def cli(*args: str) -> subprocess.CompletedProcess:
    if not CLI.exists():
        skip_loudly(f"{CLI} not built (cargo build --release)")
    return subprocess.run([str(CLI), *args], capture_output=True, text=True, check=False)


CASES = [
    ({}, []),
    ({"passes": 2, "relax": 0}, ["--passes", "2", "--relax", "0"]),
    ({"passes": 1, "vertex_iters": 20}, ["--passes", "1", "--vertex-iters", "20"]),
    ({"passes": 1, "relax": 1, "tangential": 0.25}, ["--passes", "1", "--relax", "1", "--tangential", "0.25"]),
    ({"method": "bnf"}, ["--method", "bnf"]),
    ({"method": "taubin"}, ["--method", "taubin"]),
]


@pytest.mark.parametrize("options,flags", CASES)
def test_denoise_equals_the_command_line_bit_for_bit(tmp_path, options, flags):
    v, f = grid(24, seed=3)
    src = tmp_path / "in.ply"
    write_ply(src, v, f)
    out = tmp_path / "out.ply"
    r = cli("denoise", str(src), "-o", str(out), "-q", *flags)
    assert r.returncode == 0, r.stderr
    want = fcl_gpu.read(out).vertices
    got = fcl_gpu.denoise(v, f, **options)
    assert got.dtype == np.float32 and got.shape == v.shape
    assert np.array_equal(got, want), np.abs(got - want).max()


def test_denoise_equals_the_command_line_on_the_bundled_obj(tmp_path):
    src = REPO / "assets" / "cube-noisy.obj"
    out = tmp_path / "cube.obj"
    r = cli("denoise", str(src), "-o", str(out), "-q")
    assert r.returncode == 0, r.stderr
    m = fcl_gpu.read(src)
    assert np.array_equal(fcl_gpu.denoise(m.vertices, m.faces), fcl_gpu.read(out).vertices)


def test_add_noise_and_taubin_equal_the_command_line(tmp_path):
    v, f = grid(16, seed=1, noise=0.0)
    src = tmp_path / "clean.ply"
    write_ply(src, v, f)
    noisy = tmp_path / "noisy.ply"
    r = cli("noise", str(src), "-o", str(noisy), "--noise", "iso:0.3", "--seed", "5", "-q")
    assert r.returncode == 0, r.stderr
    assert np.array_equal(fcl_gpu.add_noise(v, f, "iso:0.3", seed=5), fcl_gpu.read(noisy).vertices)


def test_float64_in_float64_out_and_inputs_untouched():
    v, f = grid(12)
    v64 = v.astype(np.float64)
    keep = v64.copy()
    out = fcl_gpu.denoise(v64, f.astype(np.int32))
    assert out.dtype == np.float64 and out.shape == v64.shape
    assert np.array_equal(v64, keep), "the input array is not modified"
    assert np.array_equal(out.astype(np.float32), fcl_gpu.denoise(v, f))


def test_a_denoiser_keeps_its_model_for_many_meshes():
    d = fcl_gpu.Denoiser(backend="cpu")
    assert not d.is_gpu and d.adapter is None
    a, f = grid(10, seed=1)
    b, _ = grid(10, seed=2)
    assert np.array_equal(d.denoise(a, f), fcl_gpu.denoise(a, f, backend="cpu"))
    assert np.array_equal(d.denoise(b, f), fcl_gpu.denoise(b, f, backend="cpu"))
    m = fcl_gpu.Model.builtin()
    assert m.name == "small" and m.parameters > 1000


def test_metrics_match_the_errors_and_noise_raises_them():
    v, f = grid(16, noise=0.0)
    noisy = fcl_gpu.add_noise(v, f, "normal:0.3", seed=0)
    before = fcl_gpu.metrics(noisy, v, f)
    after = fcl_gpu.metrics(fcl_gpu.denoise(noisy, f), v, f)
    assert set(before) >= {"E_a", "E_v", "E_s"}
    assert fcl_gpu.metrics(v, v, f)["E_a"] == 0.0
    assert after["E_a"] < before["E_a"]


def test_noise_stats_tell_per_vertex_noise_from_wide_noise_along_the_view():
    v, f = grid(40, noise=0.0)
    iid = fcl_gpu.noise_stats(fcl_gpu.add_noise(v, f, "normal:0.3", seed=1), v, f)
    wide = fcl_gpu.noise_stats(fcl_gpu.add_noise(v, f, "view:0.5@10+axis:0.4", seed=1), v, f)
    assert abs(iid["rms"] - 0.3) < 0.05 and iid["rms_tangential"] < 0.01
    assert abs(iid["ring_correlation"][1]) < 0.15
    assert wide["axis_share"] > 0.99
    assert wide["ring_correlation"][8] > iid["ring_correlation"][8] + 0.05
    assert set(wide["ring_correlation"]) == {1, 2, 4, 8}
    assert len(wide["axis"]) == 3
    with pytest.raises(ValueError, match="share its vertices|vertices"):
        fcl_gpu.noise_stats(v[:-1], v, f[:1])


def test_bad_input_raises_the_documented_exceptions(tmp_path):
    v, f = grid(6)
    bad_v = v.copy()
    bad_v[3, 1] = np.nan
    cases = [
        (lambda: fcl_gpu.denoise(v[:, :2], f), ValueError, "shape"),
        (lambda: fcl_gpu.denoise(v.astype(np.int32), f), ValueError, "float32 or float64"),
        (lambda: fcl_gpu.denoise(v, f.astype(np.float32)), ValueError, "integer"),
        (lambda: fcl_gpu.denoise(v, f[:, :2]), ValueError, "shape"),
        (lambda: fcl_gpu.denoise(bad_v, f), ValueError, "non-finite"),
        (lambda: fcl_gpu.denoise(v, f + len(v)), ValueError, "vertices"),
        (lambda: fcl_gpu.denoise(v, -f - 1), ValueError, "index"),
        (lambda: fcl_gpu.denoise(v, f[:0]), ValueError, "no triangles"),
        (lambda: fcl_gpu.denoise(v, f, passes=0), ValueError, "passes"),
        (lambda: fcl_gpu.denoise(v, f, passes=10**6), ValueError, "passes"),
        (lambda: fcl_gpu.denoise(v, f, relax=-1), ValueError, "relax"),
        (lambda: fcl_gpu.denoise(v, f, tangential=0.9), ValueError, "tangential"),
        (lambda: fcl_gpu.denoise(v, f, vertex_iters=10**12), ValueError, "vertex"),
        (lambda: fcl_gpu.denoise(v, f, method="nope"), ValueError, "method"),
        (lambda: fcl_gpu.denoise(v, f, backend="nope"), ValueError, "backend"),
        (lambda: fcl_gpu.add_noise(v, f, "weird:1"), ValueError, "unknown kind"),
        (lambda: fcl_gpu.taubin(v, f, mu=-0.1), ValueError, "μ"),
        (lambda: fcl_gpu.read(tmp_path / "missing.obj"), FileNotFoundError, "missing.obj"),
        (lambda: fcl_gpu.Model.load(str(tmp_path / "missing.safetensors")), FileNotFoundError, "missing"),
    ]
    for call, kind, words in cases:
        with pytest.raises(kind) as e:
            call()
        assert words in str(e.value), (words, str(e.value))


def test_no_gpu_with_backend_gpu_is_a_runtime_error():
    env = dict(os.environ, WGPU_BACKEND="gl", VK_ICD_FILENAMES="/nonexistent", WGPU_ADAPTER_NAME="no such adapter")
    code = (
        "import fcl_gpu\n"
        "try:\n"
        "    fcl_gpu.Denoiser(backend='gpu')\n"
        "except RuntimeError as e:\n"
        "    print('RuntimeError', e)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    if "RuntimeError" not in r.stdout:
        skip_loudly(f"an adapter was found even with WGPU_ADAPTER_NAME set to nothing real: {r.stdout} {r.stderr}")
    assert r.stdout.startswith("RuntimeError"), r.stdout + r.stderr


def test_read_and_write_keep_the_file(tmp_path):
    src = REPO / "assets" / "cube-noisy.obj"
    m = fcl_gpu.read(src)
    out = tmp_path / "cube.obj"
    written = m.write(out, fcl_gpu.denoise(m.vertices, m.faces))
    assert [Path(p) for p in written] == [out]
    # Everything but the numbers is as it was: the same lines, the same count of them.
    a = src.read_text().splitlines()
    b = out.read_text().splitlines()
    assert len(a) == len(b)
    assert [x for x in a if not x.startswith("v ")] == [x for x in b if not x.startswith("v ")]
    with pytest.raises(FileExistsError):
        m.write(out, m.vertices)
    with pytest.raises(ValueError, match="input"):
        m.write(src, m.vertices, force=True)
    with pytest.raises(ValueError, match="vertices"):
        m.write(tmp_path / "x.obj", m.vertices[:10])


def test_progress_is_reported_and_an_exception_in_it_stops_the_run():
    v, f = grid(40)
    seen = []
    fcl_gpu.denoise(v, f, passes=2, relax=0, backend="cpu", progress=lambda s, d, t: seen.append((s, d, t)))
    assert seen and all(s == "denoise" for s, _, _ in seen)
    assert [d for _, d, _ in seen] == sorted(d for _, d, _ in seen)
    assert seen[-1][1] == seen[-1][2] == 2 * len(f)

    def stop(stage, done, total):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        fcl_gpu.denoise(v, f, backend="cpu", progress=stop)


def test_the_gil_is_released_while_it_works():
    v, f = grid(60)
    ticks = [0]
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks[0] += 1
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    t0 = time.time()
    fcl_gpu.denoise(v, f, passes=1, relax=0, backend="cpu")
    secs = time.time() - t0
    done.set()
    t.join()
    # A thread that sleeps 1 ms a tick gets hundreds of ticks a second unless the GIL is held.
    assert ticks[0] > 50 * secs, (ticks[0], secs)


def test_ctrl_c_stops_a_long_denoise():
    # The child restores Python's Ctrl-C handler: a runner that starts the suite in the
    # background (SIGINT ignored, inherited by every child) would otherwise leave a terminal
    # user's situation untested and the run would simply finish.
    code = (
        "import signal, sys, numpy as np, fcl_gpu\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "sys.path.insert(0, %r)\n"
        "from test_fcl_gpu import grid\n"
        "v, f = grid(220)\n"
        "print('start', flush=True)\n"
        "try:\n"
        "    fcl_gpu.denoise(v, f, passes=4, relax=0, backend='cpu')\n"
        "    print('finished')\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted')\n"
    ) % str(Path(__file__).parent)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "start"
    time.sleep(1.5)
    t0 = time.time()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=60)
    assert out.strip() == "interrupted", out
    assert time.time() - t0 < 10, "stopped within a few chunks"


def test_the_trimesh_adapter_round_trips():
    try:
        import trimesh
    except ImportError:
        skip_loudly("trimesh is not installed (pip install trimesh)")
    v, f = grid(12)
    mesh = trimesh.Trimesh(vertices=v.astype(np.float64), faces=f, process=False)
    colours = np.tile(np.array([200, 30, 10, 255], dtype=np.uint8), (len(v), 1))
    colours[::7] = [0, 90, 250, 255]
    mesh.visual.vertex_colors = colours
    mesh.metadata["name"] = "grid"
    out = fcl_gpu.denoise_trimesh(mesh)
    assert isinstance(out, trimesh.Trimesh)
    assert np.array_equal(out.faces, mesh.faces)
    assert np.array_equal(out.vertices, fcl_gpu.denoise(v.astype(np.float64), f))
    # Everything but the positions is the input's, and the input is left as it was.
    assert np.array_equal(out.visual.vertex_colors, colours)
    assert out.metadata.get("name") == "grid"
    assert np.array_equal(mesh.vertices, v.astype(np.float64))


def test_the_open3d_adapter_round_trips():
    try:
        import open3d
    except ImportError:
        skip_loudly("open3d is not installed (pip install open3d)")
    v, f = grid(12)
    mesh = open3d.geometry.TriangleMesh(
        open3d.utility.Vector3dVector(v.astype(np.float64)), open3d.utility.Vector3iVector(f)
    )
    out = fcl_gpu.denoise_open3d(mesh)
    assert np.array_equal(np.asarray(out.vertices), fcl_gpu.denoise(v.astype(np.float64), f))


def test_help_says_what_the_command_line_says():
    doc = " ".join(fcl_gpu.denoise.__doc__.split())
    r = cli("denoise", "--help")
    help_text = " ".join(r.stdout.split())
    for words in ["another pass after heavy predicted noise", "noise along the surface"]:
        assert words in doc, words
        assert words in help_text, words


def test_the_folder_example_denoises_each_file_as_denoise_does(tmp_path):
    scans = tmp_path / "scans"
    scans.mkdir()
    v, f = grid(16, seed=5)
    write_ply(scans / "a.ply", v, f)
    (scans / "b.obj").write_bytes((REPO / "assets" / "cube-noisy.obj").read_bytes())
    (scans / "notes.txt").write_text("not a mesh")
    example = REPO / "examples" / "denoise_folder.py"
    run = subprocess.run([sys.executable, str(example), str(scans)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    for name in ["a.ply", "b.obj"]:
        m = fcl_gpu.read(scans / name)
        out = fcl_gpu.read(scans / "denoised" / name)
        assert np.array_equal(out.vertices, fcl_gpu.denoise(m.vertices, m.faces).astype(np.float32))
        assert np.array_equal(out.faces, m.faces)
    assert not (scans / "denoised" / "notes.txt").exists()
    # A second run overwrites nothing.
    before = (scans / "denoised" / "a.ply").read_bytes()
    again = subprocess.run([sys.executable, str(example), str(scans)], capture_output=True, text=True)
    assert again.returncode == 0 and "exists, skipped" in again.stdout
    assert (scans / "denoised" / "a.ply").read_bytes() == before


# Hostile topology (issue 44): each case runs in a child Python under a memory cap
# (setrlimit), so a regression fails the test instead of taking the interpreter down.
HOSTILE = {
    "repeated": "v = np.array([[0,0,0],[1,0,0],[0,1,0]], np.float32); f = np.tile([[0,1,2]], (20000,1))",
    "fan": (
        "n = 20000; a = 2*np.pi*np.arange(n)/n; "
        "v = np.concatenate([[[0,0,0]], np.stack([np.cos(a), np.sin(a), 0.01*np.sin(7*np.arange(n))], 1)]).astype(np.float32); "
        "k = np.arange(n); f = np.stack([np.zeros(n, int), 1+k, 1+(k+1)%n], 1)"
    ),
    "one-vertex": (
        "v = np.array([[0,0,0],[1,0,0],[0,1,0]], np.float32); "
        "f = np.concatenate([np.zeros((200000,3), int), [[0,1,2]]])"
    ),
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_topologies_are_bounded_from_python(name):
    code = (
        "import resource, numpy as np, fcl_gpu\n"
        "resource.setrlimit(resource.RLIMIT_AS, (1_500_000_000, 1_500_000_000))\n"
        "resource.setrlimit(resource.RLIMIT_CPU, (120, 120))\n"
        f"{HOSTILE[name]}\n"
        "out = fcl_gpu.denoise(v, f, passes=1, backend='cpu')\n"
        "assert out.shape == v.shape and np.isfinite(out).all()\n"
        "print('ok')\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and r.stdout.strip() == "ok", f"{name}: {r.returncode} {r.stderr[-2000:]}"


def test_only_degenerate_faces_are_refused_like_an_empty_mesh():
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], np.float32)
    with pytest.raises(ValueError, match="no triangles"):
        fcl_gpu.denoise(v, np.zeros((5_000_000, 3), np.int64))
    with pytest.raises(ValueError, match="no triangles"):
        fcl_gpu.denoise(v, np.array([[0, 1, 2]]))


def test_one_denoiser_and_one_model_serve_many_threads():
    from concurrent.futures import ThreadPoolExecutor

    meshes = [grid(14 + i, seed=i) for i in range(4)]
    model = fcl_gpu.Model.builtin()
    for backend in ["cpu", "gpu"]:
        try:
            d = fcl_gpu.Denoiser(model, backend=backend)
        except RuntimeError as e:
            if os.environ.get("FCL_REQUIRE_GPU") == "1":
                raise
            skip_loudly(f"no GPU for the threaded GPU case: {e}")
        alone = [d.denoise(v, f, passes=1) for v, f in meshes]
        with ThreadPoolExecutor(4) as pool:
            together = list(pool.map(lambda m: d.denoise(m[0], m[1], passes=1), meshes * 2))
        for i, got in enumerate(together):
            assert np.array_equal(got, alone[i % 4]), f"{backend}: mesh {i % 4} differs under threads"
    # One Model shared by Denoisers in several threads.
    with ThreadPoolExecutor(4) as pool:
        shared = list(
            pool.map(lambda m: fcl_gpu.Denoiser(model, backend="cpu").denoise(m[0], m[1], passes=1), meshes)
        )
    for got, (v, f) in zip(shared, meshes):
        assert np.array_equal(got, fcl_gpu.denoise(v, f, passes=1, backend="cpu"))


def test_options_describe_what_denoise_checks():
    o = fcl_gpu.options()
    assert [n for n, _ in o["method"]["choices"]] == ["fcl", "bnf", "taubin"]
    assert [n for n, _ in o["backend"]["choices"]] == ["auto", "gpu", "cpu"]
    v, f = grid(10)
    for key in ["passes", "relax"]:
        lo, hi = o[key]["min"], o[key]["max"]
        assert o[key]["default"] == "auto" and lo <= 1 <= hi
        fcl_gpu.denoise(v, f, backend="cpu", **{key: lo})
        with pytest.raises(ValueError, match=key):
            fcl_gpu.denoise(v, f, backend="cpu", **{key: hi + 1})
    with pytest.raises(ValueError, match="'fcl', 'bnf' or 'taubin'"):
        fcl_gpu.denoise(v, f, method="x")


def test_details_say_what_the_summary_line_says(tmp_path):
    v, f = grid(24, seed=3)
    d = fcl_gpu.Denoiser(backend="cpu")
    out, info = d.denoise(v, f, details=True)
    assert np.array_equal(out, d.denoise(v, f))
    src = tmp_path / "in.ply"
    write_ply(src, v, f)
    r = cli("denoise", str(src), "-o", str(tmp_path / "out.ply"), "--backend", "cpu")
    assert f"{info['passes']} pass" in r.stderr + r.stdout
    assert info["faces"] == len(f) and info["backend"] == "CPU" and info["method"] == "fcl"
    _, fixed = d.denoise(v, f, passes=2, details=True)
    assert fixed["passes"] == 2
    _, b = d.denoise(v, f, method="bnf", details=True)
    assert b["passes"] is None and b["method"] == "bnf"


def test_details_carry_the_command_lines_warnings():
    # A box stretched 60 times along x: its long sides are slivers, which FCL can distort.
    box = fcl_gpu.read(REPO / "assets" / "cube.obj")
    V, F = box.vertices.astype(np.float64) * np.array([60.0, 1.0, 1.0]), box.faces
    den = fcl_gpu.Denoiser(backend="cpu")
    _, info = den.denoise(V, F, details=True)
    assert any("long thin triangles" in w for w in info["warnings"]), info
    # Nearly clean as it is, the auto rules give way to one plain pass.
    assert info["passes"] == 1 and info["relaxed"] is False, info
    # The default model hands it to the built-in model for long thin triangles, as the
    # command line does: the same vertices as naming that model's file.
    assert info["slivers_model"] is True, info
    out = den.denoise(V, F)
    named = fcl_gpu.Denoiser(
        fcl_gpu.Model.load(str(REPO / "assets" / "models" / "fcl-small-slivers.safetensors")),
        backend="cpu",
    )
    _, named_info = named.denoise(V, F, details=True)
    assert named_info["slivers_model"] is False, named_info
    assert np.allclose(out, named.denoise(V, F), atol=1e-6 * np.ptp(V, axis=0).max())
    _, plain = den.denoise(box.vertices, F, details=True)
    assert plain["slivers_model"] is False, plain
    _, info = den.denoise(V, F, method="bnf", details=True)
    assert info["slivers_model"] is None
    assert not any("long thin" in w for w in info["warnings"]), info
