"""Write models/arm26.xml, the 2-DOF, 6-muscle arm model of chapter 6.

The numbers come from OpenSim's 'Arm26' model (arm26.osim): body masses, inertias,
joint frames and axes, muscle path points, wrap objects and the Thelen2003 muscle
parameters.  They are facts carried over; the model file itself is generated here so
that every modelling choice sits next to the numbers it affects.

Run ``python scripts/build_arm_model.py`` after changing anything below; the tests and
``scripts/validate_model.py`` then check the result against the .osim values.
Coordinates in the tables are in OpenSim's body frames (x forward, y up, z right);
they are converted to MuJoCo's (x forward, y left, z up) when written.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# ---------------------------------------------------------------- bodies and joints
# name: (mass kg, centre of mass, principal inertia Ixx Iyy Izz), OpenSim frames.  The
# forearm body carries the hand's mass, as in the reference (r_ulna_radius_hand).
BODIES = {
    "r_humerus": (1.864572, (0.0, -0.180496, 0.0), (0.01481, 0.004551, 0.013193)),
    "r_ulna_radius_hand": (1.534315, (0.0, -0.181479, 0.0), (0.019281, 0.001571, 0.020062)),
}
SHOULDER_IN_GROUND = (-0.017545, -0.007, 0.17)
ELBOW_IN_HUMERUS = (0.0061, -0.2904, -0.0123)
# Hinge axes (CustomJoint rotation axes; the other rotations are constant zero).
SHOULDER_AXIS = (-0.05889802, 0.0023, 0.99826136)
ELBOW_AXIS = (0.04940001, 0.03660001, 0.99810825)
# Coordinate ranges (deg): r_shoulder_elev [-90, 180], r_elbow_flex [0, 130].
JOINTS = {
    "r_shoulder_elev": (-90.0, 180.0),
    "r_elbow_flex": (0.0, 130.0),
}
GRAVITY = 9.80665

# Markers of the reference model, kept as sites.
MARKERS = {
    "r_acromion": ("ground", (-0.01256, 0.04, 0.17)),
    "r_humerus_epicondyle": ("r_humerus", (0.005, -0.2904, 0.03)),
    "r_radius_styloid": ("r_ulna_radius_hand", (-0.0011, -0.23559, 0.0943)),
}

# The hand: a massless body welded to the forearm at the wrist (the radius styloid
# marker; the reference lumps the hand's mass into the forearm, kept so here).  The
# object of chapter 6 is held at HAND_SITE, 8 cm beyond the wrist along the
# elbow-to-wrist line (palm centre of an average hand, an assumption: the seed does
# not say where the 1 kg object sits).
WRIST_IN_FOREARM = MARKERS["r_radius_styloid"][1]
HAND_REACH = 0.08

# ---------------------------------------------------------------- muscles
# name: (F0 N, L0 m, tendon slack m, pennation rad, activation s, deactivation s)
MUSCLES = {
    "TRIlong": (798.52, 0.134, 0.143, 0.20943951, 0.01, 0.04),
    "TRIlat": (624.3, 0.1138, 0.098, 0.15707963, 0.01, 0.04),
    "TRImed": (624.3, 0.1138, 0.0908, 0.15707963, 0.01, 0.04),
    "BIClong": (624.3, 0.1157, 0.2723, 0.0, 0.01, 0.04),
    "BICshort": (435.56, 0.1321, 0.1923, 0.0, 0.01, 0.04),
    "BRA": (987.26, 0.0858, 0.0535, 0.0, 0.01, 0.04),
}
VMAX = 10.0  # max_contraction_velocity of the reference, L0/s
FVMAX = 1.8  # Thelen's Flen: maximum normalised lengthening force
# MuJoCo's force-length curves (lmin, lmax, fpmax) fitted to the reference's Thelen
# curves (KshapeActive 0.5, KshapePassive 4, FmaxMuscleStrain 0.6) by least squares over
# 0.4..1.7 L0 (active) and 1..1.6 L0 (passive), the fibre lengths the arm reaches.
# MuJoCo's defaults (0.5, 1.6, 1.3) make the passive force 3-6 times Thelen's above
# 1.2 L0: 400 N in TRIlong at 90 deg elbow flexion, against the reference's ~70 N.
# Fit: active within 0.05 F0 over 0.6..1.6 L0 (0.17 at 0.4 L0); passive within 0.1 F0
# up to 1.4 L0, 0.22 F0 low at 1.6 L0.
LMIN, LMAX, FPMAX = 0.0, 2.17, 1.48
RANGE = (0.75, 1.05)

# Muscle paths: ("site", body, xyz) via points of the reference (OpenSim frames) and
# ("wrap", geom) obstacles, which MuJoCo requires to sit between two sites.
_TRI_ELBOW = [("site", "r_humerus", (-0.03184, -0.22637, -0.01217)),
              ("site", "r_humerus", (-0.01743, -0.26757, -0.01208)),
              ("wrap", "TRI"),
              ("site", "r_ulna_radius_hand", (-0.0219, 0.01046, -0.00078))]
_BIC_DISTAL = [("site", "r_humerus", (0.01703, -0.12125, 0.00024)),
               ("site", "r_humerus", (0.0228, -0.1754, -0.0063)),
               ("site", "r_ulna_radius_hand", (0.00751, -0.04839, 0.02179))]
PATHS = {
    "TRIlong": [("site", "ground", (-0.05365, -0.01373, 0.14723)),
                ("wrap", "TRIlonghh"),
                ("site", "r_humerus", (-0.02714, -0.11441, -0.00664))] + _TRI_ELBOW,
    "TRIlat": [("site", "r_humerus", (-0.00599, -0.12646, 0.00428)),
               ("site", "r_humerus", (-0.02344, -0.14528, 0.00928))] + _TRI_ELBOW,
    "TRImed": [("site", "r_humerus", (-0.00838, -0.13695, -0.00906)),
               ("site", "r_humerus", (-0.02601, -0.15139, -0.0108))] + _TRI_ELBOW,
    "BIClong": [("site", "ground", (-0.039235, 0.00347, 0.14795)),
                ("site", "ground", (-0.028945, 0.01391, 0.15639)),
                ("wrap", "BIClonghh"),
                ("site", "r_humerus", (0.02131, 0.01793, 0.01028)),
                ("site", "r_humerus", (0.02378, -0.00511, 0.01201)),
                ("site", "r_humerus", (0.01345, -0.02827, 0.00136)),
                ("site", "r_humerus", (0.01068, -0.07736, -0.00165))] + _BIC_DISTAL,
    "BICshort": [("site", "ground", (0.004675, -0.01231, 0.13475)),
                 ("site", "ground", (-0.007075, -0.04004, 0.14507)),
                 ("site", "r_humerus", (0.01117, -0.07576, -0.01101)),
                 ("site", "r_humerus", (0.01703, -0.12125, -0.01079))] + _BIC_DISTAL[1:],
    "BRA": [("site", "r_humerus", (0.0068, -0.1739, -0.0036)),
            ("wrap", "TRI"),
            ("site", "r_ulna_radius_hand", (-0.0032, -0.0239, 0.0009))],
}

# Wrap obstacles (OpenSim frames).  MuJoCo wraps around spheres and infinite cylinders
# only: the reference's ellipsoids become spheres and side sites stand in for OpenSim's
# wrap quadrants.  "side" is the quadrant's direction (wrap frame axis in the body
# frame); the side site sits 1.5 radii from the centre along it.
# * TRI: the reference's elbow cylinder (quadrant all), shared by the triceps and BRA.
# * BIClonghh: the humeral-head ellipsoid (0.025 x 0.02 x 0.02 m) -> a 2 cm sphere at
#   its centre, side site in its -y quadrant.
# * TRIlonghh: the reference ellipsoid (0.035 x 0.02 x 0.02 m at (-0.0078, -0.0041,
#   -0.0014)) -> a sphere, side site in its +z quadrant.  The reference also wraps this
#   segment over a 3 mm glenoid cylinder (TRIlongglen, engaged above ~45 deg
#   elevation); MuJoCo admits one obstacle between two sites, so it is dropped and the
#   sphere's centre (within +-1 cm of the ellipsoid's) and radius were fitted instead
#   to the reference TRIlong shoulder moment arm and MTU length over -30..120 deg
#   elevation (bounded least squares, done once with the opensim package).  The side
#   site is turned from the quadrant's +z (-0.754, -0.092, -0.651) to posterior-
#   inferior-medial: with +z the path snapped off the sphere at 124.5 deg (a 13 mm jump
#   in length); with this side it is continuous over -90..180 deg and the errors
#   within -30..120 deg are unchanged (a scan of side directions, done once).
WRAPS = {
    "TRI": {"body": "r_humerus", "type": "cylinder", "centre": (0.0028, -0.2919, -0.0069), "radius": 0.016,
            "axis": (-0.0063, 0.1397, 0.9902), "side": None},
    "TRIlonghh": {"body": "r_humerus", "type": "sphere", "centre": (-0.0039, -0.0141, -0.0094), "radius": 0.027,
                  "side": (-0.498, -0.464, -0.733)},
    "BIClonghh": {"body": "r_humerus", "type": "sphere", "centre": (0.0033, 0.0073, 0.0003), "radius": 0.02,
                  "side": (0.4462, 0.8685, 0.2159)},
}

TIMESTEP = 0.002


def mj(v) -> np.ndarray:
    """OpenSim (x fwd, y up, z right) -> MuJoCo (x fwd, y left, z up)."""
    x, y, z = v
    return np.array([x, -z, y], dtype=float)


def fmt(v) -> str:
    return " ".join(f"{float(c):.6g}" for c in np.atleast_1d(v))


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def hand_site() -> np.ndarray:
    """Object/palm position in the hand frame (OpenSim axes): HAND_REACH past the wrist."""
    return HAND_REACH * unit(WRIST_IN_FOREARM)


def inertial(name: str) -> str:
    mass, com, (ixx, iyy, izz) = BODIES[name]
    # principal axes map with the frames: x->x, z->y, y->z
    return (f'<inertial pos="{fmt(mj(com))}" mass="{mass:.7g}" '
            f'diaginertia="{fmt((ixx, izz, iyy))}"/>')


def joint(name: str, axis) -> str:
    lo, hi = JOINTS[name]
    return (f'<joint name="{name}" axis="{fmt(mj(unit(axis)))}" '
            f'range="{np.radians(lo):.6g} {np.radians(hi):.6g}"/>')


def path_sites(body: str, indent: str) -> list[str]:
    out = []
    for mus, path in PATHS.items():
        k = 0
        for item in path:
            if item[0] != "site":
                continue
            k += 1
            if item[1] == body:
                out.append(f'{indent}<site name="{mus}_p{k}" pos="{fmt(mj(item[2]))}" class="path"/>')
    return out


def wrap_geoms(body: str, indent: str) -> list[str]:
    out = []
    for name, w in WRAPS.items():
        if w["body"] != body:
            continue
        pos = fmt(mj(w["centre"]))
        if w["type"] == "cylinder":
            out.append(f'{indent}<geom name="{name}" class="wrap" type="cylinder" pos="{pos}" '
                       f'zaxis="{fmt(mj(unit(w["axis"])))}" size="{w["radius"]:.6g} 0.025"/>')
        else:
            out.append(f'{indent}<geom name="{name}" class="wrap" type="sphere" pos="{pos}" size="{w["radius"]:.6g}"/>')
        if w["side"] is not None:
            side = np.asarray(w["centre"]) + 1.5 * w["radius"] * unit(w["side"])
            out.append(f'{indent}<site name="{name}_side" pos="{fmt(mj(side))}" class="wrapside"/>')
    return out


def attachments(body: str, indent: str) -> list[str]:
    """Everything a body carries besides its geometry: wrapping surfaces, path and marker sites."""
    return wrap_geoms(body, indent) + path_sites(body, indent) + marker_sites(body, indent)


def marker_sites(body: str, indent: str) -> list[str]:
    return [f'{indent}<site name="{n}" pos="{fmt(mj(p))}" class="marker"/>'
            for n, (b, p) in MARKERS.items() if b == body]


def tendon(mus: str) -> list[str]:
    out = [f'    <spatial name="{mus}" class="mtu">']
    k = 0
    for item in PATHS[mus]:
        if item[0] == "site":
            k += 1
            out.append(f'      <site site="{mus}_p{k}"/>')
        else:
            w = WRAPS[item[1]]
            side = f' sidesite="{item[1]}_side"' if w["side"] is not None else ""
            out.append(f'      <geom geom="{item[1]}"{side}/>')
    out.append("    </spatial>")
    return out


HEADER = """\
<!--
  arm26: 2-DOF, 6-muscle arm for mjgait's chapter-6 study (generated by
  scripts/build_arm_model.py; edit that script, not this file).

  Bodies: ground (fixed; thorax, scapula, clavicle), r_humerus, r_ulna_radius_hand
  (ulna, radius and hand as one body, as in the reference) and hand (massless, welded
  at the wrist; mjgait.arm.add_object puts chapter 6's 1 kg object at its site 'hand').
  Joints r_shoulder_elev, r_elbow_flex (nearly parallel hinges, ~sagittal plane).
  Muscles TRIlong TRIlat TRImed BIClong BICshort BRA.

  Sources and choices
  * Bodies, inertias, joint frames and axes, path points, wrap objects and muscle
    parameters: OpenSim Arm26 (arm26.osim). Frames: OpenSim (x forward, y up, z right)
    maps to MuJoCo (x forward, y left, z up) as (x, y, z) -> (x, -z, y); the hinge axes
    are the reference's CustomJoint axes mapped the same way, so angles and signs are
    OpenSim's: r_shoulder_elev + = elevation forward (flexion), r_elbow_flex + =
    flexion. Gravity 9.80665 m/s^2 along -z, as in the reference.
  * Joint ranges are the reference's coordinate ranges, used as the optimiser's
    bounds only (limited=false, no limit forces). No joint damping or armature (the
    reference has none).
  * Hand site 'hand' (palm, where the object sits): 8 cm beyond the radius styloid
    along the elbow-to-styloid line. An assumption: the seed does not say where in
    the hand the object is.
  * Muscles: MuJoCo <muscle>: rigid tendon, no pennation, MuJoCo's piecewise-quadratic
    force-length/velocity curves instead of Thelen's. force = F0 (not F0 cos(alpha0)).
    lengthrange = LTS + range * L0 makes the implied optimal fibre length L0 and the
    tendon slack length LTS exactly the reference's. vmax = 10 L0/s and fvmax = 1.8
    (the reference's max_contraction_velocity and Flen). lmin 0, lmax 2.17, fpmax 1.48:
    fitted to Thelen's active and passive force-length curves (see the script); with
    MuJoCo's defaults the passive force is 3-6 times Thelen's above 1.2 L0.
    timeconst 10/40 ms (the reference's activation/deactivation time constants);
    tausmooth 0.1 blends activation and deactivation smoothly (as in gait2d).
  * Tendons are rigid, so the slack lengths, set by the reference for a compliant
    tendon (3.3 % strain at F0), put the fibres slightly longer under load.
  * Muscle paths: the reference's via points. Wrapping: the elbow cylinder TRI is the
    reference's (triceps and BRA; no side site, the shorter way, as OpenSim's
    quadrant 'all'). The humeral-head ellipsoids become spheres with side sites for
    OpenSim's quadrants: BIClonghh a 2 cm sphere at the ellipsoid's centre; TRIlonghh
    refitted (centre, radius) to the reference TRIlong shoulder moment arm and length,
    because the reference's 3 mm glenoid cylinder TRIlongglen on the same segment is
    dropped (MuJoCo admits one obstacle between two sites); its side site is placed so
    that the path does not snap over the whole shoulder range. Errors against the
    reference: scripts/validate_model.py.
  * No contact: every geom has contype = conaffinity = 0; bone capsules are visual.
  * timestep 2 ms, implicitfast (mjd_transitionFD does not support RK4); solver warm
    start disabled so a rollout is a deterministic function of its inputs (as gait2d).
-->"""


def document() -> str:
    L: list[str] = [HEADER]
    a = L.append
    a('<mujoco model="arm26">')
    a('  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>')
    a(f'  <option timestep="{TIMESTEP}" integrator="implicitfast" gravity="0 0 {-GRAVITY}">')
    a('    <flag warmstart="disable"/>')
    a("  </option>")
    a('  <visual><global offwidth="1280" offheight="720"/></visual>')
    a("  <default>")
    a('    <joint type="hinge" limited="false" damping="0" armature="0"/>')
    a('    <geom contype="0" conaffinity="0" group="1" rgba="0.9 0.87 0.8 1"/>')
    a('    <site group="3" size="0.004"/>')
    a('    <default class="bone"><geom type="capsule"/></default>')
    a('    <default class="wrap"><geom group="4" rgba="0.5 0.5 0.9 0.3"/></default>')
    a('    <default class="wrapside"><site group="4"/></default>')
    a('    <default class="path"><site group="3" rgba="0.8 0.2 0.2 1"/></default>')
    a('    <default class="marker"><site group="2" size="0.008" rgba="0.2 0.8 0.2 1"/></default>')
    a('    <default class="mtu"><tendon rgba="0.8 0.2 0.2 1" width="0.003"/></default>')
    a(f'    <muscle ctrllimited="true" ctrlrange="0 1" vmax="{VMAX:g}" fvmax="{FVMAX:g}"'
      f' lmin="{LMIN:g}" lmax="{LMAX:g}" fpmax="{FPMAX:g}" range="{RANGE[0]} {RANGE[1]}"/>')
    a("  </default>")
    a("  <worldbody>")
    a('    <light pos="0.5 -1.5 1.5" dir="-0.3 1 -1" directional="true"/>')
    a("    <!-- OpenSim's ground: thorax, scapula and clavicle (muscle origins), fixed -->")
    a('    <body name="ground" pos="0 0 0">')
    a('      <geom class="bone" fromto="-0.08 0 -0.25 -0.08 0 0.15" size="0.09" rgba="0.9 0.87 0.8 0.3"/>')
    L.extend(attachments("ground", "      "))
    elbow = mj(ELBOW_IN_HUMERUS)
    wrist = mj(WRIST_IN_FOREARM)
    a(f'      <body name="r_humerus" pos="{fmt(mj(SHOULDER_IN_GROUND))}">')
    a(f"        {inertial('r_humerus')}")
    a(f"        {joint('r_shoulder_elev', SHOULDER_AXIS)}")
    a(f'        <geom class="bone" fromto="0 0 0 {fmt(elbow)}" size="0.025"/>')
    L.extend(attachments("r_humerus", "        "))
    a(f'        <body name="r_ulna_radius_hand" pos="{fmt(elbow)}">')
    a(f"          {inertial('r_ulna_radius_hand')}")
    a(f"          {joint('r_elbow_flex', ELBOW_AXIS)}")
    a(f'          <geom class="bone" fromto="0 0 0 {fmt(wrist)}" size="0.02"/>')
    L.extend(attachments("r_ulna_radius_hand", "          "))
    a("          <!-- massless: the hand's mass is in r_ulna_radius_hand, as in the reference -->")
    a(f'          <body name="hand" pos="{fmt(wrist)}">')
    a(f'            <geom class="bone" fromto="0 0 0 {fmt(mj(hand_site()))}" size="0.025"/>')
    a(f'            <site name="hand" pos="{fmt(mj(hand_site()))}" class="marker"/>')
    a("          </body>")
    a("        </body>")
    a("      </body>")
    a("    </body>")
    a("  </worldbody>")
    a("  <tendon>")
    a("    <!-- muscle-tendon paths -->")
    for mus in MUSCLES:
        L.extend(tendon(mus))
    a("  </tendon>")
    a("  <actuator>")
    a("    <!-- force = F0, lengthrange = LTS + (0.75, 1.05) L0, timeconst = Thelen act/deact (arm26.osim) -->")
    for mus, (f0, l0, lts, penn, tact, tdeact) in MUSCLES.items():
        lr = (lts + RANGE[0] * l0, lts + RANGE[1] * l0)
        a(f'    <muscle name="{mus}" tendon="{mus}" force="{f0:g}" timeconst="{tact:g} {tdeact:g}" tausmooth="0.1"'
          f' lengthrange="{lr[0]:.7g} {lr[1]:.7g}"/>'
          f"  <!-- L0 {l0:g} m, LTS {lts:g} m, pennation {np.degrees(penn):.3g} deg (not modelled) -->")
    a("  </actuator>")
    a("  <sensor>")
    a('    <jointpos name="shoulder_angle" joint="r_shoulder_elev"/>')
    a('    <jointvel name="shoulder_vel" joint="r_shoulder_elev"/>')
    a('    <jointpos name="elbow_angle" joint="r_elbow_flex"/>')
    a('    <jointvel name="elbow_vel" joint="r_elbow_flex"/>')
    a("    <!-- palm / object position and velocity, world frame -->")
    a('    <framepos name="hand_pos" objtype="site" objname="hand"/>')
    a('    <framelinvel name="hand_vel" objtype="site" objname="hand"/>')
    a("  </sensor>")
    a("</mujoco>")
    return "\n".join(L) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=ROOT / "models" / "arm26.xml")
    args = p.parse_args()
    args.out.write_text(document())
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
