"""Stacking named constraint blocks into one NLP constraint vector (shared by the
transcriptions)."""
from __future__ import annotations

import casadi as ca
import numpy as np


def stack_constraints(cons):
    """``cons``: [(name, expr, lb, ub)] -> (g, lbg, ubg, blocks) with blocks
    [(name, start, stop)]. A bound is a number or a scalar expression of the NLP's parameters
    (e.g. a limit of the robot); lbg and ubg are numpy arrays when every bound is a number,
    else CasADi expressions (evaluate them with the parameters)."""
    g_parts, lbg, ubg, blocks = [], [], [], []
    offset = 0
    for name, expr, lo, hi in cons:
        n = expr.numel()
        g_parts.append(expr)
        lbg.append(_repeated(lo, n))
        ubg.append(_repeated(hi, n))
        blocks.append((name, offset, offset + n))
        offset += n
    return ca.vertcat(*g_parts), _stacked(lbg), _stacked(ubg), blocks


def _repeated(bound, n):
    if isinstance(bound, (int, float, np.floating, np.integer)):
        return np.full(n, float(bound))
    return ca.repmat(bound, n, 1)


def _stacked(parts):
    if all(isinstance(x, np.ndarray) for x in parts):
        return np.concatenate(parts) if parts else np.zeros(0)
    return ca.vertcat(*[ca.DM(x) if isinstance(x, np.ndarray) else x for x in parts])
