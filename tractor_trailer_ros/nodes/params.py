"""ROS parameter declarations derived from the one schema (``core.parameters``)."""

from typing import Any, Callable, Dict, Iterable, List, Tuple

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..core.parameters import node_params, Param

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


def descriptor(p: Param, node: str) -> ParameterDescriptor:
    """Build the descriptor of ``p`` in ``node``: type, description, unit, range, read-only."""
    if p.kind is list:
        first = p.default[0] if p.default else 0.0
        kind = (ParameterType.PARAMETER_STRING_ARRAY if isinstance(first, str)
                else ParameterType.PARAMETER_DOUBLE_ARRAY)
    else:
        kind = _TYPES[p.kind]
    desc = ParameterDescriptor(name=p.name, type=kind, description=p.text,
                               read_only=not p.runtime_in(node))
    if p.choices:
        desc.additional_constraints = 'one of: ' + ', '.join(p.choices)
    if p.bounds is not None and p.kind in (int, float):
        lo, hi = p.bounds
        if p.kind is int:
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                            to_value=float(hi), step=0.0)]
    elif p.bounds is not None:
        lo, hi = p.bounds
        desc.additional_constraints = f'each entry in [{lo}, {hi}]'
    return desc


def declare_parameters(node: Node, node_name: str) -> Dict[str, Any]:
    """
    Declare every schema parameter of ``node_name`` on ``node``; return the checked values.

    rclpy rejects an override outside a declared range at declare time; the schema's own check
    (choices, list lengths, list entries) raises ValueError naming the parameter.
    """
    values = {}
    for name, p in node_params(node_name).items():
        default: Any = p.default
        if p.kind is list and not p.default:
            # (an empty list has no type in rclpy: declared by type, unset until overridden;
            # ``[]`` in a params file leaves it unset, too)
            default = Parameter.Type.DOUBLE_ARRAY
        value = node.declare_parameter(name, default, descriptor(p, node_name)).value
        values[name] = p.check([] if value is None and default is not p.default else value)
    return values


def overrides(values: Dict[str, Any], node_name: str) -> List[Parameter]:
    """
    Return ``values`` as Parameters typed as ``node_name`` declares them (others as they are).

    An integer for a double (``v_max: 2``, ``flat_poles: [-2, -2, -2]``) becomes a double,
    as the declared type asks, instead of a type error at start.
    """
    table = node_params(node_name)
    out = []
    for name, value in values.items():
        p = table.get(name)
        num = (int, float)
        if p is not None and p.kind is float and isinstance(value, num) and \
                not isinstance(value, bool):
            value = float(value)
        elif p is not None and p.kind is list and isinstance(value, list) and value and all(
                isinstance(v, num) and not isinstance(v, bool) for v in value):
            value = [float(v) for v in value]
        elif p is not None and p.kind is list and value == [] and not p.default:
            continue  # (its default, unset: rclpy would type an empty override BYTE_ARRAY)
        elif p is not None and p.kind is list and value == []:
            first = p.default[0] if p.default else 0.0
            out.append(Parameter(name, Parameter.Type.STRING_ARRAY if isinstance(first, str)
                                 else Parameter.Type.DOUBLE_ARRAY, []))
            continue
        try:
            out.append(Parameter(name, value=value))
        except TypeError:  # (a value rclpy has no type for: the declaration names it)
            out.append(Parameter(name, value=str(value)))
    return out


def validated_update(current: Dict[str, Any], params: Iterable[Parameter], node_name: str,
                     check: Callable[[Dict[str, Any]], None]
                     ) -> Tuple[SetParametersResult, Dict[str, Any]]:
    """
    Apply ``params`` to a copy of ``current``, check each against the schema, then ``check``.

    Returns (result, new values); on failure ``result.reason`` says why and the returned values
    are ``current``, so nothing changes (a change is all or nothing).
    """
    table = node_params(node_name)
    new = dict(current)
    try:
        for p in params:
            if p.name in table:
                new[p.name] = table[p.name].check(p.value)
        check(new)
    except (ValueError, TypeError, OverflowError) as exc:
        return SetParametersResult(successful=False, reason=str(exc)), current
    return SetParametersResult(successful=True), new
