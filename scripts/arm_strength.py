"""Maximal isometric elbow moments of arm26 in MuJoCo against OpenSim (needs `pip install opensim`).

Shoulder at 0 deg, every muscle fully active, at rest; per elbow angle, the summed moment
of the flexors (BIClong, BICshort, BRA) and of the extensors (TRIlong, TRIlat, TRImed)
about the elbow: MuJoCo's muscles (``actuator_force`` x moment arm) beside OpenSim's Thelen
muscles at tendon equilibrium (tendon force x moment arm).  Prints JSON.

    python scripts/arm_strength.py ../shared/reference/opensim/arm26.osim
"""

from __future__ import annotations

import json
import sys

import mujoco
import numpy as np

from mjgait.model import load_model

FLEXORS = ("BIClong", "BICshort", "BRA")
EXTENSORS = ("TRIlong", "TRIlat", "TRImed")


def mujoco_moments(angle_deg: float) -> dict[str, float]:
    mj = load_model("arm26").mj
    d = mujoco.MjData(mj)
    joint = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, "r_elbow_flex")
    elbow = mj.jnt_dofadr[joint]
    d.qpos[mj.jnt_qposadr[joint]] = np.radians(angle_deg)
    d.act[:] = 1.0
    mujoco.mj_forward(mj, d)
    moment = np.zeros((mj.nu, mj.nv))
    mujoco.mju_sparse2dense(moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
    return {mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_ACTUATOR, i): float(d.actuator_force[i] * moment[i, elbow])
            for i in range(mj.nu)}


def opensim_moments(osim_file: str, angle_deg: float) -> dict[str, float]:
    import opensim  # noqa: PLC0415

    model = opensim.Model(osim_file)
    state = model.initSystem()
    coords = model.getCoordinateSet()
    coords.get("r_shoulder_elev").setValue(state, 0.0)
    coords.get("r_elbow_flex").setValue(state, np.radians(angle_deg))
    muscles = model.getMuscles()
    for i in range(muscles.getSize()):
        muscles.get(i).setActivation(state, 1.0)
    model.equilibrateMuscles(state)
    model.realizeDynamics(state)
    return {muscles.get(i).getName(): muscles.get(i).getTendonForce(state)
            * muscles.get(i).computeMomentArm(state, coords.get("r_elbow_flex")) for i in range(muscles.getSize())}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    rows = []
    for angle in (30, 60, 90, 120):
        mj, os_ = mujoco_moments(angle), opensim_moments(argv[0], angle)
        rows.append({"elbow_deg": angle,
                     **{f"{group}_{tool}_nm": round(sum(m[n] for n in names), 2)
                        for group, names in (("flexors", FLEXORS), ("extensors", EXTENSORS))
                        for tool, m in (("mujoco", mj), ("opensim", os_))}})
    print(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
