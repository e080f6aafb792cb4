"""A partitioned quasi-Newton model of the Lagrangian's Hessian for multiple shooting.

The Lagrangian of a multiple-shooting NLP is a sum over intervals: interval k's defect,
its signal bounds and the cost's dependence on its samples are functions of its own
local variables z_k = (x_k, u_k, T) only (the node x_{k+1} enters linearly).  Its
Hessian is therefore, up to the cost's couplings between neighbouring intervals,
block-diagonal, and each block can be learnt by its own BFGS update from the change of
that interval's part of the Lagrangian gradient (Bock & Plitt 1984's high-rank updates):
every iteration adds N rank-two updates where a global limited-memory BFGS adds one, and
IPOPT factorises an explicit block-sparse Hessian instead of a low-rank correction
(whose back-solves cost more than the factorisation here).

T is shared by every block: each block holds its own (T, T) and (T, z_k) entries and the
assembled Hessian sums them.  Updates are Powell-damped, so each block stays positive
definite whatever the curvature of the pair.
"""

from __future__ import annotations

import numpy as np

DAMPING = 0.2
"""Powell's damping threshold: a pair with s'y < DAMPING * s'Bs is blended toward Bs."""


class BlockBFGS:
    """``n_blocks`` dense, symmetric positive definite ``size`` x ``size`` matrices updated
    by damped BFGS from per-block steps and gradient differences.

    ``blocks``: a starting model (e.g. a previous solve's, for a warm start); else each
    block starts as the identity and is rescaled on its first update (yy/sy, Nocedal &
    Wright's eq. 6.20).
    """

    def __init__(self, n_blocks: int, size: int, blocks: np.ndarray | None = None):
        self.shape = (int(n_blocks), int(size), int(size))
        if blocks is not None:
            blocks = np.array(blocks, dtype=float)
            if blocks.shape != self.shape or not np.all(np.isfinite(blocks)):
                raise ValueError(f"a block model of shape {self.shape} was expected, got {blocks.shape}")
            self.B = blocks
            self.fresh = np.zeros(self.shape[0], dtype=bool)
        else:
            self.B = np.tile(np.eye(self.shape[1]), (self.shape[0], 1, 1))
            self.fresh = np.ones(self.shape[0], dtype=bool)
        self.updates = 0
        self.skipped = 0

    def update(self, s: np.ndarray, y: np.ndarray) -> None:
        """One damped BFGS update of every block from its step ``s`` (n_blocks, size) and
        gradient change ``y``; a block whose step is negligible is left as it is."""
        s = np.asarray(s, dtype=float)
        y = np.asarray(y, dtype=float)
        ss = np.einsum("ki,ki->k", s, s)
        sy = np.einsum("ki,ki->k", s, y)
        yy = np.einsum("ki,ki->k", y, y)
        ok = (ss > 1e-20) & np.all(np.isfinite(y), axis=1)
        first = ok & self.fresh & (sy > 1e-12 * np.sqrt(ss * yy))
        if first.any():  # scale the identity by the pair's mean curvature s'y/s's before its first update
            self.B[first] *= (sy[first] / ss[first])[:, None, None]
            self.fresh[first] = False
        Bs = np.einsum("kij,kj->ki", self.B, s)
        sBs = np.einsum("ki,ki->k", s, Bs)
        ok &= sBs > 0
        with np.errstate(over="ignore", invalid="ignore"):  # in blocks already ruled out (sBs <= 0, y not finite)
            theta = np.where(sy >= DAMPING * sBs, 1.0, (1.0 - DAMPING) * sBs / np.maximum(sBs - sy, 1e-300))
            r = theta[:, None] * y + (1.0 - theta)[:, None] * Bs  # Powell: r's = max(s'y, 0.2 s'Bs) > 0
            sr = np.einsum("ki,ki->k", s, r)
        ok &= np.isfinite(sr) & (sr > 0)
        k = np.flatnonzero(ok)
        if k.size:
            self.B[k] += (r[k, :, None] * r[k, None, :]) / sr[k, None, None] \
                - (Bs[k, :, None] * Bs[k, None, :]) / sBs[k, None, None]
            self.B[k] = 0.5 * (self.B[k] + self.B[k].transpose(0, 2, 1))
        self.updates += int(k.size)
        self.skipped += int(len(ok) - k.size)
