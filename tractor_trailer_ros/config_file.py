"""Read this package's ROS 2 params files (``config/*.yaml``) without ROS, for ``simulate``."""

import argparse
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import yaml


class ConfigError(ValueError):
    """A params file that cannot be read or does not have the ROS 2 params layout."""


def read_params_file(path: str) -> Dict[str, Any]:
    """Return a params file's mapping of node names; ConfigError if unreadable or not one."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(f'cannot read params file {path}: {exc.strerror}') from None
    except UnicodeDecodeError:
        raise ConfigError(f'params file {path} is not UTF-8 text') from None
    except yaml.YAMLError as exc:
        msg = f'params file {path} is not valid YAML: {exc}'.replace('\n', ' ')
        raise ConfigError(msg) from None
    if not isinstance(data, dict):
        raise ConfigError(f'params file {path}: expected a mapping of node names')
    return data


def section_keys(node: Optional[str] = None, namespace: str = '') -> List[str]:
    """
    Return the section names of a params file that apply to ``node`` in ``namespace``.

    In increasing precedence: ``/**``, then (with a namespace) ``/<ns>/**``, then the node's
    own ``<node>``, ``/**/<node>`` and (with a namespace) ``/<ns>/<node>``. A bare ``<node>``
    section applies in every namespace (one file for a whole fleet); the namespaced ones give a
    vehicle its own values.
    """
    ns = namespace.strip('/')
    keys = ['/**'] + ([f'/{ns}/**'] if ns else [])
    if node is not None:
        keys += [node, f'/**/{node}'] + ([f'/{ns}/{node}'] if ns else [])
    return keys


def load_params(path: str, node: Optional[str] = None, namespace: str = '') -> Dict[str, Any]:
    """Return the ``ros__parameters`` of the sections that apply (``section_keys``), merged."""
    data = read_params_file(path)
    merged: Dict[str, Any] = {}
    for key in section_keys(node, namespace):
        if key not in data:
            continue
        section = data[key]
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
            raise ConfigError(f'params file {path}: section {key!r} has no ros__parameters')
        merged.update(section['ros__parameters'])
    return merged


def config_file(name: str) -> Path:
    """Locate ``config/<name>`` of the package (source checkout, then the ament index)."""
    here = Path(__file__).resolve().parent
    candidates = [here.parent / 'config' / name]
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory('tractor_trailer_ros'))
                          / 'config' / name)
    except Exception:  # noqa: B902 - no ament index (plain source checkout): skip
        pass
    for c in candidates:
        if c.is_file():
            return c
    raise ConfigError(f'config/{name} not found; pass --params-file')


def route_path(path: str) -> str:
    """Return ``path``, or the package's ``config/routes/<path>`` (``.yaml`` optional)."""
    if Path(path).exists():
        return path
    for name in (path, f'{path}.yaml'):
        try:
            return str(config_file(f'routes/{name}'))
        except ConfigError:
            continue
    return path


def default_params_file() -> Path:
    """Locate ``config/tractor_trailer.yaml`` of the package (installed or source)."""
    return config_file('tractor_trailer.yaml')


#: Plant presets: overlays (``config/<name>.yaml``) on the default params file.
PRESETS = ('ideal', 'realistic', 'stress')


def preset_files(preset: str) -> List[str]:
    """Return the params files of a plant preset in order (the default file, then its overlay)."""
    if preset not in PRESETS:
        raise ConfigError(f'plant preset must be one of {PRESETS}, got {preset!r}')
    files = [str(default_params_file())]
    if preset != 'ideal':
        files.append(str(config_file(f'{preset}.yaml')))
    return files


def load_layers(paths: Sequence[str], node: Optional[str] = None,
                namespace: str = '') -> Dict[str, Any]:
    """Merge ``load_params`` of several files in order (later files win, as in ROS)."""
    merged: Dict[str, Any] = {}
    for path in paths:
        merged.update(load_params(path, node, namespace))
    return merged


def preset_list(text: str) -> List[str]:
    """Parse ``realistic,stress,...`` (a fleet's presets, cycled over its vehicles)."""
    presets = [v.strip() for v in text.split(',')]
    bad = [v for v in presets if v not in PRESETS]
    if bad:
        raise argparse.ArgumentTypeError(
            f'plant presets must be among {PRESETS}, got {", ".join(map(repr, bad))}')
    return presets


def add_plant_arguments(parser: Any, plant_help: str, several: bool = False) -> None:
    """
    Add ``--plant``, ``--seed`` and ``--params-file`` (the CLIs' way to the parameters).

    ``several``: ``--plant`` takes a comma-separated list of presets (a list, else one name).
    """
    if several:
        parser.add_argument('--plant', type=preset_list, default=None, help=plant_help)
    else:
        parser.add_argument('--plant', choices=PRESETS, default=None, help=plant_help)
    parser.add_argument('--seed', type=int, default=None, help='noise seed of the plant')
    parser.add_argument('--params-file', action='append', default=None,
                        help='ROS 2 params file (default: config/tractor_trailer.yaml); repeat '
                        'to overlay (later files win)')


def layer_files(plant: Optional[str], params_files: Optional[Sequence[str]]) -> List[str]:
    """Return the params files of ``--plant`` and ``--params-file`` in order (or the default)."""
    files = (preset_files(plant) if plant else []) + list(params_files or [])
    return files or [str(default_params_file())]


def node_values(files: Sequence[str], nodes: Sequence[str],
                namespace: str = '') -> Dict[str, Any]:
    """Merge the values every node in ``nodes`` (in ``namespace``) reads from ``files``."""
    values: Dict[str, Any] = {}
    for node in nodes:
        values.update(load_layers(files, node, namespace))
    return values
