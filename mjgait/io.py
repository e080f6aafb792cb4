"""Writing results: output folders, summary JSON, gait tables, OpenSim storage files.

Output folders are written so that a failing run never leaves a half-written or
overwritten result: every file is written to a temporary name and renamed into place.
"""

from __future__ import annotations

import json
import math
import os
import platform
import tempfile
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path

import numpy as np

from .errors import CheckpointError


def jsonable(obj):
    """Plain-JSON version of numpy scalars/arrays, NaN -> None."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


# What decides a result's last digits: a solve repeats bit for bit only with the same versions.
_PACKAGES = ("mjgait", "mujoco", "numpy", "scipy", "cma", "cyipopt-wheels")


def environment() -> dict[str, str]:
    """Python and package versions, recorded beside results (not installed: 'absent')."""
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


def atomic_write_text(path: str | Path, text: str) -> Path:
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_json(path: str | Path, data) -> Path:
    return atomic_write_text(path, json.dumps(jsonable(data), indent=2) + "\n")


def prepare_output_dir(out: str | Path) -> Path:
    """Create the output folder (parents too); refuse a path that is a file."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise CheckpointError(f"output path {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    return out


def write_sto(path: str | Path, time: np.ndarray, columns: Mapping[str, np.ndarray], *,
              name: str = "mjgait", in_degrees: bool = False) -> Path:
    """An OpenSim storage (.sto) file: header, then tab-separated time and columns."""
    time = np.asarray(time, dtype=float)
    names = list(columns)
    data = np.column_stack([time] + [np.asarray(columns[c], dtype=float) for c in names])
    lines = [name, "version=1", f"nRows={data.shape[0]}", f"nColumns={data.shape[1]}",
             f"inDegrees={'yes' if in_degrees else 'no'}", "endheader", "\t".join(["time"] + names)]
    lines += ["\t".join(f"{v:.8g}" for v in row) for row in data]
    return atomic_write_text(path, "\n".join(lines) + "\n")
