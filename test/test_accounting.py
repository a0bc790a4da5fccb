"""The torque account per step (control/accounting.py): what run_loop and the controller node
report of the demand before the clip."""
import pytest

from biped_controller.control.accounting import DemandAccount


def test_peaks_and_periods_beyond_the_limit_per_step():
    a = DemandAccount(40.0)
    for demand in ([1.0, -2.0, 0.5, 0.0], [0.0, 41.0, 0.0, 0.0], [-40.0, 0.0, 0.0, 0.0]):
        a.add(demand, step_index=0)
    assert (a.step_peak_nm, a.step_saturated, a.peak_of(0)) == (41.0, 1, 41.0)  # 40 is not beyond
    a.add([0.0, 0.0, -50.0, 0.0], step_index=1)        # a new step closes the one before
    assert (a.peak_demand_nm, a.saturated_periods) == ([41.0], [1])
    assert a.peak_of(1) == 50.0 and a.peak_of(2) is None
    a.close_step()                                      # run_loop's way: at the strike
    assert (a.peak_demand_nm, a.saturated_periods) == ([41.0, 50.0], [1, 1])
    assert (a.step_peak_nm, a.step_saturated) == (0.0, 0)


def test_without_step_indices_the_caller_closes_the_steps():
    a = DemandAccount(10.0)
    a.add([11.0, 0, 0, 0])
    a.add([3.0, 0, 0, 0])
    a.close_step()
    assert a.peak_demand_nm == [pytest.approx(11.0)] and a.saturated_periods == [1]
