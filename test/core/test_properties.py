"""Property-based: for any state and reference, the command is valid and within its limits."""

import math

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np

from tractor_trailer_ros.core.controllers import ControllerConfig, make_controller
from tractor_trailer_ros.core.planner import CubicSCurve, FlatSample

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
angle = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False)
small = finite


@settings(max_examples=400, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(controller=st.sampled_from(['paper', 'flat']), x=finite, y=finite, phi=angle,
       theta=angle, z=st.tuples(finite, finite), dz=st.tuples(small, small),
       ddz=st.tuples(small, small), dddz=st.tuples(small, small),
       t=st.floats(min_value=0.0, max_value=10.0), steps=st.integers(1, 5),
       omega_max=st.floats(min_value=0.01, max_value=5.0),
       v_max=st.floats(min_value=0.01, max_value=10.0),
       initial=st.one_of(st.none(), st.floats(min_value=-20, max_value=20)))
def test_command_always_valid_and_limited(controller, x, y, phi, theta, z, dz, ddz, dddz, t,
                                          steps, omega_max, v_max, initial):
    cfg = ControllerConfig(controller=controller, omega_max=omega_max, v_max=v_max,
                           initial_speed=initial)
    ref = CubicSCurve((0.0, 0.0), (5.0, 15.0), 10.0)
    ctl = make_controller(cfg, ref)
    q = np.array([x, y, phi, theta])
    ctl.reset(t, q)
    sample = FlatSample(t, np.array(z), np.array(dz), np.array(ddz), np.array(dddz))
    for _ in range(steps):
        cmd = ctl.step(t, q, sample)
        # the law itself must produce a finite command: step() would zero an invalid one
        assert not cmd.invalid, f'law {controller} produced a non-finite command'
        assert math.isfinite(cmd.v) and math.isfinite(cmd.omega)
        assert abs(cmd.v) <= v_max * (1 + 1e-12)
        assert abs(cmd.omega) <= omega_max * (1 + 1e-12)
