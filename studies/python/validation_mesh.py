"""What the Python probes share: where ../shared's meshes are (FCL_SHARED, else beside the
checkout) and the path of a validation (or training) mesh by name."""

import os

DATA = os.environ.get("FCL_SHARED", os.path.join(os.path.dirname(__file__), "../../../shared")) + "/data"


def find(mesh):
    """The OBJ of `mesh` in train, validation-extra or validation-extra-2."""
    for folder in ("train", "validation-extra", "validation-extra-2"):
        path = f"{DATA}/{folder}/{mesh}.obj"
        if os.path.exists(path):
            return path
    raise SystemExit(f"no {mesh}.obj under {DATA} (set FCL_SHARED to the shared folder)")
