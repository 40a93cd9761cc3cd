"""
What the launch files decide, without launch: their params files in order, and the arguments.

Layers, later winning (``nodes.common.run_node`` applies them in this order): the package's
``config/tractor_trailer.yaml``, the plant preset's overlay, the user's ``params_file``, then
the launch arguments given (an empty argument leaves the files' value). Every error here is one
line that ``ros2 launch`` prints before it exits 1: a missing or unreadable params file, an
unknown controller or preset, a bad number, boolean or vehicle.
"""

import os
import tempfile
from typing import Any, Callable, Dict, List

import yaml

from .config_file import config_file, ConfigError, PRESETS, read_params_file, route_path
from .core.parameters import CONTROLLER, param, PLANT, RECORDER, SERVER, TRAJECTORY
from .core.train import vehicle_train


class LaunchError(RuntimeError):
    """A launch argument or params file that cannot be used (one line)."""


def flag(name: str, text: str) -> bool:
    """Read a boolean launch argument ('true'/'false', '1'/'0', any case)."""
    value = text.strip().lower()
    if value in ('true', '1'):
        return True
    if value in ('false', '0'):
        return False
    raise LaunchError(f"launch argument {name} must be true or false, got '{text}'")


def rooted(path: str, namespace: str) -> str:
    """
    Return ``path``, or (with a namespace) a copy whose bare node sections are in ``namespace``.

    A section ``flatness_controller:`` means the root namespace to rcl, so under
    ``namespace:=agv1`` it would silently not apply; the copy names it
    ``/agv1/flatness_controller`` (what Nav2's launch files do with ``RewrittenYaml``).
    """
    try:
        data = read_params_file(path)
    except ConfigError as exc:
        raise LaunchError(str(exc)) from None
    ns = namespace.strip('/')
    if not ns or all(str(k).startswith('/') for k in data):
        return path
    data = {(k if str(k).startswith('/') else f'/{ns}/{k}'): v for k, v in data.items()}
    fd, copy = tempfile.mkstemp(prefix='tractor_trailer_params_', suffix='.yaml')
    with os.fdopen(fd, 'w') as out:
        yaml.safe_dump(data, out)
    return copy


def params_files(preset: str, user_file: str, namespace: str) -> List[str]:
    """Return the params files in order: the package's, the preset's, the user's (checked)."""
    if preset not in PRESETS:
        raise LaunchError(f"plant must be one of {', '.join(PRESETS)}, got '{preset}'")
    files = [str(config_file('tractor_trailer.yaml'))]
    if preset != 'ideal':
        files.append(str(config_file(f'{preset}.yaml')))
    if user_file:
        if not os.path.isfile(user_file):
            raise LaunchError(f'params_file {user_file}: no such file')
        files.append(rooted(user_file, namespace))
    return files


def _checked(name: str, text: str, node: str) -> Any:
    """Return a launch argument as the schema's value of ``name`` (a line if it does not fit)."""
    p = param(name, node)
    try:
        if p.kind is list:  # '[0.5, 0.5]' or '0.5,0.5'
            try:
                value = [float(v) for v in text.strip().strip('[]').split(',') if v.strip()]
            except ValueError:
                raise ValueError(f'{name} must be a list of numbers, got {text!r}') from None
        else:
            value = (float(text) if p.kind is float else flag(name, text) if p.kind is bool
                     else text)
        return p.check(value)
    except ValueError as exc:
        raise LaunchError(f'launch argument {exc}') from None


def _vehicle(text: Dict[str, str]) -> Dict[str, Any]:
    """Return the ``hitch_lengths`` and ``hitch_offsets`` arguments given, checked together."""
    out = {n: list(_checked(n, text[n], CONTROLLER)) for n in ('hitch_lengths', 'hitch_offsets')
           if text.get(n)}
    if 'hitch_lengths' in out:  # (offsets alone: with lengths from a file, the node checks)
        try:
            vehicle_train(out.get('hitch_lengths', ()), out.get('hitch_offsets', ()))
        except ValueError as exc:
            raise LaunchError(f'launch arguments hitch_lengths / hitch_offsets: {exc}') from None
    return out


def overrides(get: Callable[[str], str], names: List[str]) -> Dict[str, Dict[str, Any]]:
    """
    Return each node's values from the launch arguments ``names`` that were given.

    ``get(name)`` is the argument's text ('' = not given). ``use_sim_time`` gives the plant
    ``publish_clock`` (it owns the clock) and every other node ``use_sim_time``. The Nav2
    controller_server drop-in gets what the controller gets.
    """
    out: Dict[str, Dict[str, Any]] = {CONTROLLER: {}, PLANT: {}, TRAJECTORY: {}, RECORDER: {}}
    text = {n: get(n).strip() for n in names}
    if text.get('controller'):
        out[CONTROLLER]['controller'] = _checked('controller', text['controller'], CONTROLLER)
    if text.get('cmd_stamped'):
        stamped = flag('cmd_stamped', text['cmd_stamped'])
        out[CONTROLLER]['cmd_stamped'] = out[PLANT]['cmd_stamped'] = stamped
    if text.get('use_sim_time'):
        sim = flag('use_sim_time', text['use_sim_time'])
        for node in (CONTROLLER, TRAJECTORY, RECORDER):
            out[node]['use_sim_time'] = sim
        out[PLANT].update(publish_clock=sim, use_sim_time=False)
    vehicle = _vehicle(text)  # (the controller's and the plant's)
    out[CONTROLLER].update(vehicle)
    out[PLANT].update(vehicle)
    for name in ('route_file', 'path_topic', 'start_delay'):
        if text.get(name):
            out[TRAJECTORY][name] = _checked(name, text[name], TRAJECTORY)
    route = out[TRAJECTORY].get('route_file')
    if route and not os.path.isfile(route_path(route)):
        raise LaunchError(f"route_file '{route}': no such file, nor a route in config/routes")
    out[SERVER] = dict(out[CONTROLLER])
    return out
