"""What a walking solution measures: the landmarks a clinician reads off a stride
(:func:`gait_measures`), where its energy goes (:func:`energy_budget`), its metabolic rate
and cost of transport (:func:`metabolic_cost`) and a prosthesis's socket loads
(:func:`socket_loads`).  Inputs are solutions of :mod:`mjgait.walking` problems and the
stride view of :mod:`mjgait.stride`; nothing here solves."""

from __future__ import annotations

import numpy as np

from .model import Model
from .reference import GaitCycle
from .stride import STANCE_THRESHOLD_N, Stride, is_full_stride, stance_mask, support_phases


def stride_time(sol) -> float:
    return sol.T if is_full_stride(sol) else 2.0 * sol.T


def stride_cycle(sol, model: Model, *, threshold_n: float = STANCE_THRESHOLD_N, muscles: bool = True) -> GaitCycle:
    """The full stride of a walking solution as a GaitCycle from right heel strike
    (:class:`mjgait.stride.Stride`)."""
    return Stride.of(sol, model, threshold_n=threshold_n).cycle(model, muscles=muscles)


def gait_measures(cycle: GaitCycle, stride_time: float, *, threshold_n: float = STANCE_THRESHOLD_N,
                  both_sides: bool = False, speed: float | None = None) -> dict:
    """Numbers that tell whether a simulated stride looks like walking: the right leg's
    (unsuffixed keys, from its heel strike at 0 %) and, with ``both_sides``, the left leg's
    from its own heel strike (keys ending ``_l``), the step times from each side's
    opposite heel strike and, given ``speed``, the step lengths (speed x step time).
    ``single_support_pct_<s>``: % of the stride on that foot alone."""
    out: dict[str, float] = {"stride_time_s": stride_time, "stride_frequency_hz": 1.0 / stride_time}
    onset = {}
    fzs = {side: np.asarray(cycle.mean[f"grf_vertical_{side}"]) for side in ("r", "l")}
    phases = support_phases(fzs["r"], fzs["l"], threshold_n)
    for side in ("r", "l"):
        fz, stance = fzs[side], phases[f"stance_{side}"]
        out[f"stance_pct_{side}"] = 100.0 * float(stance.mean())
        out[f"single_support_pct_{side}"] = 100.0 * float(phases[f"single_{side}"].mean())
        swing = ~stance
        out[f"swing_grf_max_n_{side}"] = float(fz[swing].max()) if swing.any() else float("nan")
        starts = np.flatnonzero(stance & ~np.roll(stance, 1))
        onset[side] = int(starts[0]) if starts.size else 0
    out.update(_leg_measures(cycle, "r", 0, threshold_n))
    if both_sides:
        out.update({f"{k}_l": v for k, v in _leg_measures(cycle, "l", onset["l"], threshold_n).items()})
        n = len(cycle.pct)
        step_l = ((onset["l"] - onset["r"]) % n) / n * stride_time  # right heel strike -> left heel strike
        out["step_time_s_l"], out["step_time_s_r"] = step_l, stride_time - step_l
        if speed is not None:
            out["step_length_m_l"], out["step_length_m_r"] = speed * step_l, speed * (stride_time - step_l)
    return out


def _leg_measures(cycle: GaitCycle, side: str, start: int, threshold_n: float) -> dict:
    """One leg's landmarks over its stride, the cycle rolled to start at sample ``start``
    (that leg's heel strike)."""
    out: dict = {}

    def series(name):
        return np.roll(np.asarray(cycle.mean[f"{name}_{side}"], dtype=float), -start)

    bw = cycle.body_weight_n or 1.0
    fz = series("grf_vertical")
    out["peak_vertical_grf_bw"] = float(fz.max() / bw)
    fx = series("grf_foreaft")
    out["peak_braking_grf_bw"] = float(-fx.min() / bw)
    out["peak_propulsive_grf_bw"] = float(fx.max() / bw)
    knee = np.degrees(series("knee_angle"))
    st = stance_mask(fz, threshold_n)
    out["stance_knee_flexion_deg"] = float(-knee[st].min()) if st.any() else float("nan")
    out["swing_knee_flexion_deg"] = float(-knee[~st].min()) if (~st).any() else float("nan")
    ankle = np.degrees(series("ankle_angle"))
    out["peak_plantarflexion_deg"] = float(-ankle.min())
    out["ankle_range_deg"] = float(ankle.max() - ankle.min())
    out["knee_range_deg"] = float(knee.max() - knee.min())
    hip = np.degrees(series("hip_flexion"))
    out["hip_range_deg"] = float(hip.max() - hip.min())
    out["peak_hip_extension_deg"] = float(-hip.min())
    # landmarks of the leg's stride from its heel strike (0 %), as a clinician reads them
    pct = np.asarray(cycle.pct)
    out["heel_strike_knee_flexion_deg"] = float(-knee[0])
    out["heel_strike_ankle_deg"] = float(ankle[0])  # + dorsiflexion
    out["loading_knee_flexion_deg"] = float(-knee[pct <= LOADING_RESPONSE_PCT].min())
    first, second = fz[pct < 30.0], fz[(pct >= 30.0) & (pct < 62.0)]
    if first.size and second.size:
        i1 = int(np.argmax(first))
        i2 = int(np.flatnonzero(pct >= 30.0)[0] + np.argmax(second))
        valley = float(fz[i1:i2 + 1].min())
        out["vertical_grf_peaks_bw"] = [float(first.max() / bw), float(second.max() / bw)]
        out["vertical_grf_valley_bw"] = valley / bw
        out["double_hump_grf"] = bool(valley < DOUBLE_HUMP_DIP * min(first.max(), second.max()))
    return out


LOADING_RESPONSE_PCT = 25.0
"""The stance knee's loading-response peak is sought within 0..25 % of the stride."""
DOUBLE_HUMP_DIP = 0.95
"""A vertical GRF is double-humped when its mid-stance valley lies below this share of
the lower of its two peaks (0-30 % and 30-62 % of the stride)."""


def metabolic_cost(sol, model: Model, budget: dict | None = None, metabolics: str | None = None) -> dict:
    """Metabolic rate (W) and cost of transport (J/m/kg, :func:`mjgait.metrics.cost_of_transport`)
    of a walking solution by the metabolic model ``metabolics`` (None: the default,
    ``mjgait.metabolics.DEFAULT_METABOLICS``; exact, non-smooth versions): net of muscles, and
    gross with a basal rate of 1.2 W/kg; the gross cost by every other model beside it
    (``..._by_model``), so that a reader sees how much the model's choice matters.  ``budget``:
    this solution's :func:`energy_budget` by the same model, if already computed.  Needs the
    muscle length/velocity/force sensors of gait2d."""
    from .metabolics import basal_rate  # noqa: PLC0415
    from .metrics import cost_of_transport  # noqa: PLC0415

    tx = model.qpos_index("pelvis_tx")
    distance = float(sol.X[-1, tx] - sol.X[0, tx])
    budget = energy_budget(sol, model, metabolics) if budget is None else budget
    duration = sol.samples.shape[0] * sol.dt  # the rectangle rule of every cost term
    mass, basal = model.total_mass, basal_rate(model.total_mass) * sol.T
    energy = budget["metabolic_w"] * duration
    return {"metabolics": budget["metabolics"],
            "cost_of_transport_net_j_per_m_kg": cost_of_transport(energy, mass, distance),
            "cost_of_transport_gross_j_per_m_kg": cost_of_transport(energy + basal, mass, distance),
            "metabolic_rate_w": energy / sol.T,
            "metabolic_rate_w_by_model": {name: w * duration / sol.T for name, w in budget["metabolic_w_by_model"].items()},
            "cost_of_transport_gross_j_per_m_kg_by_model": {
                name: cost_of_transport(w * duration + basal, mass, distance)
                for name, w in budget["metabolic_w_by_model"].items()}}


def energy_budget(sol, model: Model, metabolics: str | None = None) -> dict:
    """Where a walking solution's energy goes, as rates averaged over the solved cycle (W):
    the metabolic rate by the model ``metabolics`` (None: ``DEFAULT_METABOLICS``; exact) and
    its parts (activation and maintenance heat, shortening heat, contractile work), the rate
    by every model of ``mjgait.metabolics.METABOLIC_MODELS`` (``metabolic_w_by_model``), the
    contractile elements' positive and negative mechanical power, and what the numerical
    dampers dissipate: the compliant fibre's damper (F0 beta v~ times the fibre velocity,
    v~ = v / (vmax L0); ``mjgait.muscles``), the joints' viscous damping (sum of b_j
    qdot_j^2, ``dof_damping``) and the passive joint limits' dampers, which act only beyond
    a limit (``joint_limit_damper_w``; ``mjgait.limits``).  Needs the muscle sensors of gait2d, as :func:`metabolic_cost`."""
    from .metabolics import (  # noqa: PLC0415
        DEFAULT_METABOLICS,
        METABOLIC_MODELS,
        fast_twitch_fractions,
        fibre_quantities,
        metabolic_options,
        model_muscle_rates,
        sample_inputs,
    )
    from .muscles import compliant_parameters  # noqa: PLC0415

    metabolics = DEFAULT_METABOLICS if metabolics is None else metabolics
    metabolic_options(metabolics)  # an unknown name fails here
    cols = {c: i for i, c in enumerate(sol.columns)}
    x, _ = sample_inputs(model, cols.__getitem__, sol.samples, sol.U, sol.substeps)
    params = model.muscle_params
    q = fibre_quantities(model, x, sol.dt)
    ft = fast_twitch_fractions(params.names)
    by_model = {name: model_muscle_rates(model, x, sol.dt, fast_twitch_fraction=ft, options=options, quantities=q)
                for name, options in METABOLIC_MODELS.items()}
    rates = by_model[metabolics]
    ce_power = -q["active_force"] * q["velocity"]  # W per muscle and sample: > 0 shortening under load
    damper = np.zeros_like(ce_power)
    comp = params.compliant if params.compliant is not None else np.zeros(len(params.names), bool)
    if comp.any():
        p = compliant_parameters(model.mj, model.muscle_ids[comp])
        v = q["velocity"][..., comp]
        damper[..., comp] = p["F0"] * p["damping"] * v / (p["vmax"] * p["L0"]) * v
    qdot = np.stack([sol.samples[:, cols[f"v:{name}"]] for name in model.joint_names], axis=1)
    b = np.array([model.mj.dof_damping[model.mj.jnt_dofadr[model.mj.joint(n).id]] for n in model.joint_names])
    joints = qdot ** 2 @ b
    limits = _limit_damper_power(sol, model, cols)

    def mean(a):
        return float(np.mean(np.sum(a, axis=-1))) if np.ndim(a) > 1 else float(np.mean(a))

    return {"metabolics": metabolics, "metabolic_w": mean(rates.total),
            "metabolic_w_by_model": {name: mean(r.total) for name, r in by_model.items()},
            "activation_maintenance_heat_w": mean(rates.activation_maintenance),
            "shortening_heat_w": mean(rates.shortening), "contractile_work_w": mean(rates.work),
            "fibre_positive_power_w": mean(np.maximum(ce_power, 0.0)),
            "fibre_negative_power_w": mean(np.minimum(ce_power, 0.0)),
            "fibre_damper_w": mean(damper), "joint_damping_w": mean(joints),
            "joint_limit_damper_w": mean(limits)}


def _limit_damper_power(sol, model: Model, cols: dict) -> np.ndarray:
    """Power (W, >= 0) that the passive joint limits' dampers (``mjgait.limits``: damping that
    acts beyond a limit) dissipate, per sample (summed over limits): the limit's moment less
    its springs' (the same moment at zero damping), times the joint's speed, negated."""
    from ._native import limit_moment  # noqa: PLC0415
    from .limits import limit_mask  # noqa: PLC0415

    mj = model.mj
    out = np.zeros(sol.samples.shape[0])
    for i in np.flatnonzero(limit_mask(mj)):
        joint = mj.joint(int(mj.actuator_trnid[i, 0])).name
        if f"q:{joint}" not in cols:
            continue
        lo, hi, k_lo, k_hi, c, width = (float(x) for x in mj.actuator_gainprm[i, 1:7])
        q, v = sol.samples[:, cols[f"q:{joint}"]], sol.samples[:, cols[f"v:{joint}"]]
        damped = np.array([limit_moment(a, w, lo, hi, k_lo, k_hi, c, width) for a, w in zip(q, v)])
        springs = np.array([limit_moment(a, w, lo, hi, k_lo, k_hi, 0.0, width) for a, w in zip(q, v)])
        out -= (damped - springs) * v
    return out


def socket_loads(stride: Stride, side: str = "r", body_weight_n: float | None = None) -> dict:
    """Peak and RMS socket loads of a prosthesis over the stride (mjgait.costs.socket):
    pistoning force along the shank (N, compression positive) and sagittal moment (N m)."""
    from .costs.socket import socket_column  # noqa: PLC0415

    f = -np.asarray(stride.col(socket_column("pistoning", side)))
    m = np.asarray(stride.col(socket_column("flexion", side)))
    out = {f"socket_peak_pistoning_n_{side}": float(f.max()), f"socket_rms_pistoning_n_{side}": float(np.sqrt(np.mean(f ** 2))),
           f"socket_peak_moment_nm_{side}": float(np.abs(m).max()), f"socket_rms_moment_nm_{side}": float(np.sqrt(np.mean(m ** 2)))}
    if body_weight_n:
        out[f"socket_peak_pistoning_bw_{side}"] = float(f.max() / body_weight_n)
    return out
