"""Socket loads of a transtibial prosthesis (seed ch. 5, Eq. 5.6): the pistoning force
along the shank and the sagittal (flexion) moment the residual limb transmits to the
socket, read from the socket's force and torque sensors (mjgait.variants.SOCKET_SENSORS)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..variants import SOCKET_SENSORS
from .base import CostGrad, CostTerm, Residuals

SOCKET_COMPONENTS = {"pistoning": (SOCKET_SENSORS[0], 2), "flexion": (SOCKET_SENSORS[1], 1)}
"""Load -> (sensor, component in the socket frame): the force along the shank axis (z)
and the moment about the sagittal axis (y; the model's hinges turn about -y)."""


def socket_column(load: str, side: str = "r") -> str:
    """The signal column of a socket load ('pistoning' or 'flexion')."""
    if load not in SOCKET_COMPONENTS:
        raise ConfigError(f"unknown socket load '{load}'; known: {', '.join(SOCKET_COMPONENTS)}")
    sensor, axis = SOCKET_COMPONENTS[load]
    return f"{sensor}_{side}:{axis}"


@dataclass
class SocketLoad(CostTerm):
    """scale * (1/T) integral L^2 dt, L the socket's pistoning force (N) or flexion
    moment (N m) on ``side``.  Squared, so the sensors' sign convention does not matter."""

    load: str = "pistoning"
    side: str = "r"
    scale: float = 1e-5
    name: str = ""

    def __post_init__(self):
        socket_column(self.load, self.side)  # validates the load's name
        if not self.name:
            self.name = f"socket_{self.load}"

    def check(self, model):
        sensor = SOCKET_COMPONENTS[self.load][0] + f"_{self.side}"
        if sensor not in model.sensor_slices:
            raise ConfigError(f"cost term '{self.name}' needs a prosthetic socket: model '{model.name}' has no "
                              f"sensor '{sensor}' (use the amputee variant)")

    def columns(self, model, layout):
        return {"col": layout.index(socket_column(self.load, self.side))}

    def value_grad(self, traj):
        col = self.cols(traj)["col"]
        x = traj.samples[:, col]
        g = np.zeros_like(traj.samples)
        g[:, col] = 2.0 * self.scale / traj.K * x
        return self.scale * float(np.mean(x ** 2)), CostGrad(samples=g)

    def residuals(self, traj):
        K = traj.K
        col = self.cols(traj)["col"]
        return Residuals(np.arange(K)[:, None], np.full((K, 1), col), np.ones((K, 1)),
                         np.full(K, 2.0 * self.scale / K))


@dataclass
class SocketOverload(CostTerm):
    """scale * (1/T) integral max(0, F/W - threshold)^2 dt: the socket's compression F
    (N, along the shank) above ``threshold`` body weights W, in body weights squared — a
    charge on the loads a prosthesis user avoids (not the seed's; issue 32).  Zero at
    every load below the threshold, smooth (C1) at it.  ``threshold`` and ``scale`` are
    assumptions to state with every use (docs/model.md), not fitted values."""

    threshold: float = 1.0  # body weights
    scale: float = 1.0
    side: str = "r"
    name: str = "socket_overload"

    def __post_init__(self):
        if not (np.isfinite(self.threshold) and self.threshold >= 0):
            raise ConfigError(f"socket overload threshold must be a finite number of body weights >= 0, "
                              f"got {self.threshold}")
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ConfigError(f"socket overload scale must be a finite number > 0, got {self.scale}")

    def check(self, model):
        SocketLoad("pistoning", self.side, name=self.name).check(model)

    def columns(self, model, layout):
        return {"col": layout.index(socket_column("pistoning", self.side)), "weight": model.weight}

    def _excess(self, traj):
        c = self.cols(traj)
        return np.maximum(0.0, -traj.samples[:, c["col"]] / c["weight"] - self.threshold), c

    def value_grad(self, traj):
        x, c = self._excess(traj)
        g = np.zeros_like(traj.samples)
        g[:, c["col"]] = -2.0 * self.scale / traj.K * x / c["weight"]  # compression is -sensor
        return self.scale * float(np.mean(x ** 2)), CostGrad(samples=g)

    def residuals(self, traj):
        x, c = self._excess(traj)
        K = traj.K
        active = (x > 0).astype(float)
        return Residuals(np.arange(K)[:, None], np.full((K, 1), c["col"]), np.full((K, 1), -1.0 / c["weight"]),
                         2.0 * self.scale / K * active)
