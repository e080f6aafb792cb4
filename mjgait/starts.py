"""The start library: converged gaits that start a walking solve given no guess.

Walking has many local optima, and which one a solve from a crude start reaches depends
on floating point: the same command ended in different gaits on different machines.  A
solve without ``--guess`` therefore starts from the *library gait* of its model variant,
the lowest-J optimum found for the variant's default problem (J11 with its default weights
at 1.3 m/s on half a cycle; the amputee's J_A4 at 1.25 m/s over a full stride,
:data:`PROBLEMS`) by a portfolio of starts, so it reaches the same answer wherever it
runs, and in a few iterations.  Other problems (costs, weights, speeds, meshes, a full
stride) start there too: a dynamically consistent gait near theirs.

Each entry is ``mjgait/data/starts/<variant>_<n>.npz`` (+ ``.json``): a Solution of the
default problem on ``n`` intervals, with its multipliers, and in ``meta["start"]`` how it
was made (the problem, every start the portfolio tried and its J, the one kept, the
versions and the command).  ``scripts/build_starts.py`` regenerates the library; a test
re-solves each entry and fails when the model or the default problem has moved away
from it.
"""

from __future__ import annotations

import re
from pathlib import Path

from .errors import ModelError
from .model import Model
from .ocp import Guess, Solution

LIBRARY = Path(__file__).resolve().parent / "data" / "starts"
"""Folder of the library's files."""

STARTS = ("library", "pattern")
"""Where a solve without a guess begins (``--start``): the library gait of its variant,
or the built-in stride pattern (tracked, then the predictive problem solved from it)."""

PROBLEMS = {"amputee": {"cost": "J_A4", "speed": 1.25, "stride": "full"}}
"""The default problem of a variant's library entries where it is not J11 at 1.3 m/s on half
a cycle (chapter 5's: the amputee walks a full stride under J_A4 at 1.25 m/s)."""


def default_problem(variant: str) -> dict:
    """Cost, speed and stride of the problem the library solved for ``variant``."""
    return {"cost": "J11", "speed": 1.3, "stride": "half", **PROBLEMS.get(variant, {})}


def library_file(variant: str, n_intervals: int) -> Path:
    return LIBRARY / f"{variant}_{int(n_intervals)}.npz"


def meshes(variant: str) -> list[int]:
    """Interval counts the library holds a gait for, for ``variant`` (sorted)."""
    pattern = re.compile(rf"^{re.escape(variant)}_(\d+)\.npz$")
    return sorted(int(m.group(1)) for p in LIBRARY.glob("*.npz") if (m := pattern.match(p.name)))


def library_start(model: Model, variant: str, n_intervals: int, stride: str = "half") -> tuple[Guess, dict] | None:
    """The library gait of ``variant`` nearest to ``n_intervals`` (the finer one of two
    equally near) as a start on its own mesh, multipliers and steps included (a solve on
    another mesh carries it over: :mod:`mjgait.ocp.remesh`), and what the library says of
    it; None where the library has no gait for the variant and ``stride`` ('half' or 'full').  ModelError where the entry does not fit
    the model (regenerate the library)."""
    available = meshes(variant)
    if not available or default_problem(variant)["stride"] != stride:
        return None
    n0 = min(available, key=lambda n: (abs(n - n_intervals), -n))
    path = library_file(variant, n0)
    sol = Solution.load(path)
    labels = tuple(sol.columns[:sol.X.shape[1]])
    if labels != tuple(model.state_labels) or sol.U.shape[1] != model.nu:
        raise ModelError(f"the start library's {path.name} does not fit model variant '{variant}' as built now "
                         f"(its states or actuators differ): regenerate it with scripts/build_starts.py")
    info = {**sol.meta.get("start", {}), "file": path.name, "n_intervals": n0, "J": sol.cost}
    return sol.as_guess(with_multipliers=True), info
