"""Parameter declarations with descriptors (ranges, units) shared by the nodes."""

from dataclasses import dataclass
import math
from typing import Any, Dict, Iterable, Optional, Tuple

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..core.controllers import ControllerConfig, PARAMETERS


@dataclass(frozen=True)
class Spec:
    """One parameter: default value, description with units, optional closed range."""

    default: Any
    description: str
    bounds: Optional[Tuple[float, float]] = None
    read_only: bool = False


SPECS: Dict[str, Spec] = {
    'hitch_length': Spec(0.5, 'd = |PK|, tractor axle centre to trailer axle midpoint (m)',
                         (1e-3, 100.0)),
    'control_rate': Spec(100.0, 'controller rate (Hz)', (0.1, 2000.0)),
    'omega_max': Spec(1.0, 'limit on |omega| of the tractor (rad/s)', (1e-3, 100.0)),
    'v_max': Spec(3.0, 'limit on |v| of the tractor (m/s)', (1e-3, 100.0)),
    'controller': Spec('flat', "tracking law: 'paper' (eqs 3-8, corrected), 'flat' (exact) or "
                       "'optimal' (OCP plan from the measured state, then TV-LQR)"),
    'paper_poles': Spec([-40.0, -40.0], "two error poles of the paper's law (1/s, < 0)"),
    'flat_poles': Spec([-6.0, -6.0, -6.0], 'three error poles of the flat tracker (1/s, < 0)'),
    'hitch_limit': Spec(math.radians(85.0), 'never command |phi - theta| beyond this (rad)',
                        (0.01, 1.57)),
    'v_eps': Spec(0.05, 'speed below which 1/v is regularised (m/s)', (1e-4, 10.0)),
    'input_timeout': Spec(0.2, 'inputs older than this (steady clock) give a zero Twist (s)',
                          (1e-3, 60.0)),
    'jackknife_limit': Spec(math.radians(88.0),
                            '|phi - theta| beyond this is a jackknife: zero Twist, ERROR (rad)',
                            (0.01, 3.14159)),
    'cmd_timeout': Spec(0.5, 'cmd_vel older than this stops the tractor (s)', (1e-3, 60.0)),
    'frame_id': Spec('odom', 'fixed frame of odometry and reference (REP-105)'),
}

CONTROLLER_KEYS = PARAMETERS


def descriptor(name: str, spec: Spec) -> ParameterDescriptor:
    """Build a ParameterDescriptor with the description and, for numbers, the range."""
    desc = ParameterDescriptor(name=name, description=spec.description,
                               read_only=spec.read_only)
    if spec.bounds is not None:
        lo, hi = spec.bounds
        if isinstance(spec.default, int) and not isinstance(spec.default, bool):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                            to_value=float(hi), step=0.0)]
    return desc


def declare(node: Node, names: Iterable[str], extra: Optional[Dict[str, Spec]] = None
            ) -> Dict[str, Any]:
    """
    Declare ``names`` (from SPECS or ``extra``) on ``node``; return their values.

    An override outside a declared range makes rclpy raise at declare time, naming the
    parameter and the range.
    """
    table = dict(SPECS)
    table.update(extra or {})
    values = {}
    for name in names:
        spec = table[name]
        values[name] = node.declare_parameter(name, spec.default, descriptor(name, spec)).value
    return values


def controller_config(values: Dict[str, Any]) -> ControllerConfig:
    """Build a ControllerConfig from parameter values (raises ValueError naming a bad one)."""
    return ControllerConfig.from_params(values)


def validated_update(current: Dict[str, Any], params: Iterable[Parameter], check
                     ) -> Tuple[SetParametersResult, Dict[str, Any]]:
    """
    Apply ``params`` to a copy of ``current`` and run ``check`` on it.

    Returns (result, new values); ``result.successful`` is False with the reason when
    ``check`` raises ValueError, and then the new values must not be applied.
    """
    new = dict(current)
    for p in params:
        if p.name in new:
            new[p.name] = p.value
    try:
        check(new)
    except (ValueError, TypeError) as exc:
        return SetParametersResult(successful=False, reason=str(exc)), current
    return SetParametersResult(successful=True), new
