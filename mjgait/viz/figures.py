"""Matplotlib figures a biomechanist expects: gait curves over the stride against data.

All functions write a PNG and return its path; they use the non-interactive Agg backend
so they work headless.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..reference import GaitCycle  # noqa: E402

ANGLES = (("hip_flexion", "hip flexion (deg)", 1.0), ("knee_angle", "knee flexion (deg)", -1.0),
          ("ankle_angle", "ankle dorsiflexion (deg)", 1.0))
GRFS = (("grf_vertical", "vertical GRF (%BW)"), ("grf_foreaft", "fore-aft GRF (%BW)"))
COLOURS = ("tab:red", "tab:green", "tab:blue", "tab:orange", "tab:purple", "tab:brown")


def _band(ax, pct, mean, sd, label="data mean ± SD"):
    ax.fill_between(pct, mean - sd, mean + sd, color="0.8", lw=0, label=label)
    ax.plot(pct, mean, color="k", lw=1.2)


def gait_figure(cycles: Mapping[str, GaitCycle], path: str | Path, *, reference: GaitCycle | None = None,
                side: str = "r", title: str = "") -> Path:
    """Joint angles (knee shown as flexion) and GRFs of one side over the stride.

    ``cycles`` maps a label to a simulated stride (right heel strike at 0 %);
    ``reference`` adds the measured mean ± SD band.
    """
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    panels = [(f"{v}_{side}", lab, sign, "deg") for v, lab, sign in ANGLES]
    panels += [(f"{v}_{side}", lab, 1.0, "bw") for v, lab in GRFS]
    for ax, (var, label, sign, unit) in zip(axes.flat, panels):
        for (name, cyc), colour in zip(cycles.items(), COLOURS):
            if var not in cyc.mean:
                continue
            y = np.asarray(cyc.mean[var])
            if unit == "deg":
                y = np.degrees(y) * sign
            else:
                y = 100.0 * y / (cyc.body_weight_n or 1.0)
            ax.plot(np.append(cyc.pct, 100.0), np.append(y, y[0]), color=colour, lw=1.6, label=name)
        if reference is not None and var in reference.mean:
            m = np.asarray(reference.mean[var])
            sd = np.asarray(reference.sd.get(var, np.zeros_like(m)))
            if unit == "deg":
                m, sd = np.degrees(m) * sign, np.degrees(sd)
            else:
                bw = reference.body_weight_n or 1.0
                m, sd = 100.0 * m / bw, 100.0 * sd / bw
            _band(ax, np.asarray(reference.pct), m, sd)
        ax.set_title(label, fontsize=10)
        ax.set_xlim(0, 100)
        ax.set_xlabel("gait cycle (%)")
        ax.grid(alpha=0.3)
    ax = axes.flat[5]
    for (name, cyc), colour in zip(cycles.items(), COLOURS):
        for var, style in ((f"mtp_angle_{side}", "-"), ("pelvis_tilt", "--")):
            if var in cyc.mean:
                ax.plot(cyc.pct, np.degrees(cyc.mean[var]), style, color=colour,
                        label=f"{name}: {var}" if len(cycles) > 1 else var)
    ax.set_title("MTP and pelvis tilt (deg)", fontsize=10)
    ax.set_xlim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    axes.flat[0].legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


def activation_figure(cycles: Mapping[str, GaitCycle], path: str | Path, *, muscles: Sequence[str],
                      side: str = "r", emg_on: Mapping[str, Sequence[tuple[float, float]]] | None = None) -> Path:
    """Muscle activations of one side over the stride; optional EMG on/off bars per muscle
    (``emg_on[muscle] = [(start_pct, end_pct), ...]``)."""
    n = len(muscles)
    cols = 3
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(12, 2.2 * rows), squeeze=False)
    for ax, mus in zip(axes.flat, muscles):
        for (name, cyc), colour in zip(cycles.items(), COLOURS):
            key = f"act_{mus}_{side}"
            if key in cyc.mean:
                ax.plot(cyc.pct, cyc.mean[key], color=colour, label=name)
        for start, end in (emg_on or {}).get(mus, ()):
            ax.plot([start, end], [1.02, 1.02], color="k", lw=4, solid_capstyle="butt")
        ax.set_ylim(0, 1.08)
        ax.set_xlim(0, 100)
        ax.set_title(mus.upper(), fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes.flat[n:]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def convergence_figure(history: Mapping[str, Sequence[float]], path: str | Path, *, title: str = "") -> Path:
    """IPOPT objective and infeasibilities per iteration."""
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    it = np.asarray(history.get("iteration", range(len(history.get("objective", [])))))
    ax[0].plot(it, history.get("objective", []))
    ax[0].set_title("objective")
    ax[1].semilogy(it, history.get("inf_pr", []), label="primal infeasibility")
    ax[1].semilogy(it, history.get("inf_du", []), label="dual infeasibility")
    ax[1].legend(fontsize=8)
    for a in ax:
        a.set_xlabel("IPOPT iteration")
        a.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def bilevel_figure(history, path: str | Path, *, true_weights: Sequence[float] | None = None) -> Path:
    """Best gait error per generation (log scale) and, when the true weights are known
    (the synthetic problem), the weight error ||w - w*|| — like the seed's Figure 2.2;
    dotted lines mark CMA-ES restarts."""
    gen = [h.generation for h in history]
    best_e = [h.best_e for h in history]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.semilogy(gen, best_e, "--", color="tab:red", label="best e")
    ax.set_xlabel("generation")
    ax.set_ylabel("gait error e")
    ax.grid(alpha=0.3)
    runs = [getattr(h, "run", 0) for h in history]
    for i in range(1, len(runs)):
        if runs[i] != runs[i - 1]:  # a CMA-ES restart (IPOP) began with this generation
            ax.axvline(gen[i] - 0.5, color="0.5", lw=1, ls=":")
            ax.annotate(f"restart {runs[i]}", (gen[i], 1.0), xycoords=("data", "axes fraction"),
                        xytext=(3, -12), textcoords="offset points", fontsize=8, color="0.4")
    if true_weights is not None:
        ax2 = ax.twinx()
        err = [float(np.linalg.norm(np.asarray(h.best_w) - np.asarray(true_weights))) for h in history]
        ax2.semilogy(gen, err, color="tab:blue", label="||w - w*||")  # spans 100 .. 0.1
        ax2.set_ylabel("weight error ||w - w*||")
        ax2.legend(loc="upper right", fontsize=8)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


# Which recorded EMG envelopes stand for which model muscle (right side).
EMG_FOR_MUSCLE = {
    "ham": ("hamstrings_lateralis_r", "hamstrings_medialis_r"),
    "rf": ("rectus_femoris_r",),
    "vas": ("vastus_lateralis_r", "vastus_medialis_r"),
    "gas": ("gastrocnemius_lateralis_r", "gastrocnemius_medialis_r"),
    "sol": ("soleus_r",),
    "dor": ("tibialis_anterior_r",),
}


def emg_on_off(reference: GaitCycle, *, threshold: float = 0.3) -> dict[str, list[tuple[float, float]]]:
    """On/off intervals (percent of cycle) of each model muscle's EMG: on where the
    (averaged) envelope exceeds ``threshold`` of its range over the cycle."""
    out: dict[str, list[tuple[float, float]]] = {}
    pct = np.asarray(reference.pct)
    for muscle, names in EMG_FOR_MUSCLE.items():
        env = [np.asarray(reference.emg[n]) for n in names if n in reference.emg]
        if not env:
            continue
        e = np.mean(env, axis=0)
        on = e > e.min() + threshold * (e.max() - e.min())
        runs, start = [], None
        for i, flag in enumerate(on):
            if flag and start is None:
                start = pct[i]
            if not flag and start is not None:
                runs.append((float(start), float(pct[i])))
                start = None
        if start is not None:
            runs.append((float(start), 100.0))
        out[muscle] = runs
    return out
