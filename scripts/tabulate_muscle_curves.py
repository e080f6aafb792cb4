"""Tabulate OpenSim's Millard 2012 (damped equilibrium) default muscle curves.

Writes ``mjgait/data/millard2012_curves.json``: for each curve its value and slope on a
uniform grid, which ``mjgait.muscles`` interpolates with cubic Hermite polynomials (C1,
exact at the knots).  The compliant-tendon muscle then uses OpenSim's own curves:

* ``tendon``   tendon force / F0 against tendon strain (TendonForceLengthCurve defaults:
               4.9 % strain at F0, toe region up to 2/3 F0);
* ``active``   active force-length multiplier against l~ = l_M / L0, with the minimum
               value 0 that Millard2012EquilibriumMuscle uses with fibre damping;
* ``velocity`` force-velocity multiplier against v~ = v_M / (L0 vmax), + = lengthening;
* ``passive``  passive fibre force / F0 against l~.

Beyond each grid the curves continue linearly with their end slope (0 for all but the
stretched tendon and the passive fibre).  Needs the ``opensim`` package (dev extra).

    python scripts/tabulate_muscle_curves.py
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

GRIDS = {  # name: (first x, last x, knots, value offset of OpenSim's argument)
    "tendon": (0.0, 0.10, 801, 1.0),  # OpenSim takes the normalised tendon length 1 + strain
    "active": (0.30, 2.00, 801, 0.0),
    "velocity": (-1.05, 1.05, 801, 0.0),
    "passive": (1.0, 2.0, 801, 0.0),
}


def curves():
    import opensim as osim

    # a Millard muscle with fibre damping (the default) replaces the active curve's floor of
    # 0.1 by 0; take that curve from an initialised muscle so the table is what it uses
    model = osim.Model()
    muscle = osim.Millard2012EquilibriumMuscle("m", 1000.0, 0.1, 0.2, 0.1)
    muscle.addNewPathPoint("o", model.getGround(), osim.Vec3(0))
    muscle.addNewPathPoint("i", model.getGround(), osim.Vec3(0.3, 0, 0))
    model.addForce(muscle)
    model.initSystem()
    return {"tendon": muscle.getTendonForceLengthCurve(), "active": muscle.getActiveForceLengthCurve(),
            "velocity": muscle.getForceVelocityCurve(), "passive": muscle.getFiberForceLengthCurve()}, osim.__version__


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "mjgait" / "data"
                        / "millard2012_curves.json")
    args = parser.parse_args()
    objs, version = curves()
    out = {"source": f"OpenSim {version} Millard2012EquilibriumMuscle default curves (fiber_damping 0.1), "
                     "tabulated by scripts/tabulate_muscle_curves.py", "curves": {}}
    for name, (x0, x1, n, shift) in GRIDS.items():
        x = np.linspace(x0, x1, n)
        curve = objs[name]
        y = [curve.calcValue(float(v) + shift) for v in x]
        dy = [curve.calcDerivative(float(v) + shift, 1) for v in x]
        out["curves"][name] = {"x0": x0, "x1": x1, "y": [float(f"{v:.12g}") for v in y],
                               "dy": [float(f"{v:.12g}") for v in dy]}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, separators=(",", ":")) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
