"""Which parameters a cost is solved with: the seed's, or weights identified for a model.

An identified-weights file is JSON (``mjgait/data/weights/<cost>_<variant>.json`` for the
package's own) with::

    {"format": 1, "cost": "J11", "model_variant": "compliant", "model_revision": 2, "weights": [...],
     "parameters": [...], "data_file": "...", "sd_policy": "group_sd",
     "e": ..., "E_kinematics_sd": ..., "E_grf_sd": ..., (and their "_data_sd" twins)
     "identification": {"status": ..., "converged": bool, ...},
     "environment": {...}, "command": "mjgait bilevel experimental ..."}

:func:`make_record` builds one (``mjgait bilevel experimental`` writes ``weights.json`` in
its folder); ``converged`` false marks weights taken from a search that has not yet met
its own stop criteria, and the status line says so wherever the file is used; so does a
``model_revision`` (absent: 1) older than :data:`mjgait.variants.MODEL_REVISION`.

:func:`resolve_weights` turns what a user asks for (``None`` = the default, ``"seed"``,
a file, or numbers) into the cost's parameter vector and says where it came from.  The
default for a model variant is its packaged identified file where one exists, else the
seed's values; a file is refused (ConfigError naming it) when it is unreadable, for
another cost or model variant, or holds the wrong number of weights or non-finite or
non-positive ones.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

from .costs import cost_spec
from .errors import ConfigError

PACKAGED = Path(__file__).resolve().parent / "data" / "weights"
FORMAT = 1
SEED = "seed"


def packaged_file(cost: str, variant: str) -> Path:
    return PACKAGED / f"{cost.lower()}_{variant}.json"


def read_weights_file(path: str | Path, cost: str, variant: str) -> tuple[tuple[float, ...], dict]:
    """The weights of an identified-weights file, checked against ``cost`` and ``variant``."""
    path = Path(path)
    spec = cost_spec(cost)
    where = f"weights file {path}"
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{where} not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{where} is not readable JSON ({type(exc).__name__})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ConfigError(f"{where} is not an mjgait weights file (format {FORMAT} expected)")
    if str(data.get("cost", "")).upper() != spec.name:
        raise ConfigError(f"{where} holds weights of {data.get('cost')!r}, not of {spec.name}")
    if data.get("model_variant") != variant:
        raise ConfigError(f"{where} was identified for model variant {data.get('model_variant')!r}, not "
                          f"{variant!r}; pass --variant {data.get('model_variant')} or other weights")
    w = data.get("weights")
    if not isinstance(w, list) or len(w) != len(spec.parameters):
        raise ConfigError(f"{where} needs {len(spec.parameters)} weights for {spec.name} "
                          f"({', '.join(spec.parameters)}), holds {len(w) if isinstance(w, list) else w!r}")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0 for v in w):
        raise ConfigError(f"{where}: weights must be finite positive numbers, got {w}")
    return tuple(float(v) for v in w), data


def make_record(cost: str, variant: str, weights: Sequence[float], *, data_file: str, sd_policy: str,
                quality: dict, identification: dict, command: str, environment: dict) -> dict:
    """An identified-weights file's content.  ``quality``: the e and E (both SD conventions)
    of a solve with these weights; ``identification``: the search's status, with at least
    ``converged`` (bool)."""
    spec = cost_spec(cost)
    spec.make(list(weights))  # the count and the values
    if not isinstance(identification.get("converged"), bool):
        raise ConfigError("identification must say whether the search converged")
    keys = ("e", "E_kinematics_sd", "E_grf_sd", "e_data_sd", "E_kinematics_sd_data_sd", "E_grf_sd_data_sd")
    from .variants import MODEL_REVISION  # noqa: PLC0415

    return {"format": FORMAT, "cost": spec.name, "model_variant": variant, "model_revision": MODEL_REVISION,
            "weights": [float(v) for v in weights], "parameters": list(spec.parameters),
            "data_file": Path(data_file).name, "sd_policy": sd_policy,
            **{k: quality.get(k) for k in keys}, "identification": dict(identification),
            "environment": dict(environment), "command": command}


def write_weights_file(path: str | Path, record: dict) -> Path:
    """Write ``record`` (from :func:`make_record`) and read it back as a user would."""
    from .io import write_json  # noqa: PLC0415

    path = write_json(path, record)
    read_weights_file(path, record["cost"], record["model_variant"])
    return path


def resolve_weights(cost: str, variant: str, given: str | Sequence[float] | None = None
                    ) -> tuple[tuple[float, ...], str]:
    """(parameters, source) for ``cost`` on ``variant``: ``given`` None (the default),
    ``"seed"``, a path to a weights file, or the numbers themselves."""
    from .variants import MODEL_REVISION  # noqa: PLC0415

    spec = cost_spec(cost)
    if given is None:
        packaged = packaged_file(spec.name, variant)
        if packaged.is_file():
            w, data = read_weights_file(packaged, spec.name, variant)
            ident = data.get("identification", {})
            notes = [] if ident.get("converged", True) else ["search not yet converged"]
            revision = data.get("model_revision", 1)
            if revision != MODEL_REVISION:
                notes.append(f"identified on model revision {revision}, the model is now {MODEL_REVISION}")
            loose = [i["name"] for i in ident.get("intervals", []) if not i.get("determined", True)]
            if loose:
                notes.append(f"not determined by the data: {', '.join(loose)}")
            combos = ident.get("directions")
            if combos and combos["determined"] < combos["n"]:
                notes.append(f"{combos['determined']} of {combos['n']} combinations determined")
            return w, f"identified ({'; '.join([packaged.name, *notes])})"
        return tuple(spec.default), "seed"
    if isinstance(given, str):
        if given.lower() == SEED:
            return tuple(spec.default), "seed"
        return read_weights_file(given, spec.name, variant)[0], f"file {given}"
    spec.make(given)  # checks the count and the values
    return tuple(float(v) for v in given), "given"
