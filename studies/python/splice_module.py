"""Writes a model whose tensors of one sub-network (a name prefix: `mn.` is the noise
estimator) come from another model file, when the two differ in size elsewhere — what
`fcl-gpu model graft` refuses, since it grafts between models of one size. Both files f32
(`fcl-gpu model convert … -o X` writes f32); the metadata (config) is the first file's.

    python3 studies/python/splice_module.py INTO.safetensors FROM.safetensors mn. OUT.safetensors
"""

import json
import struct
import sys


def read(path):
    """(header dict, data bytes) of a safetensors file."""
    raw = open(path, "rb").read()
    (n,) = struct.unpack("<Q", raw[:8])
    return json.loads(raw[8 : 8 + n]), raw[8 + n :]


def tensor(header, data, name):
    """The bytes of one tensor, checked f32."""
    t = header[name]
    if t["dtype"] != "F32":
        sys.exit(f"{name}: {t['dtype']}, convert the model to f32 first")
    a, b = t["data_offsets"]
    return t["shape"], data[a:b]


def main(into, source, prefix, out):
    h1, d1 = read(into)
    h2, d2 = read(source)
    names = [k for k in h1 if k != "__metadata__"]
    header, chunks, offset, taken = {"__metadata__": h1.get("__metadata__", {})}, [], 0, 0
    for name in sorted(names):
        shape, b = tensor(h1, d1, name)
        if name.startswith(prefix):
            if name not in h2:
                sys.exit(f"{source} has no {name}")
            shape2, b = tensor(h2, d2, name)
            if shape2 != shape:
                sys.exit(f"{name}: shape {shape2} in {source}, {shape} in {into}")
            taken += 1
        header[name] = {"dtype": "F32", "shape": shape, "data_offsets": [offset, offset + len(b)]}
        chunks.append(b)
        offset += len(b)
    if taken == 0:
        sys.exit(f"no tensor of {into} starts with {prefix}")
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    with open(out, "wb") as f:
        f.write(struct.pack("<Q", len(text)) + text + b"".join(chunks))
    print(f"wrote {out}: {taken} tensors of {prefix} from {source}")


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    main(*sys.argv[1:])
