"""The derived plausible sensor range (``designer.defaults.sensor_range``) and the runtime's fault
detection with it.

References: hand-computed ranges (the issue's 0-2.4 m/s conveyor driven by 0-12 V at 0.2 (m/s)/V:
steady states 0 .. 2.4 m/s, so the range is that widened by half a span, [-1.2, 3.6] m/s; an
integrating plant keeps one span each side); ``designer.runtime.input_fault`` as the consumer.
"""

import math

import numpy as np
import pytest

from designer.defaults import PlantFacts, sensor_range
from designer.runtime import FAULT_READING_RANGE, input_fault


def _facts(*, y_min=0.0, y_max=2.4, dc_gain=0.2, integrator=False, poles=(-7.0, -25.0, -100.0)):
    return PlantFacts(name="conveyor", dt_rec=0.005, u_min=0.0, u_max=12.0, u_mean=6.0, y_min=y_min,
                      y_max=y_max, y_mean=1.2, noise_std=0.024, poles=np.asarray(poles, dtype=complex),
                      zeros=np.zeros(0, dtype=complex), dead_time_s=0.0, dc_gain=dc_gain,
                      integrator=integrator, u0=6.0, y0=1.2)


def test_conveyor_range_is_the_reachable_steady_state_widened_by_half_a_span():
    lo, hi, rule = sensor_range([_facts()], 0.0, 12.0)
    assert (lo, hi) == pytest.approx((-1.2, 3.6))
    assert "steady state the actuator range reaches" in rule
    # the former rule (10 spans each side) let a reading of 28 m/s pass; this one faults on it,
    # and a reading inside the recorded range does not
    assert input_fault(28.0, 1.2, lo, hi) == FAULT_READING_RANGE
    assert input_fault(-2.0, 1.2, lo, hi) == FAULT_READING_RANGE
    assert input_fault(2.4, 1.2, lo, hi) == 0


def test_integrating_plant_keeps_one_span_each_side():
    lo, hi, rule = sensor_range([_facts(integrator=True, dc_gain=math.inf, poles=(0.0, -5.0))], 0.0, 12.0)
    assert (lo, hi) == pytest.approx((-2.4, 4.8))
    assert "reaches" not in rule


def test_resonant_recording_beyond_the_steady_state_keeps_a_quarter_span():
    # a resonance recorded at 0 .. 10 (span 10) although the steady states only reach 0 .. 2.4:
    # below, half a span beyond the reach (0 - 5); above, the recorded readings are plausible by
    # definition, plus a quarter span (10 + 2.5) rather than the reach's 2.4 + 5
    lo, hi, _ = sensor_range([_facts(y_max=10.0, poles=(-0.5 + 20j, -0.5 - 20j))], 0.0, 12.0)
    assert (lo, hi) == pytest.approx((-5.0, 12.5))


def test_several_payloads_use_the_widest_reach():
    a, b = _facts(), _facts(dc_gain=0.3, y_max=3.6)
    lo, hi, _ = sensor_range([a, b], 0.0, 12.0)
    # reach: 1.2 + 0.3 x (0 - 6) = -0.6 .. 1.2 + 0.3 x 6 = 3.0; span 3.6:
    # [-0.6 - 1.8, max(3.0 + 1.8, 3.6 + 0.9)]
    assert (lo, hi) == pytest.approx((-2.4, 4.8))
