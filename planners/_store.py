"""Plain-file storage of learned models (ProMP, VAE grader): one ``.npz`` of float arrays plus
JSON metadata, no pickles.

The metadata is a JSON object stored in the same file under the key ``meta_json`` (a 0-d
unicode array), so one file moves around whole and ``numpy.load(path)["meta_json"]`` shows it
without this package. Every file carries ``format`` (which model) and ``format_version``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import ExocosimError


class ModelFileError(ExocosimError, ValueError):
    """A model file is missing, is not a model file of the expected kind, or lacks arrays."""


def save_npz(path: str | Path, fmt: str, version: int, arrays: dict[str, np.ndarray],
             meta: dict[str, Any]) -> Path:
    """Write ``arrays`` and ``meta`` (JSON-serialisable) to ``path`` (``.npz`` appended if
    missing). Returns the path written."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    head = {"format": fmt, "format_version": version, **meta}
    payload = {k: np.asarray(v, dtype=float) for k, v in arrays.items()}
    payload["meta_json"] = np.array(json.dumps(head, sort_keys=True))
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        np.savez(fh, **payload)
    return path


def load_npz(path: str | Path, fmt: str, version: int, required: tuple[str, ...]
             ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a file written by :func:`save_npz`; checks the kind, version and array names."""
    path = Path(path)
    if not path.exists():
        raise ModelFileError(f"{fmt} file '{path}' not found")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise ModelFileError(f"'{path}' is not a readable .npz file ({exc})") from exc
    if "meta_json" not in arrays:
        raise ModelFileError(f"'{path}' has no 'meta_json' entry: not a file written by "
                             f"exocosim's {fmt} save()")
    meta = json.loads(str(arrays.pop("meta_json")))
    if meta.get("format") != fmt:
        raise ModelFileError(f"'{path}' holds a {meta.get('format')!r} model, expected {fmt!r}")
    if meta.get("format_version") != version:
        raise ModelFileError(f"'{path}': {fmt} format version {meta.get('format_version')!r}, "
                             f"this exocosim reads version {version}")
    missing = [k for k in required if k not in arrays]
    if missing:
        raise ModelFileError(f"'{path}': arrays missing: {', '.join(missing)} "
                             f"(found {', '.join(sorted(arrays)) or 'none'})")
    return arrays, meta


def sha256_of(array: np.ndarray) -> str:
    """SHA-256 of a float64 array's values in C order, with its shape (hex digest)."""
    a = np.ascontiguousarray(array, dtype=np.float64)
    h = hashlib.sha256(repr(a.shape).encode())
    h.update(a.tobytes())
    return h.hexdigest()
