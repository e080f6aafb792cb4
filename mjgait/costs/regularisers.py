"""Regularisers and physics guards added to problems: control changes, swing-foot contact,
device effort."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import CostGrad, CostTerm, Residuals


def smooth_step(x: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """0 -> 1 logistic step centred at 0 with ``width`` and its derivative."""
    z = np.clip(x / width, -60.0, 60.0)
    s = 1.0 / (1.0 + np.exp(-z))
    return s, s * (1.0 - s) / width


@dataclass
class SwingContact(CostTerm):
    """Penalty on ground force under a foot segment that moves fast: scale * mean_k of
    sum_segments Fz * step(|v_x| - speed) / body weight.

    A stance foot is still, so this is zero in normal walking; it removes a loophole of
    predictive solves, a swing foot stubbing or skimming the floor (a free brake for the
    leg).  Segments: the toes (force 'grf_toes_<s>', speed of the toe marker) and the
    rest of the foot (force 'grf_<s>' minus the toes', speed of the heel marker).
    """

    scale: float = 1.0
    speed: float = 1.5  # m/s: the swing foot moves 3-5 m/s, the stance foot ~0
    width: float = 0.2
    name: str = "swing_contact"

    def columns(self, model, layout):
        out = {}
        for side in ("r", "l"):
            foot, toes = layout.index(f"grf_{side}:2"), layout.index(f"grf_toes_{side}:2")
            out[side] = (((toes,), (1.0,), layout.index(f"toe_vel_{side}:0")),
                         ((foot, toes), (1.0, -1.0), layout.index(f"heel_vel_{side}:0")))
        return out

    def value_grad(self, traj):
        bw = traj.model.weight
        g = np.zeros_like(traj.samples)
        total = 0.0
        segments = self.cols(traj)
        for side in ("r", "l"):
            for force_cols, force_sign, vc in segments[side]:
                v = traj.samples[:, vc]
                # force on the foot = -sensor (sensors report the force on the floor)
                fz = -sum(sgn * traj.samples[:, c] for c, sgn in zip(force_cols, force_sign))
                speed = np.sqrt(v**2 + 1e-6)
                st, dst = smooth_step(speed - self.speed, self.width)
                c = self.scale / (traj.K * bw)
                total += c * float(np.sum(fz * st))
                for col, sgn in zip(force_cols, force_sign):
                    g[:, col] += -sgn * c * st
                g[:, vc] += c * fz * dst * v / speed
        return total, CostGrad(samples=g)


@dataclass
class ControlChange(CostTerm):
    """scale * mean over intervals of sum_i (u_{k+1,i} - u_{k,i})^2 — a small regulariser
    against chattering controls (periodic: the last interval continues into the
    mirrored first)."""

    scale: float = 1e-3
    name: str = "control_change"
    mirror_ctrl: np.ndarray | None = None

    def value_grad(self, traj):
        U = traj.U
        nxt = np.empty_like(U)
        nxt[:-1] = U[1:]
        nxt[-1] = U[0, self.mirror_ctrl] if self.mirror_ctrl is not None else U[-1]
        d = nxt - U
        val = self.scale * float(np.mean(np.sum(d**2, axis=1)))
        c = 2.0 * self.scale / U.shape[0] * d
        gU = -c
        gU[1:] += c[:-1]
        if self.mirror_ctrl is not None:
            gU[0, self.mirror_ctrl] += c[-1]
        return val, CostGrad(U=gU)

    def residuals(self, traj):
        N, nu = traj.U.shape
        k = np.arange(N)
        nxt_k = (k + 1) % N if self.mirror_ctrl is not None else np.minimum(k + 1, N - 1)
        j = np.arange(nu)
        nxt_j = np.tile(j, (N, 1))
        if self.mirror_ctrl is not None:
            nxt_j[-1] = self.mirror_ctrl
        cur = (k[:, None] * nu + j[None, :]).ravel()
        nxt = (nxt_k[:, None] * nu + nxt_j).ravel()
        R = N * nu
        empty = np.zeros((R, 0), dtype=int)
        return Residuals(empty, empty, np.zeros((R, 0)), np.full(R, 2.0 * self.scale / N),
                         u_index=np.stack([nxt, cur], axis=1), u_coef=np.tile([1.0, -1.0], (R, 1)))


@dataclass
class DeviceControl(CostTerm):
    """scale * int u_device^2 dt (controls held over each interval): a regulariser."""

    index: int
    scale: float = 1e-5
    name: str = "device_control"

    def value_grad(self, traj):
        u = traj.U[:, self.index]
        h = traj.T / traj.U.shape[0]
        val = self.scale * h * float(u @ u)
        gU = np.zeros_like(traj.U)
        gU[:, self.index] = 2.0 * self.scale * h * u
        return val, CostGrad(U=gU, T=val / traj.T)

    def residuals(self, traj):
        N, nu = traj.U.shape
        empty = np.zeros((N, 0), dtype=int)
        return Residuals(empty, empty, np.zeros((N, 0)), np.full(N, 2.0 * self.scale * traj.T / N),
                         u_index=(np.arange(N) * nu + self.index)[:, None], u_coef=np.ones((N, 1)))
