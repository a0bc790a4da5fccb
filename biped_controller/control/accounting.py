"""Torque accounting per step (pure): how far the controller's demand, before its clip, goes
beyond the motors' effort limit. One account serves the closed loop without ROS
(:func:`biped_controller.app.closed_loop.run_loop`) and the controller node."""
from __future__ import annotations

import numpy as np

__all__ = ["DemandAccount"]


class DemandAccount:
    """Per step: the peak |demanded torque| (N m) and the control periods whose peak exceeds
    ``effort_limit_nm``. ``peak_demand_nm[k]``, ``saturated_periods[k]``: of the k-th step
    closed (bounded by the steps walked, not the ticks)."""

    def __init__(self, effort_limit_nm: float):
        self.effort_limit_nm = float(effort_limit_nm)
        self.peak_demand_nm: list[float] = []
        self.saturated_periods: list[int] = []
        self.step_index = None           # the step being accounted (None: none yet) ...
        self.step_peak_nm = 0.0          # ... its peak |demand| so far
        self.step_saturated = 0          # ... and its periods beyond the limit so far

    def add(self, demand, step_index: int | None = None) -> None:
        """One control period's demand (4, N m, before the clip). A ``step_index`` other than
        the one being accounted closes that step first (:meth:`close_step`)."""
        if step_index is not None:
            if self.step_index is not None and step_index != self.step_index:
                self.close_step()
            self.step_index = step_index
        peak = float(np.max(np.abs(demand)))
        self.step_peak_nm = max(self.step_peak_nm, peak)
        self.step_saturated += peak > self.effort_limit_nm

    def close_step(self) -> None:
        """The step being accounted has ended: its figures appended, the next one starts."""
        self.peak_demand_nm.append(self.step_peak_nm)
        self.saturated_periods.append(self.step_saturated)
        self.step_peak_nm, self.step_saturated = 0.0, 0

    def peak_of(self, step_index: int) -> float | None:
        """The peak |demand| of step ``step_index`` (N m): of the steps closed, or of the one
        being accounted; None if not accounted."""
        if 0 <= step_index < len(self.peak_demand_nm):
            return self.peak_demand_nm[step_index]
        if step_index == self.step_index:
            return self.step_peak_nm
        return None
