"""A solved (or not) optimal control problem: trajectories, signals, costs and status."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..io import atomic_write, atomic_write_with, jsonable
from .problem import Guess


@dataclass
class Solution:
    """Result of a lower-level solve, shaped like ``scipy.optimize.OptimizeResult``.

    ``success``: IPOPT's own verdict (status 0, or 1 = solved to the acceptable level), or
    the answer stationary (``termination == "stationary"``, IPOPT's status 5 after
    :class:`mjgait.ocp.solver.StationaryStop` ended it); a failed solve still carries its
    last iterate, clearly marked.
    """

    success: bool
    status: int
    message: str
    iterations: int
    wall_s: float
    X: np.ndarray  # (N+1, nx) node states
    U: np.ndarray  # (N, nu) controls
    T: float
    samples: np.ndarray  # (K, nsig) signal samples, K = N * substeps
    columns: tuple[str, ...]
    cost: float
    cost_terms: dict[str, float]
    max_defect: float  # max |F(x_k,u_k,T) - x_{k+1}| over all components (state units)
    max_defect_scaled: float
    substeps: int
    model_name: str
    termination: str = ""  # which rule ended the solve
    mirror_columns: list[int] | None = None  # periodic problems: continues the samples
    column_advance: dict[int, float] = field(default_factory=dict)  # column -> rate (x T)
    multipliers: dict[str, np.ndarray] = field(default_factory=dict)  # IPOPT's, scaled NLP
    history: dict[str, list[float]] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    @property
    def n_intervals(self) -> int:
        return self.U.shape[0]

    @property
    def dt(self) -> float:
        return self.T / self.samples.shape[0]

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.samples.shape[0]) * self.dt

    def column(self, name: str) -> np.ndarray:
        try:
            return self.samples[:, self.columns.index(name)]
        except ValueError:
            raise ConfigError(f"solution has no column '{name}'") from None

    def full_period(self, repeats: int = 2) -> tuple[np.ndarray, np.ndarray]:
        """Times and samples of ``repeats`` consecutive optimised spans, each continuing
        the previous through the periodicity (for a half gait cycle with left/right
        symmetry, repeats=2 is the full stride)."""
        if self.mirror_columns is None:
            raise ConfigError("this solution is not periodic")
        perm = np.asarray(self.mirror_columns)
        parts, cur = [self.samples], self.samples
        for _ in range(repeats - 1):
            nxt = cur[:, perm].copy()
            for col, rate in self.column_advance.items():
                nxt[:, int(col)] += rate * self.T
            parts.append(nxt)
            cur = nxt
        samples = np.concatenate(parts)
        return np.arange(samples.shape[0]) * self.dt, samples

    def as_guess(self, with_multipliers: bool = False) -> Guess:
        """This trajectory as a start, with the states of every step (so that a solve on
        another mesh starts on it) and, if asked, the multipliers."""
        mult = {k: v.copy() for k, v in self.multipliers.items()} if with_multipliers and self.multipliers else None
        steps = np.vstack([self.samples[:, :self.X.shape[1]], self.X[-1:]])  # samples start with the state
        return Guess(X=self.X.copy(), U=self.U.copy(), T=float(self.T), multipliers=mult, steps=steps)

    def summary(self) -> dict:
        return {
            "success": bool(self.success), "status": int(self.status), "message": self.message,
            "termination": self.termination, "iterations": int(self.iterations),
            "wall_s": float(self.wall_s), "n_intervals": int(self.n_intervals),
            "substeps": int(self.substeps), "final_time_s": float(self.T),
            "max_defect": float(self.max_defect), "max_defect_scaled": float(self.max_defect_scaled),
            "cost": {"total": float(self.cost), **{k: float(v) for k, v in self.cost_terms.items()}},
            "model": self.model_name, **self.meta,
        }

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write ``path`` (.npz arrays) and ``path`` with .json (metadata), atomically."""
        path = Path(path).with_suffix(".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        hist = {f"history_{k}": np.asarray(v) for k, v in self.history.items()}
        # the Hessian model's blocks in single precision: they only start a quasi-Newton model
        mult = {f"mult_{k}": np.asarray(v, dtype=np.float32 if k == "hessian" else None)
                for k, v in self.multipliers.items()}
        atomic_write_with(path, lambda f: np.savez_compressed(f, X=self.X, U=self.U, T=np.array(self.T),
                                                              samples=self.samples, **hist, **mult))
        meta = {k: v for k, v in asdict(self).items() if k not in ("X", "U", "samples", "history", "multipliers")}
        meta["columns"] = list(self.columns)
        meta["T"] = float(self.T)
        meta["history_keys"] = list(self.history)
        text = json.dumps(jsonable(meta, keep_nan=True), indent=1)
        atomic_write(path.with_suffix(".json"), text)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Solution:
        path = Path(path)
        if path.is_dir():
            path = path / "solution.npz"
        path = path.with_suffix(".npz")
        if not path.is_file():
            raise ConfigError(f"no solution file at {path}")
        meta = json.loads(path.with_suffix(".json").read_text())
        with np.load(path) as arrays:
            history = {k: arrays[f"history_{k}"].tolist() for k in meta.pop("history_keys", [])}
            meta["column_advance"] = {int(k): float(v) for k, v in meta.get("column_advance", {}).items()}
            mult = {k[5:]: arrays[k] for k in arrays.files if k.startswith("mult_")}
            return cls(X=arrays["X"], U=arrays["U"], samples=arrays["samples"],
                       columns=tuple(meta.pop("columns")), T=float(meta.pop("T")),
                       history=history, multipliers=mult, **meta)
