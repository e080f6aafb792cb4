"""Write models/gait2d.xml, the planar 11-DOF, 18-muscle gait model.

The numbers come from OpenSim's gait10dof18musc (subject01) model — body masses,
inertias, joint frames and muscle path points — and from Table S-1 of the seed
dissertation (muscle parameters).  They are facts carried over; the model file itself
is generated here so that the left leg is an exact mirror of the right one and every
modelling choice is written next to the numbers it affects.

Run ``python scripts/build_gait_model.py`` after changing anything below; the tests and
``scripts/validate_model.py`` then check the result against Table S-1 and OpenSim.
Coordinates in the tables are in OpenSim's body frames (x forward, y up, z right); they
are converted to MuJoCo's (x forward, y left, z up) when written.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# Total mass of the seed's subject (ch. 4); the reference model weighs 72.6 kg.
TARGET_MASS = 76.8
REFERENCE_MASS = 72.6

# ---------------------------------------------------------------- bodies (right side)
# name: (mass kg, centre of mass, principal inertia Ixx Iyy Izz), OpenSim frames.
BODIES = {
    "pelvis": (11.3751712907406, (-0.0724378, 0.0, 0.0), (0.10423369488353, 0.0883147356454813, 0.058707499355607)),
    "torso": (33.0684545650479, (-0.0323916, 0.34551, 0.0), (1.66031441687787, 0.850707, 1.61178)),
    "femur": (8.98403823076288, (0.0, -0.195031, 0.0), (0.170220714339411, 0.0446209639530494, 0.179500857839617)),
    "tibia": (3.58100089669871, (0.0, -0.184557, 0.0), (0.0475693660337908, 0.00481356680103835, 0.048230051673149)),
    "talus": (0.0965880214888392, (0.0, 0.0, 0.0), (0.00119861044391961,) * 3),
    "calcn": (1.20735026861049, (0.102708, 0.0308124, 0.0), (0.00142646082990259, 0.00397371231187149, 0.004177492430429)),
    "toes": (0.209209654544826, (0.035537, 0.00616248, -0.0179739), (0.000101890059278756, 0.000203780118557512, 0.000101890059278756)),
}

# Joint locations in the parent frame (right side).
BACK_IN_PELVIS = (-0.103175206, 0.08350327, 0.0)
HIP_IN_PELVIS = (-0.072437806, -0.067724738, 0.08555243)
ANKLE_IN_TIBIA = (0.0, -0.42506489, 0.0)
SUBTALAR_IN_TALUS = (-0.0543288046, -0.046731461, 0.0088227216)
MTP_IN_CALCN = (0.183641904, -0.00205416, 0.0011092464)

# The reference knee is a CustomJoint whose centre slides ~1 cm with flexion.  A fixed
# hinge at KNEE_AXIS_IN_FEMUR, with the tibia origin KNEE_AXIS_TO_TIBIA from it, fits
# the reference tibia-origin path within 0.27 mm RMS over 0..75 deg flexion
# (least-squares fit, done once with the opensim package).
KNEE_AXIS_IN_FEMUR = (-0.01036239, -0.46848498, 0.0)
KNEE_AXIS_TO_TIBIA = (0.00458043, 0.01467316, 0.0)

HEAD_IN_TORSO = (0.0595133, 0.699598, 0.0)  # reference marker Top.Head
HEEL_IN_CALCN = (-0.0204819, 0.0172884, 0.0)  # reference marker R.Heel (sagittal)
# reference marker R.Toe.Tip (sagittal), on the calcaneus in the reference where the MTP
# is welded; here it is re-expressed on the toes body so it follows the free MTP joint.
TOE_IN_CALCN = (0.270734, 0.00315005, 0.0)

# The free MTP joint gets a passive spring (about its neutral angle) and damping; the
# reference welds it, and the seed does not give its passive properties.  Values chosen
# in the range of published MTP stiffness (tens of N m/rad) so the toes bend at push-off
# but do not fold under the forefoot.
MTP_STIFFNESS = 30.0  # N m / rad
MTP_DAMPING = 0.1  # N m s / rad, as every hinge (JOINT_DAMPING)

# Viscous damping of every hinge (N m s / rad): the seed gives none; the 2 ms step needs
# little.  0.5 (and 1 at the MTP) dissipated ~30 W of the predicted gait, 0.1 ~10 W, and the
# solves converge as well (issue 30; docs/realism.md).
JOINT_DAMPING = 0.1

# Joint ranges (deg): the NLP bounds, not hard limits; see PASSIVE_LIMITS.
JOINTS = {
    "hip_flexion": (-40.0, 120.0),
    "knee_angle": (-120.0, 10.0),
    "ankle_angle": (-50.0, 40.0),
    "mtp_angle": (-40.0, 80.0),
}

# Passive joint-limit moments: a linear spring acting only outside [lo, hi] deg,
# realised as a fixed tendon with a dead-band spring length.  It replaces hard limits
# so the optimiser cannot rest a joint on an NLP bound for free (a straight swing
# knee leaning on its bound was a loophole found in an earlier experiment).
PASSIVE_LIMITS = {  # joint: (lo deg, hi deg, stiffness N m / rad)
    "hip_flexion": (-25.0, 100.0, 300.0),
    "knee_angle": (-110.0, -2.0, 600.0),
    "ankle_angle": (-35.0, 25.0, 300.0),
    "mtp_angle": (-30.0, 50.0, 100.0),
}

# ---------------------------------------------------------------- muscles (Table S-1)
# abbreviation: (long name, F0 N, L0 m, tendon slack m, pennation deg)
TABLE_S1 = {
    "ham": ("hamstrings (biarticular)", 3373.9, 0.121, 0.347, 13.0),
    "bfsh": ("biceps femoris short head", 586.8, 0.110, 0.158, 15.0),
    "gmax": ("gluteus maximus", 3491.8, 0.157, 0.083, 21.0),
    "il": ("iliopsoas", 2598.6, 0.113, 0.153, 14.0),
    "rf": ("rectus femoris", 2267.4, 0.076, 0.389, 12.0),
    "vas": ("vasti", 8573.1, 0.115, 0.135, 15.0),
    "gas": ("gastrocnemius", 4183.5, 0.063, 0.403, 10.0),
    "sol": ("soleus", 6348.6, 0.044, 0.270, 22.0),
    "dor": ("dorsiflexors", 2179.7, 0.069, 0.256, 12.0),
}

# MuJoCo's force-length curves, fitted (least squares over 0.45..1.8 L0 active and
# 1.0..1.7 L0 passive) to the Millard 2012 curves of the seed's OpenSim muscles:
# max error 0.08 F0 active, 0.1 F0 passive.  MuJoCo's defaults (0.5, 1.6, 1.3) give a
# narrow active curve and a passive force of 0.5 F0 already at 1.3 L0, which made
# stretched muscles (RF in late stance, ~1.35 L0 with a rigid tendon) forbid long steps.
# fvmax 1.4 is Millard's eccentric force limit, vmax 10 L0/s its maximum velocity.
MUSCLE_CURVES = {"lmin": 0.25, "lmax": 1.9, "fpmax": 0.86, "fvmax": 1.4, "vmax": 10.0}

# MuJoCo's normalised operating range of the fibre (its `range` attribute).  With
# lengthrange = LTS + RANGE * L0, the implied optimal length is exactly L0 and the
# normalised fibre length is (l_MTU - LTS) / L0: a rigid tendon of slack length LTS.
RANGE = (0.75, 1.05)

# Muscle paths: sequences of ("site", body, xyz) and ("wrap", geom name, side-site xyz).
# Via points are the reference model's path points; its conditional and moving points
# (the patella mechanism, the gastrocnemius condyle point) are replaced as described at
# WRAPS.  The IL's conditional pelvic point (active below 45 deg hip flexion) is kept as
# a fixed via point.
PATHS = {
    "ham": [("site", "pelvis", (-0.129056, -0.105091, 0.0711468)),
            ("site", "tibia", (-0.0297545, -0.0355868, 0.0290922)),
            ("site", "tibia", (-0.0231314, -0.0556538, 0.0339063))],
    "bfsh": [("site", "femur", (0.0057362, -0.242182, 0.0268454)),
             ("site", "tibia", (-0.0297545, -0.0355868, 0.0290922)),
             ("site", "tibia", (-0.0231314, -0.0556538, 0.0339063))],
    "gmax": [("site", "pelvis", (-0.134937, 0.00891385, 0.0473356)),
             ("site", "pelvis", (-0.137704, -0.0623969, 0.0832984)),
             ("site", "femur", (-0.0516258, -0.0669988, 0.0289104)),
             ("site", "femur", (-0.0178969, -0.11656, 0.0480694))],
    "il": [("site", "pelvis", (-0.0662903, 0.0908802, 0.0296104)),
           ("site", "pelvis", (-0.024385, -0.0584011, 0.0777656)),
           ("site", "pelvis", (-0.0295079, -0.0824787, 0.0836057)),
           ("site", "femur", (0.00183558, -0.0581651, 0.00435951)),
           ("site", "femur", (-0.0215681, -0.0684902, 0.0119313))],
    "rf": [("site", "pelvis", (-0.0302251, -0.0318644, 0.0991793)),
           ("wrap", "knee_front", None),
           ("site", "tibia", (0.03400, 0.01850, 0.00138393))],
    "vas": [("site", "femur", (0.03327, -0.220729, 0.0355644)),
            ("site", "femur", (0.0384325, -0.239085, 0.0326963)),
            ("wrap", "knee_front", None),
            ("site", "tibia", (0.02855, 0.01896, 0.00177934))],
    "gas": [("site", "femur", (-0.02131, -0.45102, -0.0269601)),
            ("wrap", "knee_back", None),
            ("site", "calcn", (0.0, 0.0318395, -0.00544352))],
    "sol": [("site", "tibia", (-0.00237246, -0.151541, 0.00701851)),
            ("site", "calcn", (0.0, 0.0318395, -0.00544352))],
    "dor": [("site", "tibia", (0.0176946, -0.160536, 0.011368)),
            ("site", "tibia", (0.0325224, -0.390565, -0.0174969)),
            ("site", "calcn", (0.119758, 0.018282, -0.0313259))],
}

# Wrapping cylinders (axis lateral) on the femur: centre, radius, and the side the path
# passes (unit direction in the sagittal plane).
# * knee_back (GAS): replaces the reference's condyle point, active near extension; its
#   placement and the GAS origin were fitted to the reference knee and ankle moment arms
#   and MTU lengths (least squares over the validation ranges).
# * knee_front (RF, VAS): the reference moves the quadriceps insertion with the knee
#   angle (patella).  Here the insertion is a fixed tibial site at the patella's height,
#   fitted the same way; the cylinder, of the femoral condyles' size, only engages beyond
#   ~90 deg flexion and keeps the path from cutting through the femur in deep flexion.
WRAPS = {
    "knee_front": {"centre": (-0.01036239, -0.46848498, 0.0), "radius": 0.03, "side": (1.0, 0.0)},
    "knee_back": {"centre": (-0.02057, -0.47044, 0.0), "radius": 0.01644, "side": (-1.0, 0.0)},
}

# ---------------------------------------------------------------- contact
# Eight spheres per foot: six under the calcaneus (heel, lateral midfoot, metatarsal
# heads; medial/lateral pairs) and two under the toes, reaching to within 1 cm of the toe
# tip so a plantarflexed swing foot cannot pass its toes through the floor unnoticed.  Sphere bottoms lie on the sole
# plane SOLE_Y of the calcaneus frame (2.5 cm below its origin, as in the contact
# spheres of the reference 2D_gait model).  The heel spheres' posterior surface lies at the
# reference's heel marker (R.Heel), the back of the calcaneus: their centres 4.9 cm behind the
# ankle axis, the heel lever that lowers the foot after heel strike (model revision 3; they
# sat 1.55 cm further forward before, 3.4 cm behind the axis).  (body, name, x, z, radius)
SOLE_Y = -0.025
HEEL_RADIUS = 0.025
HEEL_X = round(HEEL_IN_CALCN[0] + HEEL_RADIUS, 4)
SPHERES = [
    ("calcn", "heel_med", HEEL_X, -0.012, HEEL_RADIUS),
    ("calcn", "heel_lat", HEEL_X, 0.012, HEEL_RADIUS),
    ("calcn", "mid_med", 0.090, -0.020, 0.015),
    ("calcn", "mid_lat", 0.090, 0.030, 0.015),
    ("calcn", "met_med", 0.165, -0.030, 0.015),
    ("calcn", "met_lat", 0.165, 0.035, 0.015),
    ("toes", "toe_med", 0.068, -0.020, 0.012),
    ("toes", "toe_lat", 0.060, 0.020, 0.012),
]
# MuJoCo contact: soft, so that heel strike gives a smooth ~20 ms force rise instead of
# a spike; the impedance starts near zero (solimp d0) and saturates over WIDTH of
# penetration.  No margin: a force acts only with penetration, never at a distance.
CONTACT = {
    "solref": "0.02 1",
    "solimp": "0.0001 0.95 0.01 0.5 2",
    "friction": "0.8 0.005 0.0001",
    "margin": 0.0,
}
TIMESTEP = 0.002

SIDES = ("r", "l")


def mj(v, side: str = "r") -> np.ndarray:
    """OpenSim (x fwd, y up, z right) -> MuJoCo (x fwd, y left, z up); mirror for left."""
    x, y, z = v
    if side == "l":
        z = -z
    return np.array([x, -z, y], dtype=float)


def fmt(v) -> str:
    return " ".join(f"{float(c):.6g}" for c in np.atleast_1d(v))


def inertial(name: str, side: str, scale: float) -> str:
    mass, com, inertia = BODIES[name]
    com = mj(com, side)
    ixx, iyy, izz = inertia
    # principal axes map with the frames: x->x, z->y, y->z
    return (f'<inertial pos="{fmt(com)}" mass="{mass * scale:.6g}" '
            f'diaginertia="{fmt(np.array([ixx, izz, iyy]) * scale)}"/>')


def joint(name: str, pos=(0.0, 0.0, 0.0)) -> str:
    lo, hi = JOINTS[name.rsplit("_", 1)[0]]
    return (f'<joint name="{name}" pos="{fmt(pos)}" range="{np.radians(lo):.6g} {np.radians(hi):.6g}"/>')


def leg(side: str, scale: float, indent: str) -> list[str]:
    s = side
    ax = mj(KNEE_AXIS_IN_FEMUR, s)
    off = mj(KNEE_AXIS_TO_TIBIA, s)
    L = []
    i = indent
    L.append(f'{i}<body name="femur_{s}" pos="{fmt(mj(HIP_IN_PELVIS, s))}">')
    L.append(f"{i}  {inertial('femur', s, scale)}")
    L.append(f"{i}  {joint('hip_flexion_' + s)}")
    L.append(f'{i}  <geom class="bone" fromto="0 0 0 {fmt(ax)}" size="0.045"/>')
    for wname, w in WRAPS.items():
        c = mj(w["centre"], s)
        L.append(f'{i}  <geom name="{wname}_{s}" class="wrap" pos="{fmt(c)}" size="{w["radius"]:.6g} 0.05"/>')
        side_pt = c + mj((w["side"][0] * 2 * w["radius"], w["side"][1] * 2 * w["radius"], 0.0), s)
        L.append(f'{i}  <site name="{wname}_side_{s}" pos="{fmt(side_pt)}" class="wrapside"/>')
    L += path_sites("femur", s, i + "  ")
    L.append(f'{i}  <body name="tibia_{s}" pos="{fmt(ax + off)}">')
    L.append(f"{i}    {inertial('tibia', s, scale)}")
    L.append(f"{i}    {joint('knee_angle_' + s, -off)}")
    ank = mj(ANKLE_IN_TIBIA, s)
    L.append(f'{i}    <geom class="bone" fromto="0 0 0 {fmt(ank)}" size="0.035"/>')
    L += path_sites("tibia", s, i + "    ")
    L.append(f'{i}    <body name="talus_{s}" pos="{fmt(ank)}">')
    L.append(f"{i}      {inertial('talus', s, scale)}")
    L.append(f"{i}      {joint('ankle_angle_' + s)}")
    L.append(f'{i}      <body name="calcn_{s}" pos="{fmt(mj(SUBTALAR_IN_TALUS, s))}">')
    L.append(f"{i}        {inertial('calcn', s, scale)}")
    mtp = mj(MTP_IN_CALCN, s)
    L.append(f'{i}        <geom class="bone" type="box" pos="{fmt(mj((0.09, -0.005, 0.0), s))}" size="0.1 0.04 0.015"/>')
    L.append(f'{i}        <site name="heel_{s}" pos="{fmt(mj(HEEL_IN_CALCN, s))}" class="marker"/>')
    L += spheres("calcn", s, i + "        ")
    L += path_sites("calcn", s, i + "        ")
    L.append(f'{i}        <body name="toes_{s}" pos="{fmt(mtp)}">')
    L.append(f"{i}          {inertial('toes', s, scale)}")
    L.append(f"{i}          {joint('mtp_angle_' + s)[:-2]} stiffness=\"{MTP_STIFFNESS:g}\" damping=\"{MTP_DAMPING:g}\"/>")
    toe = np.subtract(TOE_IN_CALCN, MTP_IN_CALCN)
    L.append(f'{i}          <site name="toe_{s}" pos="{fmt(mj(toe, s))}" class="marker"/>')
    L.append(f'{i}          <geom class="bone" type="box" pos="{fmt(mj((0.04, -0.01, 0.0), s))}" size="0.04 0.04 0.01"/>')
    L += spheres("toes", s, i + "          ")
    L.append(f"{i}        </body>")
    L.append(f"{i}      </body>")
    L.append(f"{i}    </body>")
    L.append(f"{i}  </body>")
    L.append(f"{i}</body>")
    return L


def spheres(body: str, side: str, indent: str) -> list[str]:
    out = []
    # toes frame origin sits MTP_IN_CALCN[1] below/above the calcaneus origin
    y0 = SOLE_Y - (MTP_IN_CALCN[1] if body == "toes" else 0.0)
    for b, name, x, z, r in SPHERES:
        if b != body:
            continue
        p = mj((x, y0 + r, z), side)
        out.append(f'{indent}<geom name="{name}_{side}" class="foot" pos="{fmt(p)}" size="{r:.6g}"/>')
    return out


def path_sites(body: str, side: str, indent: str) -> list[str]:
    out = []
    for mus, path in PATHS.items():
        k = 0
        for kind, where, xyz in path:
            if kind != "site":
                continue
            k += 1
            if where == body:
                out.append(f'{indent}<site name="{mus}_{side}_p{k}" pos="{fmt(mj(xyz, side))}" class="path"/>')
    return out


def tendon(mus: str, side: str) -> list[str]:
    out = [f'    <spatial name="{mus}_{side}" class="mtu">']
    k = 0
    for kind, where, _ in PATHS[mus]:
        if kind == "site":
            k += 1
            out.append(f'      <site site="{mus}_{side}_p{k}"/>')
        else:
            out.append(f'      <geom geom="{where}_{side}" sidesite="{where}_side_{side}"/>')
    out.append("    </spatial>")
    return out


def document() -> str:
    scale = TARGET_MASS / REFERENCE_MASS
    L: list[str] = []
    a = L.append
    a("<!--")
    a("  gait2d: planar musculoskeletal walking model for mjgait (generated by")
    a("  scripts/build_gait_model.py; edit that script, not this file).")
    a("")
    a("  12 bodies (pelvis, torso, femur, tibia, talus, calcn, toes x2), 11 DOF (pelvis_tx,")
    a("  pelvis_ty, pelvis_tilt; hip_flexion, knee_angle, ankle_angle, mtp_angle per side),")
    a("  18 muscles (ham bfsh gmax il rf vas gas sol dor, _r/_l), 8 contact spheres per foot.")
    a("")
    a("  Sources and choices")
    a("  * Bodies, inertias, joint frames, muscle path points: OpenSim gait10dof18musc")
    a(f"    (subject01), masses and inertias scaled by {scale:.5f} to {TARGET_MASS} kg. The torso")
    a("    is welded to the pelvis at lumbar_extension = 0; the MTP joints, welded in the")
    a("    reference, are free here.")
    a("  * Signs follow OpenSim: hip_flexion + = flexion, knee_angle - = flexion, ankle_angle")
    a("    + = dorsiflexion, mtp_angle + = toe extension (dorsiflexion). Frames: x forward,")
    a("    y left, z up; every hinge turns about -y, which is OpenSim's +z.")
    a("  * Knee: a fixed hinge replaces the reference's moving centre; it reproduces the")
    a("    reference tibia-origin path within 0.3 mm over 0..75 deg flexion.")
    a("  * Joint ranges are the optimiser's bounds only (limited=false). Joint limits act as")
    a("    passive moments: fixed tendons with dead-band springs (tendon section).")
    a("  * Muscles: MuJoCo <muscle> (rigid tendon, no pennation). force = F0 of Table S-1")
    a("    (not F0 cos(alpha0)); lengthrange = LTS + range * L0 makes the implied optimal fibre")
    a("    length L0 and the tendon slack length LTS exactly Table S-1's. vmax = 10 L0/s")
    a("    (MuJoCo's default 1.5 makes muscles far too slow), timeconst 55/65 ms (seed),")
    a("    tausmooth 0.1 to blend activation and deactivation smoothly. lmin/lmax/fpmax/fvmax")
    a("    fitted to the seed's Millard 2012 force-length curves (MuJoCo's defaults are far")
    a("    stiffer in passive stretch and narrower in active force).")
    a("  * Tendon compliance is lost: the seed tuned LTS for compliant tendons, so with a")
    a("    rigid tendon fibres of the long-tendon muscles (SOL, GAS, RF) operate longer than")
    a("    intended under load; see the README's model section for the measured excursion.")
    a("  * Muscle paths: reference via points. Conditional/moving points (patella, femoral")
    a("    condyles) are replaced by wrapping cylinders fitted to the reference moment arms")
    a("    (least squares against the reference; errors from scripts/validate_model.py).")
    a("  * Contact: 8 spheres per foot against the floor plane; soft solref/solimp give a")
    a("    smooth force onset at heel strike, no margin so no force acts at a distance.")
    a(f"  * timestep {TIMESTEP * 1000:g} ms, implicitfast (mjd_transitionFD does not support RK4);")
    a("    solver warm start disabled so a rollout is a deterministic function of its inputs.")
    a("-->")
    a('<mujoco model="gait2d">')
    a('  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>')
    a(f'  <option timestep="{TIMESTEP}" integrator="implicitfast" cone="elliptic" iterations="50" tolerance="1e-10">')
    a('    <flag warmstart="disable"/>')
    a("  </option>")
    a('  <size memory="4M"/>')
    a("  <visual><global offwidth=\"1280\" offheight=\"720\"/></visual>")
    a("  <default>")
    a(f'    <joint type="hinge" axis="0 -1 0" limited="false" damping="{JOINT_DAMPING:g}" armature="0.01"/>')
    a('    <geom contype="0" conaffinity="0" group="1" rgba="0.9 0.87 0.8 1"/>')
    a('    <site group="3" size="0.005"/>')
    a('    <default class="bone"><geom type="capsule"/></default>')
    a('    <default class="wrap"><geom type="cylinder" group="4" quat="0.7071068 0.7071068 0 0" rgba="0.5 0.5 0.9 0.3"/></default>')
    a('    <default class="wrapside"><site group="4"/></default>')
    a('    <default class="path"><site group="3" rgba="0.8 0.2 0.2 1"/></default>')
    a('    <default class="marker"><site group="2" size="0.008" rgba="0.2 0.8 0.2 1"/></default>')
    c = CONTACT
    a(f'    <default class="foot"><geom type="sphere" contype="1" conaffinity="0" condim="3" group="2"'
      f' rgba="0.2 0.5 0.9 1" solref="{c["solref"]}" solimp="{c["solimp"]}" friction="{c["friction"]}" margin="{c["margin"]}"/></default>')
    a('    <default class="mtu"><tendon rgba="0.8 0.2 0.2 1" width="0.004"/></default>')
    a('    <default class="limit"><tendon rgba="0 0 0 0"/></default>')
    curves = " ".join(f'{k}="{v:g}"' for k, v in MUSCLE_CURVES.items())
    a(f'    <muscle ctrllimited="true" ctrlrange="0 1" timeconst="0.055 0.065" {curves}'
      f' range="{RANGE[0]} {RANGE[1]}"/>')
    a("  </default>")
    a("  <worldbody>")
    a(f'    <geom name="floor" type="plane" size="50 2 0.1" contype="0" conaffinity="1" condim="3"'
      f' solref="{c["solref"]}" solimp="{c["solimp"]}" friction="{c["friction"]}" rgba="0.6 0.65 0.6 1" group="0"/>')
    a('    <light pos="0 -3 4" dir="0 1 -1" directional="true"/>')
    a("    <!-- pelvis at the origin: pelvis_tx/pelvis_ty are the pelvis position in the world -->")
    a('    <body name="pelvis" pos="0 0 0">')
    a(f"      {inertial('pelvis', 'r', scale)}")
    a('      <joint name="pelvis_tx" type="slide" axis="1 0 0" damping="0" armature="0" range="-5 50"/>')
    a('      <joint name="pelvis_ty" type="slide" axis="0 0 1" damping="0" armature="0" range="0.5 1.3"/>')
    a('      <joint name="pelvis_tilt" axis="0 -1 0" damping="0" armature="0" range="-1.0 1.0"/>')
    a('      <geom class="bone" type="box" pos="-0.07 0 0" size="0.07 0.1 0.06"/>')
    a('      <site name="pelvis_origin" pos="0 0 0" class="marker"/>')
    a(f'      <body name="torso" pos="{fmt(mj(BACK_IN_PELVIS))}">')
    a("        <!-- welded to the pelvis (no joint): one trunk segment -->")
    a(f"        {inertial('torso', 'r', scale)}")
    a('        <geom class="bone" fromto="0 0 0.02 0 0 0.55" size="0.1"/>')
    a('        <geom class="bone" type="sphere" pos="0.03 0 0.62" size="0.09"/>')
    a(f'        <site name="head" pos="{fmt(mj(HEAD_IN_TORSO))}" class="marker"/>')
    a("      </body>")
    L.extend(path_sites("pelvis", "r", "      "))
    L.extend(path_sites("pelvis", "l", "      "))
    for s in SIDES:
        L.extend(leg(s, scale, "      "))
    a("    </body>")
    a("  </worldbody>")
    a("  <tendon>")
    a("    <!-- muscle-tendon paths -->")
    for s in SIDES:
        for mus in TABLE_S1:
            L.extend(tendon(mus, s))
    a("    <!-- passive joint-limit moments: spring acts only outside the dead band (rad) -->")
    for s in SIDES:
        for j, (lo, hi, k) in PASSIVE_LIMITS.items():
            a(f'    <fixed name="limit_{j}_{s}" class="limit" springlength="{np.radians(lo):.6g} {np.radians(hi):.6g}"'
              f' stiffness="{k:g}"><joint joint="{j}_{s}" coef="1"/></fixed>')
    a("  </tendon>")
    a("  <actuator>")
    a("    <!-- force = F0, lengthrange = LTS + (0.75, 1.05) L0; Table S-1 (seed appendix A) -->")
    for s in SIDES:
        for mus, (long, f0, l0, lts, penn) in TABLE_S1.items():
            lr = (lts + RANGE[0] * l0, lts + RANGE[1] * l0)
            a(f'    <muscle name="{mus}_{s}" tendon="{mus}_{s}" force="{f0:g}" tausmooth="0.1" lengthrange="{lr[0]:.6g} {lr[1]:.6g}"/>'
              f"  <!-- {long}: L0 {l0:g} m, LTS {lts:g} m, pennation {penn:g} deg (not modelled) -->")
    a("  </actuator>")
    a("  <sensor>")
    a("    <!-- net contact force of each foot on the floor, world frame -->")
    for s in SIDES:
        a(f'    <contact name="grf_{s}" subtree1="calcn_{s}" geom2="floor" data="force" reduce="netforce"/>')
    a("    <!-- the toes' share of it, and the heel/toe speeds: swing-contact diagnostics -->")
    for s in SIDES:
        a(f'    <contact name="grf_toes_{s}" subtree1="toes_{s}" geom2="floor" data="force" reduce="netforce"/>')
    a('    <subtreecom name="com" body="pelvis"/>')
    a('    <subtreelinvel name="com_vel" body="pelvis"/>')
    a('    <framepos name="head" objtype="site" objname="head"/>')
    for s in SIDES:
        a(f'    <framepos name="heel_{s}" objtype="site" objname="heel_{s}"/>')
        a(f'    <framepos name="toe_{s}" objtype="site" objname="toe_{s}"/>')
    for s in SIDES:
        a(f'    <framelinvel name="heel_vel_{s}" objtype="site" objname="heel_{s}"/>')
        a(f'    <framelinvel name="toe_vel_{s}" objtype="site" objname="toe_{s}"/>')
    a("    <!-- per muscle (actuator order): MTU length (m), velocity (m/s, + = lengthening) and")
    a("         force (N, negative when pulling), for the stress and metabolic costs -->")
    muscles = [f"{mus}_{s}" for s in SIDES for mus in TABLE_S1]
    for kind, prefix in (("actuatorpos", "len"), ("actuatorvel", "vel"), ("actuatorfrc", "frc")):
        for m in muscles:
            a(f'    <{kind} name="{prefix}_{m}" actuator="{m}"/>')
    a("  </sensor>")
    a("</mujoco>")
    return "\n".join(L) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=ROOT / "models" / "gait2d.xml")
    args = p.parse_args()
    args.out.write_text(document())
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
