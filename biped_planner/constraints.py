"""Stacking named constraint blocks into one NLP constraint vector (shared by the
transcriptions)."""
from __future__ import annotations

import casadi as ca
import numpy as np


def stack_constraints(cons):
    """``cons``: [(name, expr, lb, ub)] -> (g, lbg, ubg, blocks) with blocks
    [(name, start, stop)]."""
    g_parts, lbg, ubg, blocks = [], [], [], []
    offset = 0
    for name, expr, lo, hi in cons:
        n = expr.numel()
        g_parts.append(expr)
        lbg += [lo] * n
        ubg += [hi] * n
        blocks.append((name, offset, offset + n))
        offset += n
    return ca.vertcat(*g_parts), np.array(lbg, float), np.array(ubg, float), blocks
