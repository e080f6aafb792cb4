"""Rerun recordings of solves: the model walking, ground forces, gait curves, solver progress.

:class:`RerunLogger` owns its own ``rr.RecordingStream`` (never Rerun's global one) and
writes to a live viewer (``spawn=True`` or ``connect=ADDRESS``) and/or an ``.rrd`` file
(``path=...``, works headless).  It is an IPOPT :data:`~mjgait.ocp.solver.IterationCallback`,
logs a final :class:`~mjgait.ocp.Solution` and, for bilevel runs, each CMA-ES generation.

Entity layout (``<body>``, ``<side>``, ... are model names)::

    world                               view coordinates (z up), static
    world/floor                         a floor strip under the stride as a thin box, static (other world-body geoms: world/geoms/<kind>)
    world/bodies/<body>                 Transform3D per sample (body pose in the world)
    world/bodies/<body>/geoms/<kind>    boxes | capsules | spheres | ellipsoids | cylinders, static, body frame
    world/grf/<side>                    Arrows3D: ground reaction on the foot at its centre of pressure
    world/com                           Points3D: whole-body centre of mass
    world/muscles/<muscle>              LineStrips3D: muscle path coloured by activation
    curves/joint_angles/<joint>         Scalars, deg (hinge joints)
    curves/joint_positions/<joint>      Scalars, m (slide joints)
    curves/grf/<side>/<axis>            Scalars, %BW of the ground reaction on the foot (foreaft, lateral, vertical)
    curves/joint_angles/<var>_ref/<mean|lo|hi>, curves/grf/<side>/<axis>_ref/...
                                        Scalars, a measured gait's mean and mean -/+ SD (log_reference)
    curves/activations/<muscle>         Scalars, 0..1
    curves/devices/<actuator>/control   Scalars, control of each actuator that is not a muscle
    curves/devices/<actuator>/torque    Scalars, gear x actuator force, N m (hinge joint; else .../force, N)
    costs/total, costs/<term>           Scalars, weighted cost contributions
    solver/<objective|inf_pr|inf_du|mu> Scalars, IPOPT progress; solver/log10/<...> their log10
    solution/summary                    TextDocument (markdown) of the last logged solution, static
    solution/ipopt/<objective|log10_inf_pr|log10_inf_du>  BarChart of its IPOPT history, static
    bilevel/<best_e|sigma|evaluations|failures>, bilevel/best_w/<w>, bilevel/mean_w/<w>

Timelines:

* ``iteration`` (sequence): IPOPT progress every callback call; every ``every``
  iterations the cost terms and the pose at 0 % of the cycle (so the 3-D view shows the
  current iterate while scrubbing iterations).  Counts on across consecutive solves.
* ``gait_cycle_pct`` (sequence, whole percent 0..99; a stride of more samples is taken
  at the nearest sample to each percent, :meth:`mjgait.stride.Stride.percent_grid`):
  the motion over the full stride (periodic
  half-cycle problems are continued by their mirror image and rotated so 0 % is right
  heel strike, like :func:`mjgait.measures.stride_cycle`) or over the optimised span.
  Each refresh re-logs the stride at the same percentages, so the viewer's latest-at
  queries (3-D view) show the newest iterate.
* ``time`` (duration, s): the final solution only.
* ``generation`` (sequence): bilevel progress.

The gait curves (``curves/...``) are logged by :meth:`RerunLogger.log_solution` only:
a time-series plot keeps every value ever logged at a time point, so curves re-logged at
each refresh would pile up into a band rather than show the newest iterate.
"""

from __future__ import annotations

import importlib.util
import re
import shutil
import sys
import uuid
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from ..errors import ConfigError, MjgaitError
from ..model import Model
from ..stride import Stride

if TYPE_CHECKING:  # rerun (~1 s to import) is imported where used, so building the CLI parser stays fast
    import rerun as rr
    import rerun.blueprint as rrb

    from ..bilevel import GenerationInfo
    from ..ocp import MultipleShooting, Solution
    from ..reference import GaitCycle

APPLICATION_ID = "mjgait"
ITERATION = "iteration"
GAIT_CYCLE_PCT = "gait_cycle_pct"
TIME = "time"
GENERATION = "generation"
SPAWN = "spawn"  # the value ``--rerun`` takes when given without one
FLOOR_HALF_SIZE = (2.5, 0.6)  # m, the floor strip drawn (fore-aft, lateral)
FLOOR_CENTRE_X = 1.5  # m ahead of the start
DEFAULT_PORT = 9876

_SIDE_COLOURS = {"r": (220, 60, 50, 255), "l": (50, 100, 220, 255)}
_COM_COLOUR = (30, 30, 30, 255)
_MUSCLE_OFF = np.array([90.0, 110.0, 160.0])  # colour at activation 0
_MUSCLE_ON = np.array([230.0, 30.0, 30.0])  # ... and at activation 1
_GRF_AXES = ("foreaft", "lateral", "vertical")


# ---------------------------------------------------------------- sample preparation
_Span = Stride  # what the drawing code reads: samples, ctrl, pct, time, columns, col()


def _ctrl_mirror(model: Model) -> np.ndarray | None:
    try:
        return model.mirror.ctrl
    except MjgaitError:
        return None


# ---------------------------------------------------------------- kinematics
@dataclass(frozen=True)
class _Frames:
    """What MuJoCo computes at each sample for drawing."""

    xpos: np.ndarray  # (K, nbody, 3)
    xquat: np.ndarray  # (K, nbody, 4) x, y, z, w (Rerun's order)
    cop: dict[str, np.ndarray]  # side -> (K, 3) centre of pressure on the floor (NaN when unloaded)
    foot: dict[str, np.ndarray]  # side -> (K, 3) mean position of the foot's contact geoms
    com: np.ndarray  # (K, 3) whole-body centre of mass
    paths: dict[int, list[list[np.ndarray]]]  # muscle actuator id -> per sample, its path pieces
    actuator_force: np.ndarray  # (K, nu)


@dataclass(frozen=True)
class _Feet:
    """Per side: the contact geoms of the foot and the floor geoms (from the grf sensors)."""

    foot_geoms: dict[str, frozenset[int]]
    floor_geoms: frozenset[int]
    floor_z: float


def _subtree(mj: mujoco.MjModel, root: int) -> set[int]:
    out = set()
    for b in range(mj.nbody):
        a = b
        while True:
            if a == root:
                out.add(b)
                break
            if a == 0:
                break
            a = int(mj.body_parentid[a])
    return out


def _feet(model: Model) -> _Feet:
    """Feet from the ``grf_<side>`` force sensors: a contact sensor's subtree1 is the foot,
    its geom2 the floor (without one, the subtree of ``calcn_<side>``).  Sensors on part of
    another one's foot (e.g. ``grf_toes_r`` inside ``grf_r``) are not feet."""
    mj = model.mj
    floor: set[int] = set()
    roots: dict[str, int] = {}
    for name, sl in model.sensor_slices.items():
        m = re.fullmatch(r"grf_(\w+)", name)
        if m is None or sl.stop - sl.start != 3:
            continue
        side = m.group(1)
        sid = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_SENSOR, name)
        root = -1
        if int(mj.sensor_type[sid]) == int(mujoco.mjtSensor.mjSENS_CONTACT):
            if int(mj.sensor_objtype[sid]) in (int(mujoco.mjtObj.mjOBJ_XBODY), int(mujoco.mjtObj.mjOBJ_BODY)):
                root = int(mj.sensor_objid[sid])
            if int(mj.sensor_reftype[sid]) == int(mujoco.mjtObj.mjOBJ_GEOM) and mj.sensor_refid[sid] >= 0:
                floor.add(int(mj.sensor_refid[sid]))
        if root < 0:
            root = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, f"calcn_{side}")
        if root > 0:
            roots[side] = root
    subtrees = {side: _subtree(mj, root) for side, root in roots.items()}
    feet = {}
    for side, root in roots.items():
        if any(root in subtrees[other] and root != roots[other] for other in roots if other != side):
            continue  # part of another foot
        feet[side] = frozenset(g for g in range(mj.ngeom) if mj.geom_bodyid[g] in subtrees[side]
                               and (mj.geom_contype[g] or mj.geom_conaffinity[g]))
    floor = floor or {g for g in range(mj.ngeom) if mj.geom_bodyid[g] == 0}
    floor_z = float(min((mj.geom_pos[g][2] for g in floor), default=0.0))
    return _Feet(foot_geoms=feet, floor_geoms=frozenset(floor), floor_z=floor_z)


def _muscle_tendons(model: Model) -> dict[int, int]:
    """Muscle actuator id -> the tendon it pulls on (muscles acting on tendons only)."""
    mj = model.mj
    out = {}
    for a in model.muscle_ids:
        if int(mj.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_TENDON):
            out[int(a)] = int(mj.actuator_trnid[a, 0])
    return out


def _kinematics(model: Model, data: mujoco.MjData, span: _Span, feet: _Feet,
                tendons: dict[int, int]) -> _Frames:
    """mj_forward at every sample: body poses, centres of pressure, muscle paths, forces."""
    mj = model.mj
    K = span.samples.shape[0]
    xpos = np.empty((K, mj.nbody, 3))
    xquat = np.empty((K, mj.nbody, 4))
    force = np.empty((K, mj.nu))
    cop = {side: np.full((K, 3), np.nan) for side in feet.foot_geoms}
    foot = {side: np.zeros((K, 3)) for side in feet.foot_geoms}
    foot_ids = {side: np.array(sorted(g), dtype=int) for side, g in feet.foot_geoms.items()}
    is_floor = np.zeros(mj.ngeom, dtype=bool)
    is_floor[list(feet.floor_geoms)] = True
    is_foot = {side: np.isin(np.arange(mj.ngeom), ids) for side, ids in foot_ids.items()}
    com = np.empty((K, 3))
    paths: dict[int, list[list[np.ndarray]]] = {a: [] for a in tendons}
    wrench = np.zeros(6)
    nx = model.nx
    for k in range(K):
        model.set_state(data, span.samples[k, :nx])
        data.ctrl[:] = span.ctrl[k]
        mujoco.mj_forward(mj, data)
        xpos[k] = data.xpos
        xquat[k] = data.xquat[:, [1, 2, 3, 0]]
        force[k] = data.actuator_force
        com[k] = data.subtree_com[0]
        ncon = data.ncon
        pair = data.contact.geom[:ncon] if ncon else np.zeros((0, 2), dtype=int)
        on_floor = is_floor[pair]
        for side in feet.foot_geoms:
            if len(foot_ids[side]):
                foot[side][k] = data.geom_xpos[foot_ids[side]].mean(axis=0)
            on_foot = is_foot[side][pair]
            hits = np.flatnonzero((on_foot[:, 0] & on_floor[:, 1]) | (on_foot[:, 1] & on_floor[:, 0]))
            if not len(hits):
                continue
            fn = np.empty(len(hits))
            for j, i in enumerate(hits):
                mujoco.mj_contactForce(mj, data, int(i), wrench)
                fn[j] = abs(wrench[0])
            if fn.sum() > 1e-9:
                cop[side][k] = fn @ data.contact.pos[hits] / fn.sum()
        points = data.wrap_xpos.reshape(-1, 3)
        objs = data.wrap_obj.ravel()
        for a, t in tendons.items():
            adr, num = int(data.ten_wrapadr[t]), int(data.ten_wrapnum[t])
            pts, obj = points[adr:adr + num], objs[adr:adr + num]
            if not (obj == -2).any():
                paths[a].append([pts.copy()] if num > 1 else [])
                continue
            # pulleys split the path into pieces
            cuts = np.flatnonzero(obj == -2)
            pieces = [p for p in np.split(pts, cuts) if len(p)]
            pieces = [p[1:] if i and len(p) else p for i, p in enumerate(pieces)]  # drop the pulley rows
            paths[a].append([p.copy() for p in pieces if len(p) > 1])
    return _Frames(xpos=xpos, xquat=xquat, cop=cop, foot=foot, com=com, paths=paths, actuator_force=force)


# ---------------------------------------------------------------- logger
def _entity(*parts: str) -> str:
    import rerun as rr  # noqa: PLC0415

    return "/".join(rr.escape_entity_path_part(p) for p in parts)


def _grpc_url(address: str) -> str:
    """A viewer address: a full rerun+http(s):// or rerun:// URL, HOST:PORT, or PORT."""
    a = address.strip()
    if "://" in a:
        if not re.match(r"^rerun(\+https?)?://", a):
            raise ConfigError(f"Rerun address must start with rerun://, rerun+http:// or rerun+https://, got '{a}'")
        return a
    if re.fullmatch(r"\d{1,5}", a):
        return f"rerun+http://127.0.0.1:{a}/proxy"
    if re.fullmatch(r"[\w.\-]+:\d{1,5}", a):
        return f"rerun+http://{a}/proxy"
    raise ConfigError(f"'{address}' is neither an .rrd file nor a Rerun viewer address "
                      "(HOST:PORT, PORT or rerun+http://HOST:PORT/proxy)")


def _check_viewer_answers(url: str, timeout: float = 3.0) -> None:
    """Refuse a viewer address nothing listens on, in one line, before any work (Rerun's
    own client retries for ~13 s and prints its Rust log lines)."""
    import socket  # noqa: PLC0415
    from urllib.parse import urlsplit  # noqa: PLC0415

    parts = urlsplit(url.replace("rerun://", "rerun+http://", 1))
    host = parts.hostname or "127.0.0.1"
    port = parts.port or (443 if parts.scheme.endswith("https") else 80)
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        raise ConfigError(f"no Rerun viewer answers at {host}:{port} ({exc.strerror or exc}); start one "
                          f"(`rerun`), or give --rerun FILE.rrd or --rerun alone to spawn one") from None


def _is_walker(model: Model | None) -> bool:
    """Whether the 3-D view shows a walker (None: not known yet, assumed)."""
    return model is None or "pelvis_tx" in model.joint_names


def _eye(model: Model | None) -> dict:
    """The 3-D view's camera: a side view following the pelvis for a walking model; for
    another model (the arm), a side view framing its bodies at the reference pose."""
    if _is_walker(model):
        return {"position": [0.5, -3.6, 1.1], "look_target": [0.5, 0.0, 0.9], "tracking_entity": "world/bodies/pelvis"}
    data = mujoco.MjData(model.mj)
    mujoco.mj_kinematics(model.mj, data)
    pts = data.xpos[1:]
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    extent = float(max(np.ptp(pts, axis=0).max(), 0.2))
    return {"position": [float(centre[0]), float(centre[1] - 2.2 * extent), float(centre[2] + 0.2 * extent)],
            "look_target": [float(c) for c in centre]}


def default_blueprint(model: Model | None = None, bilevel: bool = False) -> rrb.Blueprint:
    """The viewer layout: model and solver progress left, gait curves right; the camera
    as :func:`_eye` sets it for ``model``; a ``bilevel`` run opens on its search's tab."""
    import rerun.blueprint as rrb  # noqa: PLC0415

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="world", name="model", eye_controls=rrb.EyeControls3D(
                    kind=rrb.Eye3DKind.Orbital, eye_up=[0.0, 0.0, 1.0], **_eye(model))),
                rrb.Tabs(
                    rrb.BarChartView(origin="solution/ipopt/objective", name="IPOPT objective per iteration"),
                    rrb.BarChartView(origin="solution/ipopt/log10_inf_pr", name="IPOPT log10 inf_pr"),
                    rrb.TimeSeriesView(origin="solver", contents=["solver/objective"],
                                       name="IPOPT objective (iteration timeline)"),
                    rrb.TimeSeriesView(origin="solver/log10", name="IPOPT log10 inf_pr, inf_du, mu"),
                    rrb.TimeSeriesView(origin="costs", name="cost terms"),
                    rrb.TimeSeriesView(origin="bilevel", name="bilevel (generation timeline)"),
                    rrb.BarChartView(origin="solution/bilevel/best_e", name="bilevel best e per generation"),
                    active_tab="bilevel best e per generation" if bilevel else None,
                ),
                row_shares=[3, 2],
            ),
            rrb.Tabs(
                rrb.TimeSeriesView(origin="curves/joint_angles", name="joint angles (deg)"),
                rrb.TimeSeriesView(origin="curves/grf", name="GRF (%BW)"),
                rrb.TimeSeriesView(origin="curves/activations", name="activations"),
                rrb.TimeSeriesView(origin="curves/devices", name="devices"),
                rrb.TimeSeriesView(origin="curves/joint_positions", name="joint positions (m)"),
                rrb.TextDocumentView(origin="solution", name="solution"),
            ),
            column_shares=[1, 1],
        ),
        rrb.TimePanel(timeline=GAIT_CYCLE_PCT),
        collapse_panels=False,
    )


class RerunLogger:
    """Logs solves to Rerun; usable directly as ``solve(..., callback=logger)``.

    Sinks: ``path`` (an .rrd file, headless), ``spawn`` (start a viewer on ``port``) and/or
    ``connect`` (a running viewer's address); at least one.  ``every`` refreshes the
    animation and cost terms every that many IPOPT iterations (0: never; progress is
    logged at every call).  ``grf_scale`` is the arrow length per body weight (m).
    Use as a context manager, or call :meth:`close`, so the file is complete.
    """

    def __init__(self, model: Model | None = None, *, name: str = "mjgait", path: str | Path | None = None,
                 spawn: bool = False, connect: str | None = None, port: int = DEFAULT_PORT, every: int = 10,
                 grf_scale: float = 1.0, geom_groups: Sequence[int] = (0, 1, 2), muscles: bool = True,
                 weight_names: Sequence[str] | None = None, blueprint: bool = True, bilevel: bool = False):
        import rerun as rr  # noqa: PLC0415

        if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 0:
            raise ConfigError(f"Rerun refresh interval must be a non-negative integer, got {every!r}")
        if not (np.isfinite(grf_scale) and grf_scale > 0):
            raise ConfigError(f"GRF arrow scale must be positive, got {grf_scale}")
        if path is None and not spawn and connect is None:
            raise ConfigError("RerunLogger needs a sink: path='x.rrd', spawn=True or connect=ADDRESS")
        url = _grpc_url(connect) if connect is not None else None
        if url is not None:
            _check_viewer_answers(url)
        self.every = int(every)
        self.grf_scale = float(grf_scale)
        self.geom_groups = tuple(int(g) for g in geom_groups)
        self.muscles = bool(muscles)
        self.weight_names = None if weight_names is None else tuple(str(n) for n in weight_names)
        self.name = str(name)
        self.path = None if path is None else Path(path)
        self.n_calls = 0  # IPOPT callback calls logged
        self.n_refreshes = 0
        self.n_solutions = 0
        self.n_generations = 0
        self._best_gait: str | None = None  # the best-gait file last drawn (bilevel)
        self._best_e_history: list[float] = []
        self.model: Model | None = None
        self._data: mujoco.MjData | None = None
        self._feet: _Feet | None = None
        self._tendons: dict[int, int] = {}
        self._styled: set[str] = set()
        self._offset = 0  # added to IPOPT's iteration count so consecutive solves continue the timeline
        self._last_raw: int | None = None
        self._last_iteration: int | None = None
        self._closed = False
        self._stream = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
        bp = default_blueprint(model, bilevel) if blueprint else None
        self._bilevel = bool(bilevel)
        self._blueprint_for_model = blueprint and model is None  # the camera is set when a model arrives
        sinks: list[Any] = []
        try:
            if spawn:
                self._stream.spawn(port=int(port), connect=False)
                sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{int(port)}/proxy"))
            if url is not None:
                sinks.append(rr.GrpcSink(url))
            if self.path is not None:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                sinks.append(rr.FileSink(str(self.path)))
            self._stream.set_sinks(*sinks, default_blueprint=bp)
        except (OSError, RuntimeError, ValueError) as exc:
            raise ConfigError(f"cannot open the Rerun sink: {exc}") from exc
        self._stream.send_recording_name(self.name)
        self._stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if model is not None:
            self._use_model(model)

    # ------------------------------------------------------------------ lifecycle
    @property
    def stream(self) -> rr.RecordingStream:
        """The recording stream this logger owns (for extra, user-side logging)."""
        return self._stream

    def flush(self) -> None:
        """Push everything logged so far to the sinks (an unreachable viewer only warns:
        losing the live view must not fail a solve)."""
        if self._closed:
            return
        try:
            self._stream.flush()
        except RuntimeError as exc:
            warnings.warn(f"Rerun sink did not take all data: {exc}", RuntimeWarning, stacklevel=2)

    def close(self) -> None:
        """Flush and close every sink (the .rrd file gets its footer).  Idempotent."""
        if self._closed:
            return
        self.flush()
        self._stream.disconnect()
        self._closed = True

    def __enter__(self) -> RerunLogger:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise ConfigError("this RerunLogger is closed")

    # ------------------------------------------------------------------ model
    def _use_model(self, model: Model) -> Model:
        """Adopt ``model`` (drawing its geometry once) or check it matches the one drawn."""
        if self.model is None:
            self.model = model
            self._data = mujoco.MjData(model.mj)
            self._feet = _feet(model)
            self._tendons = _muscle_tendons(model) if self.muscles else {}
            self._log_geometry(model)
            if self._blueprint_for_model and not _is_walker(model):  # the camera frames it instead
                self._stream.send_blueprint(default_blueprint(model, self._bilevel))
        elif model is not self.model and (model.mj.nbody != self.model.mj.nbody or model.nx != self.model.nx
                                          or model.nu != self.model.nu):
            raise ConfigError(f"model '{model.name}' does not match the model this Rerun recording draws "
                              f"('{self.model.name}')")
        return self.model

    def _log_geometry(self, model: Model) -> None:
        import rerun as rr  # noqa: PLC0415

        mj = model.mj
        kinds: dict[tuple[int, str], dict[str, list]] = {}
        for g in range(mj.ngeom):
            if int(mj.geom_group[g]) not in self.geom_groups:
                continue
            body = int(mj.geom_bodyid[g])
            gtype = int(mj.geom_type[g])
            size = np.asarray(mj.geom_size[g], float)
            pos = np.asarray(mj.geom_pos[g], float)
            wxyz = np.asarray(mj.geom_quat[g], float)
            xyzw = wxyz[[1, 2, 3, 0]]
            colour = np.clip(np.round(255 * np.asarray(mj.geom_rgba[g])), 0, 255).astype(np.uint8)
            if gtype == int(mujoco.mjtGeom.mjGEOM_PLANE):
                # a strip under the walked stride (from 1 m behind the start, 4 m long), not
                # the model's whole plane, so the 3-D view frames the walker
                hx, hy = FLOOR_HALF_SIZE
                pos = pos + np.array([FLOOR_CENTRE_X, 0.0, 0.0])
                thick = 0.005
                down = np.zeros(3)
                mujoco.mju_rotVecQuat(down, np.array([0.0, 0.0, -thick]), wxyz)
                self._stream.log("world/floor", rr.Boxes3D(half_sizes=[[hx, hy, thick]], centers=[pos + down],
                                                         quaternions=[xyzw], colors=[colour],
                                                         fill_mode=rr.components.FillMode.Solid), static=True)
                continue
            if gtype == int(mujoco.mjtGeom.mjGEOM_BOX):
                kind, item = "boxes", {"half_sizes": size, "centers": pos}
            elif gtype == int(mujoco.mjtGeom.mjGEOM_SPHERE):
                kind, item = "spheres", {"radii": size[0], "centers": pos}
            elif gtype == int(mujoco.mjtGeom.mjGEOM_ELLIPSOID):
                kind, item = "ellipsoids", {"half_sizes": size, "centers": pos}
            elif gtype == int(mujoco.mjtGeom.mjGEOM_CAPSULE):
                # Rerun's capsule runs from its origin along +z; MuJoCo's is centred on pos
                axis = np.zeros(3)
                mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, size[1]]), wxyz)
                kind, item = "capsules", {"radii": size[0], "lengths": 2 * size[1], "translations": pos - axis}
            elif gtype == int(mujoco.mjtGeom.mjGEOM_CYLINDER):
                kind, item = "cylinders", {"radii": size[0], "lengths": 2 * size[1], "centers": pos}
            else:
                continue  # meshes, height fields, SDFs: not drawn
            item["quaternions"] = xyzw
            item["colors"] = colour
            batch = kinds.setdefault((body, kind), {})
            for key, value in item.items():
                batch.setdefault(key, []).append(value)
        archetypes = {"boxes": rr.Boxes3D, "spheres": rr.Ellipsoids3D, "ellipsoids": rr.Ellipsoids3D,
                      "capsules": rr.Capsules3D, "cylinders": rr.Cylinders3D}
        names = self._body_names(model)
        for (body, kind), batch in kinds.items():
            root = ("world",) if body == 0 else ("world", "bodies", names[body])
            self._stream.log(_entity(*root, "geoms", kind),
                             archetypes[kind](**batch, fill_mode=rr.components.FillMode.Solid), static=True)

    @staticmethod
    def _body_names(model: Model) -> list[str]:
        return [mujoco.mj_id2name(model.mj, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}" for b in range(model.mj.nbody)]

    # ------------------------------------------------------------------ IPOPT callback
    def __call__(self, iteration: int, info: dict, ms: MultipleShooting, y: np.ndarray) -> None:
        """IPOPT progress now; cost terms and the animation every ``every`` iterations."""
        import rerun as rr  # noqa: PLC0415

        self._check_open()
        raw = int(iteration)
        if self._last_raw is not None and raw <= self._last_raw:  # a new solve: continue the timeline
            self._offset = (self._last_iteration or 0) + 1 - raw
        self._last_raw = raw
        it = self._offset + raw
        self._last_iteration = it
        values = {k: float(info[k]) for k in ("objective", "inf_pr", "inf_du", "mu") if k in info}
        idx = [rr.TimeColumn(ITERATION, sequence=[it])]
        for key, v in values.items():
            self._scalars(_entity("solver", key), idx, [v])
            if key != "objective":
                self._scalars(_entity("solver", "log10", key), idx, [np.log10(max(abs(v), 1e-300))])
        self.n_calls += 1
        if self.every and raw % self.every == 0:
            model = self._use_model(ms.model)
            ev = ms.evaluate(y)
            tr = ev.traj
            per = ms.problem.periodicity
            span = Stride.from_samples(tr.samples, tr.U, tr.substeps, tr.T, ms.layout.columns,
                                       None if per is None else per.sample_perm,
                                       {} if per is None else dict(per.sample_advance),
                                       None if per is None else _ctrl_mirror(model))
            self._log_costs(it, float(ev.cost), ev.parts)
            self._log_world(span.percent_grid(), it, with_time=False)
            self.n_refreshes += 1

    # ------------------------------------------------------------------ solutions
    def log_solution(self, sol: Solution, model: Model | None = None) -> None:
        """The final (or any) solution: animation, gait curves, cost terms and a summary.

        If this logger saw no IPOPT callbacks, the solution's own iteration history is
        logged as the solver progress."""
        import rerun as rr  # noqa: PLC0415

        self._check_open()
        if model is not None:
            model = self._use_model(model)
        elif self.model is None:
            raise ConfigError("log_solution needs the model the solution belongs to")
        else:
            model = self.model
        if sol.X.shape[1] != model.nx or sol.U.shape[1] != model.nu or tuple(sol.columns[:model.nx]) != model.state_labels:
            raise ConfigError(f"solution of '{sol.model_name}' does not belong to model '{model.name}'")
        if self.n_calls == 0 and self.n_solutions == 0 and sol.history.get("iteration"):
            self._log_history(sol.history)
        it = self._last_iteration if self._last_iteration is not None else int(sol.iterations)
        span = Stride.from_solution(sol, _ctrl_mirror(model) if sol.mirror_columns is not None else None).percent_grid()
        self._log_costs(it, float(sol.cost), sol.cost_terms)
        frames = self._log_world(span, it, with_time=True)
        self._log_curves(span, frames)
        self._stream.log("solution/summary", rr.TextDocument(_summary_markdown(sol.summary()),
                                                             media_type="text/markdown"), static=True)
        # the whole IPOPT history as static bars: visible on whichever timeline the viewer shows
        for key in ("objective", "inf_pr", "inf_du"):
            v = np.asarray(sol.history.get(key, []), float)
            if v.size:
                v = v if key == "objective" else np.log10(np.maximum(np.abs(v), 1e-300))
                self._stream.log(_entity("solution", "ipopt", key if key == "objective" else f"log10_{key}"),
                                 rr.BarChart(v), static=True)
        self.n_solutions += 1

    def _log_history(self, history: dict) -> None:
        import rerun as rr  # noqa: PLC0415

        its = np.asarray(history["iteration"], dtype=np.int64)
        idx = [rr.TimeColumn(ITERATION, sequence=its)]
        for key in ("objective", "inf_pr", "inf_du", "mu"):
            if key in history and len(history[key]) == len(its):
                v = np.asarray(history[key], float)
                self._scalars(_entity("solver", key), idx, v)
                if key != "objective":
                    self._scalars(_entity("solver", "log10", key), idx, np.log10(np.maximum(np.abs(v), 1e-300)))
        self._last_iteration = int(its.max()) if its.size else None

    # ------------------------------------------------------------------ bilevel
    def log_generation(self, info: GenerationInfo) -> None:
        """One CMA-ES generation (a :class:`~mjgait.bilevel.GenerationInfo`); usable as the
        bilevel per-generation callback."""
        import rerun as rr  # noqa: PLC0415

        self._check_open()
        g = int(info.generation)
        idx = [rr.TimeColumn(GENERATION, sequence=[g])]
        best_e = float(info.best_e) if info.best_e is not None else float("nan")
        if np.isfinite(best_e):
            self._scalars("bilevel/best_e", idx, [best_e])
        # the search so far as a static bar chart: visible on whichever timeline the viewer shows
        self._best_e_history.append(best_e)
        self._stream.log("solution/bilevel/best_e", rr.BarChart(np.asarray(self._best_e_history, float)), static=True)
        self._scalars("bilevel/sigma", idx, [float(info.sigma)])
        for key in ("evaluations", "failures"):
            if hasattr(info, key):
                self._scalars(f"bilevel/{key}", idx, [float(getattr(info, key))])
        for label, w in (("best_w", info.best_w), ("mean_w", getattr(info, "mean_w", None))):
            if w is None:
                continue
            w = np.asarray(w, float).ravel()
            names = self.weight_names if self.weight_names and len(self.weight_names) == len(w) else \
                tuple(f"w{i + 1}" for i in range(len(w)))
            for n, v in zip(names, w):
                self._scalars(_entity("bilevel", label, n), idx, [float(v)])
        payload = getattr(info, "best_payload", None)
        if self.model is not None and isinstance(payload, (str, Path)) and str(payload) != self._best_gait \
                and Path(payload).is_file():
            self._log_best_gait(Path(payload), g, best_e)
        self.n_generations += 1

    def _log_best_gait(self, path: Path, generation: int, best_e: float) -> None:
        """The best evaluation's gait when it changes: the walker and the curves over the
        stride (replacing the previous best's), its 0 % pose on the generation timeline."""
        import rerun as rr  # noqa: PLC0415

        from ..ocp import Solution  # noqa: PLC0415

        sol = Solution.load(path)
        model = self.model
        if sol.X.shape[1] != model.nx or tuple(sol.columns[:model.nx]) != model.state_labels:
            return  # a lower level of another model: nothing to draw it on
        span = Stride.of(sol, model).percent_grid()  # bilevel lower levels walk
        frames = self._log_world(span, generation, with_time=False, step=GENERATION)
        self._log_curves(span, frames)
        self._stream.log("solution/summary", rr.TextDocument(
            f"**Best gait so far** (generation {generation}, e = {best_e:.4g}): `{path.name}`\n\n"
            + _summary_markdown(sol.summary()), media_type="text/markdown"), static=True)
        self._best_gait = str(path)

    # ------------------------------------------------------------------ pieces
    def _scalars(self, entity: str, indexes: list, values, label: str | None = None) -> None:
        import rerun as rr  # noqa: PLC0415

        if entity not in self._styled:
            self._stream.log(entity, rr.SeriesLines(names=label or entity.rsplit("/", 1)[-1]), static=True)
            self._styled.add(entity)
        self._stream.send_columns(entity, indexes=indexes,
                                  columns=rr.Scalars.columns(scalars=np.asarray(values, float)))

    def log_reference(self, cycle: GaitCycle) -> None:
        """A measured gait's mean and mean ± SD beside the simulated curves, on the
        percent-of-stride timeline: ``curves/joint_angles/<var>_ref/{mean,lo,hi}`` (deg)
        and ``curves/grf/<side>/<axis>_ref/...`` (%BW; needs the cycle's body weight for
        GRFs in N)."""
        import rerun as rr  # noqa: PLC0415

        self._check_open()
        pct = np.arange(100)
        cyc = cycle.resample(pct.astype(float))
        idx = [rr.TimeColumn(GAIT_CYCLE_PCT, sequence=pct)]
        for var, mean in cyc.mean.items():
            sd = cyc.sd.get(var, np.zeros_like(mean))
            if var.split("_")[0] in ("hip", "knee", "ankle", "mtp", "pelvis") and not var.endswith("_pctbw"):
                base, conv = _entity("curves", "joint_angles", f"{var}_ref"), np.degrees
            elif var.startswith("grf_") and not var.endswith("_pctbw") and cycle.body_weight_n:
                axis, side = var[len("grf_"):].rsplit("_", 1)
                base, conv = _entity("curves", "grf", side, f"{axis}_ref"), (lambda v: 100.0 * v / cycle.body_weight_n)
            elif var.startswith("grf_") and var.endswith("_pctbw"):
                axis, side = var[len("grf_"):-len("_pctbw")].rsplit("_", 1)
                base, conv = _entity("curves", "grf", side, f"{axis}_ref"), np.asarray
            else:
                continue
            for leaf, values in (("mean", mean), ("lo", mean - sd), ("hi", mean + sd)):
                self._scalars(f"{base}/{leaf}", idx, conv(values), f"{var} data {leaf if leaf != 'mean' else 'mean'}")

    def _log_costs(self, it: int, total: float, parts: dict[str, float]) -> None:
        import rerun as rr  # noqa: PLC0415

        idx = [rr.TimeColumn(ITERATION, sequence=[it])]
        self._scalars("costs/total", idx, [total])
        for name, v in parts.items():
            self._scalars(_entity("costs", name), idx, [float(v)])

    def _indexes(self, span: _Span, with_time: bool) -> list:
        import rerun as rr  # noqa: PLC0415

        idx = [rr.TimeColumn(GAIT_CYCLE_PCT, sequence=np.round(span.pct).astype(np.int64))]
        if with_time:
            idx.append(rr.TimeColumn(TIME, duration=span.time))
        return idx

    def _log_world(self, span: _Span, it: int, *, with_time: bool, step: str = ITERATION) -> _Frames:
        """Body poses, GRF arrows, CoM and muscles over the span, plus the 0 % pose at ``it``
        on the ``step`` timeline (IPOPT iterations, or bilevel generations)."""
        import rerun as rr  # noqa: PLC0415

        model = self.model
        assert model is not None and self._data is not None and self._feet is not None
        frames = _kinematics(model, self._data, span, self._feet, self._tendons)
        full = self._indexes(span, with_time)
        one = [rr.TimeColumn(step, sequence=[it])]
        names = self._body_names(model)

        def send(entity: str, columns_for) -> None:
            self._stream.send_columns(entity, indexes=full, columns=columns_for(slice(None)))
            self._stream.send_columns(entity, indexes=one, columns=columns_for(slice(0, 1)))

        for b in range(1, model.mj.nbody):
            send(_entity("world", "bodies", names[b]),
                 lambda s, b=b: rr.Transform3D.columns(translation=frames.xpos[s, b], quaternion=frames.xquat[s, b]))
        bw = model.weight
        for side, cop in frames.cop.items():
            cols = [span.col(f"grf_{side}:{i}") for i in range(3)]
            if any(c is None for c in cols):
                continue
            vectors = -np.stack(cols, axis=1) / bw * self.grf_scale  # the reaction on the foot
            origin = cop.copy()  # centre of pressure; mid-foot on the floor while unloaded
            unloaded = ~np.isfinite(origin).all(axis=1)
            origin[unloaded] = frames.foot[side][unloaded]
            origin[:, 2] = self._feet.floor_z  # contact points sit mid-penetration, below the floor
            colour = np.tile(np.array(_SIDE_COLOURS.get(side, (120, 120, 120, 255)), np.uint8), (len(origin), 1))
            send(_entity("world", "grf", side),
                 lambda s, o=origin, v=vectors, c=colour: rr.Arrows3D.columns(origins=o[s], vectors=v[s], colors=c[s]))
        com_colour = np.tile(np.array(_COM_COLOUR, np.uint8), (len(frames.com), 1))
        send("world/com", lambda s: rr.Points3D.columns(positions=frames.com[s], colors=com_colour[s],
                                                        radii=np.full(len(com_colour[s]), 0.03)))
        for a, per_sample in frames.paths.items():
            act_col = span.col(f"a:{model.actuator_names[a]}")
            act = np.zeros(len(per_sample)) if act_col is None else np.clip(act_col, 0.0, 1.0)
            self._send_strips(_entity("world", "muscles", model.actuator_names[a]), per_sample, act, full, one)
        return frames

    def _send_strips(self, entity: str, per_sample: list[list[np.ndarray]], act: np.ndarray, full: list,
                     one: list) -> None:
        import rerun as rr  # noqa: PLC0415

        colours = np.clip(np.round(_MUSCLE_OFF + act[:, None] * (_MUSCLE_ON - _MUSCLE_OFF)), 0, 255).astype(np.uint8)
        if per_sample and all(len(p) == 1 for p in per_sample):
            # one piece per sample (no pulleys): pad to equal length by repeating the end
            # point, so Rerun converts one (K, P, 3) array instead of K separate strips
            P = max(len(p[0]) for p in per_sample)
            pts = np.array([np.concatenate([p[0], np.repeat(p[0][-1:], P - len(p[0]), axis=0)])
                            for p in per_sample])
            radii = np.full(len(pts), 0.006)
            for idx, s in ((full, slice(None)), (one, slice(0, 1))):
                self._stream.send_columns(entity, indexes=idx, columns=rr.LineStrips3D.columns(
                    strips=pts[s], colors=colours[s], radii=radii[s]))
            return
        for idx, rows in ((full, range(len(per_sample))), (one, range(min(1, len(per_sample))))):
            strips, cols, lengths = [], [], []
            for k in rows:
                strips += per_sample[k]
                cols += [colours[k]] * len(per_sample[k])
                lengths.append(len(per_sample[k]))
            if not strips:
                continue
            columns = rr.LineStrips3D.columns(strips=strips, colors=np.array(cols, np.uint8),
                                              radii=np.full(len(strips), 0.006)).partition(lengths)
            self._stream.send_columns(entity, indexes=idx, columns=columns)

    def _log_curves(self, span: _Span, frames: _Frames) -> None:
        """Joint angles (deg), slide joints (m), GRF (%BW), activations, device controls/forces."""
        model = self.model
        assert model is not None
        idx = self._indexes(span, with_time=True)
        mj = model.mj
        for j, joint in enumerate(model.joint_names):
            q = span.col(f"q:{joint}")
            if q is None:
                continue
            jt = int(mj.jnt_type[j])
            if jt == int(mujoco.mjtJoint.mjJNT_HINGE):
                self._scalars(_entity("curves", "joint_angles", joint), idx, np.degrees(q), f"{joint} (deg)")
            elif jt == int(mujoco.mjtJoint.mjJNT_SLIDE):
                self._scalars(_entity("curves", "joint_positions", joint), idx, q, f"{joint} (m)")
        bw = model.weight
        for side in sorted(frames.cop):
            for i, axis in enumerate(_GRF_AXES):
                f = span.col(f"grf_{side}:{i}")
                if f is not None:
                    self._scalars(_entity("curves", "grf", side, axis), idx, -100.0 * f / bw,
                                  f"{axis} {side} (%BW)")
        for name in model.muscle_names:
            a = span.col(f"a:{name}")
            if a is not None:
                self._scalars(_entity("curves", "activations", name), idx, a, name)
        for i in (int(i) for i in model.device_ids):
            name = model.actuator_names[i]
            self._scalars(_entity("curves", "devices", name, "control"), idx, span.ctrl[:, i], f"{name} control")
            leaf, unit, value = _transmitted(mj, i, frames.actuator_force[:, i])
            self._scalars(_entity("curves", "devices", name, leaf), idx, value, f"{name} {leaf} ({unit})")


def _transmitted(mj: mujoco.MjModel, i: int, force: np.ndarray) -> tuple[str, str, np.ndarray]:
    """What actuator ``i`` applies at its transmission: gear x actuator force, a torque
    (N m) on a hinge joint, else a force (N); other transmissions keep the actuator force."""
    trn = int(mj.actuator_trntype[i])
    joint_trn = trn in (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT))
    if joint_trn or trn == int(mujoco.mjtTrn.mjTRN_TENDON):
        value = float(mj.actuator_gear[i, 0]) * force
        hinge = joint_trn and int(mj.jnt_type[mj.actuator_trnid[i, 0]]) == int(mujoco.mjtJoint.mjJNT_HINGE)
        return ("torque", "N m", value) if hinge else ("force", "N", value)
    return "force", "actuator units", force


def _summary_markdown(summary: dict) -> str:
    lines = ["| key | value |", "|---|---|"]
    for k, v in summary.items():
        if isinstance(v, dict):
            v = ", ".join(f"{a}={b:.5g}" if isinstance(b, float) else f"{a}={b}" for a, b in v.items())
        elif isinstance(v, float):
            v = f"{v:.6g}"
        lines.append(f"| {k} | {str(v).replace('|', '/')} |")
    return "\n".join(lines)


# ---------------------------------------------------------------- reading recordings
@dataclass
class RecordingSummary:
    """What an .rrd file holds: per entity, static rows and rows on each timeline."""

    path: Path
    application_id: str
    recording_id: str
    static: dict[str, int] = field(default_factory=dict)
    temporal: dict[str, dict[str, int]] = field(default_factory=dict)
    blueprints: int = 0

    @property
    def entities(self) -> list[str]:
        return sorted(set(self.static) | set(self.temporal))

    @property
    def timelines(self) -> list[str]:
        return sorted({t for counts in self.temporal.values() for t in counts})

    def samples(self, entity: str, timeline: str) -> int:
        """Rows of ``entity`` on ``timeline`` (0 if none)."""
        return self.temporal.get(_canonical(entity), {}).get(timeline, 0)

    def format(self) -> str:
        tls = self.timelines
        width = max([len("entity")] + [len(e) for e in self.entities])
        head = f"{'entity':<{width}}  {'static':>6}" + "".join(f"  {t:>{max(len(t), 6)}}" for t in tls)
        lines = [f"{self.path}: application '{self.application_id}', recording {self.recording_id}",
                 f"{len(self.entities)} entities; timelines: {', '.join(tls) or '(none)'}"
                 + (f"; {self.blueprints} blueprint(s)" if self.blueprints else ""),
                 head]
        for e in self.entities:
            counts = self.temporal.get(e, {})
            row = f"{e:<{width}}  {self.static.get(e, 0) or '-':>6}"
            row += "".join(f"  {counts.get(t, 0) or '-':>{max(len(t), 6)}}" for t in tls)
            lines.append(row)
        return "\n".join(lines)


def _canonical(entity: str) -> str:
    return entity if entity.startswith("/") else "/" + entity


def open_recording(path: str | Path):
    """Rerun's reader on ``path`` and its first recording store; ConfigError if unusable."""
    from rerun.chunk import RrdReader  # noqa: PLC0415

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"no Rerun recording at {path}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a file still being written has no footer yet
            reader = RrdReader(path)
            recordings = reader.recordings()
    except (RuntimeError, ValueError, OSError) as exc:
        raise ConfigError(f"cannot read Rerun recording {path}: {exc}") from exc
    if not recordings:
        raise ConfigError(f"{path} holds no Rerun recording")
    return reader, recordings[0]


def read_summary(path: str | Path) -> RecordingSummary:
    """Read an .rrd file back with Rerun's chunk reader and count rows per entity and
    timeline (Rerun-internal entities such as ``/__properties`` are left out)."""
    path = Path(path)
    reader, store = open_recording(path)
    out = RecordingSummary(path=path, application_id=store.application_id, recording_id=store.recording_id)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out.blueprints = len(reader.blueprints())
            for chunk in reader.stream(store=store):
                entity = chunk.entity_path
                if entity.startswith("/__"):
                    continue
                if chunk.is_static:
                    out.static[entity] = out.static.get(entity, 0) + chunk.num_rows
                    continue
                counts = out.temporal.setdefault(entity, {})
                for tl in chunk.timeline_names:
                    counts[tl] = counts.get(tl, 0) + chunk.num_rows
    except (RuntimeError, ValueError, OSError) as exc:
        raise ConfigError(f"cannot read Rerun recording {path}: {exc}") from exc
    return out


def viewer_command(path: str | Path) -> list[str]:
    """The command opening the Rerun viewer on ``path`` (the rerun-sdk's bundled viewer)."""
    if importlib.util.find_spec("rerun_cli") is not None:
        return [sys.executable, "-m", "rerun_cli", str(path)]
    exe = shutil.which("rerun")
    if exe is None:
        raise ConfigError("no Rerun viewer found (install rerun-sdk, which bundles the 'rerun' executable)")
    return [exe, str(path)]


