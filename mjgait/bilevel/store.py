"""One home for a search's files: the checkpoint, its settings, the evaluation tables, the log.

A :class:`CheckpointStore` owns an output folder.  Opening it refuses a folder that holds
a checkpoint unless the run resumes it (``resume``) or replaces it (``force``, which
removes the store's own files and the products the caller names); every write is atomic,
so a killed run leaves the last complete checkpoint.  :meth:`guard` records a named set
of settings beside the checkpoint and refuses a resume that changes them.
"""

from __future__ import annotations

import csv
import io
import json
import math
import pickle
import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ..errors import CheckpointError, ConfigError
from ..io import atomic_write, check_writable, remove_stale_temporaries, write_json

CHECKPOINT = "checkpoint.pkl"
TABLES = ("evaluations.csv", "evaluations.jsonl")
LOG = "progress.log"
RESULT = "result.json"
OUTPUT_FILES = (CHECKPOINT, *TABLES, LOG, RESULT)


def _json_float(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


class CheckpointStore:
    """The files of one search in ``out`` (see the module docstring)."""

    def __init__(self, out: str | Path, *, resume: bool = False, force: bool = False,
                 products: Iterable[str] = (), verbose: bool = True):
        if resume and force:
            raise ConfigError("--resume and --force exclude each other")
        self.out = Path(out)
        self.resume = bool(resume)
        self.verbose = verbose
        if resume and not self.has_checkpoint:
            raise CheckpointError(f"--resume: {self.out} holds no checkpoint, so there is nothing to resume; "
                                  "run without --resume to start")
        check_writable(self.out)
        remove_stale_temporaries(self.out, OUTPUT_FILES)  # of a write that was killed midway
        if self.has_checkpoint and not (resume or force):
            raise CheckpointError(f"{self.out} already holds a checkpoint; pass --resume to continue it "
                                  "or --force to start over")
        if force:
            for name in (*OUTPUT_FILES, *products):
                path = self.out / name
                if path.is_dir():
                    shutil.rmtree(path)
                elif path.exists():
                    path.unlink()

    @property
    def checkpoint(self) -> Path:
        return self.out / CHECKPOINT

    @property
    def has_checkpoint(self) -> bool:
        return self.checkpoint.exists()

    # -------------------------------------------------------------- state
    def load(self) -> Any | None:
        """The checkpointed object of a resumed run, None for a fresh one."""
        if not (self.resume and self.has_checkpoint):
            return None
        try:
            with open(self.checkpoint, "rb") as fh:
                return pickle.load(fh)
        except Exception as exc:
            raise CheckpointError(f"cannot read checkpoint {self.checkpoint}: {exc}") from exc

    def save(self, state: Any) -> None:
        atomic_write(self.checkpoint, pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL), durable=True)

    def guard(self, name: str, settings: Mapping[str, Any], what: str = "lower level") -> None:
        """Write ``settings`` (of ``what``) as ``name`` beside the checkpoint; a resumed run
        must bring the same ones (CheckpointError naming what changed)."""
        path = self.out / name
        settings = dict(settings)
        if self.resume and path.exists() and self.has_checkpoint:
            saved = json.loads(path.read_text())
            differ = sorted(k for k in settings.keys() | saved.keys() if saved.get(k) != settings.get(k))
            if differ:
                detail = ", ".join(f"{k}: {saved.get(k)!r} then, {settings.get(k)!r} now" for k in differ)
                raise CheckpointError(f"{self.out} was run with another {what} ({detail}); resume with the same "
                                      "options, or start over with --force")
        write_json(path, settings)

    # -------------------------------------------------------------- records
    def write_tables(self, records: list, names: list[str]) -> None:
        text = io.StringIO()
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(["generation", "index", *(f"w_{s}" for s in names),
                         "e", "f", "success", "iterations", "wall_s", "message"])
        for r in records:
            writer.writerow([r.generation, r.index, *(repr(float(x)) for x in r.w), repr(r.e), repr(r.f),
                             int(r.success), r.iterations, f"{r.wall_s:.6g}", r.message])
        atomic_write(self.out / TABLES[0], text.getvalue(), durable=True)
        lines = [json.dumps({"generation": r.generation, "index": r.index, "w": [float(x) for x in r.w],
                             "e": _json_float(r.e), "f": _json_float(r.f), "success": r.success,
                             "iterations": r.iterations, "wall_s": _json_float(r.wall_s), "message": r.message})
                 for r in records]
        atomic_write(self.out / TABLES[1], "".join(line + "\n" for line in lines), durable=True)

    def log(self, line: str) -> None:
        if self.verbose:
            print(line, flush=True)
        with open(self.out / LOG, "a", encoding="utf-8") as fh:
            fh.write(line + "\n")

    def write_result(self, summary: Mapping[str, Any]) -> None:
        atomic_write(self.out / RESULT, json.dumps(summary, indent=1) + "\n", durable=True)
