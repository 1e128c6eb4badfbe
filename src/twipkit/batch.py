"""Batch-invariant arithmetic: a robot's numbers must not depend on the batch it shares."""

from __future__ import annotations

import numpy as np

__all__ = ["row_product"]


def row_product(x: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``x @ M.T`` row by row: (N, n) times (m, n) -> (N, m).

    Written with ``einsum`` rather than ``@`` because BLAS takes a different path for a single
    row than for a batch (gemv against gemm), so ``x @ M.T`` for robot i would differ in the
    last bit between a batch of one and a batch of many; a robot's trajectory must not depend
    on its batch (a sweep's worst case re-run alone must reproduce the sweep bit for bit).
    """
    return np.einsum("nj,kj->nk", x, M)
