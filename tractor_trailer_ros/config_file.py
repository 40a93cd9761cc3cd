"""Read this package's ROS 2 params files (``config/*.yaml``) without ROS, for ``simulate``."""

import argparse
import functools
import os
from pathlib import Path
import re
from typing import Any, Dict, List, Optional, Sequence, Tuple

import yaml


class ConfigError(ValueError):
    """A params file that cannot be read or does not have the ROS 2 params layout."""


class _ParamsLoader(yaml.SafeLoader):
    """YAML's safe loader, plus launch_ros's ``!!python/tuple`` (its params files of lists)."""


# (launch_ros writes a launch file's parameters=[{'hitch_lengths': [0.5, 0.5]}] as a tuple with
# yaml.dump; rcl's parser ignores the tag, and so does this, as a plain list)
_ParamsLoader.add_constructor('tag:yaml.org,2002:python/tuple',
                              lambda loader, node: loader.construct_sequence(node))


def read_params_file(path: str) -> Dict[str, Any]:
    """Return a params file's mapping of node names; ConfigError if unreadable or not one."""
    try:
        data = yaml.load(Path(path).read_text(), Loader=_ParamsLoader)  # (a safe loader)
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


def node_fqn(node: Optional[str], namespace: str = '') -> str:
    """Return the fully qualified name ``/<ns>/<node>`` (``node`` None: any node of ``ns``)."""
    ns = namespace.strip('/')
    return '/'.join(['', *([ns] if ns else []), '\0' if node is None else node])


def key_matches(key: str, fqn: str) -> bool:
    """
    Tell whether the section ``key`` of a params file applies to the node ``fqn``, as rcl does.

    A key without a leading ``/`` is rooted at ``/`` (``flatness_controller`` is the node in
    the root namespace only); ``/*`` stands for one name, ``/**`` for any number of them.
    """
    tokens = (key if key.startswith('/') else '/' + key).strip('/').split('/')
    parts = [r'(/[^/]+)*' if t == '**' else r'/[^/]+' if t == '*' else '/' + re.escape(t)
             for t in tokens if t]
    return re.fullmatch(''.join(parts), fqn) is not None


def _flatten(values: Dict[str, Any], prefix: str = '') -> Dict[str, Any]:
    """Nested parameter mappings as ROS names them: ``{'a': {'b': 1}}`` -> ``{'a.b': 1}``."""
    flat: Dict[str, Any] = {}
    for name, value in values.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f'{prefix}{name}.'))
        else:
            flat[f'{prefix}{name}'] = value
    return flat


def sections(path: str) -> List[Tuple[str, Dict[str, Any]]]:
    """
    Return a params file's sections in file order: (node key, its ``ros__parameters``).

    Nested namespaces (``agv1: {flatness_controller: {ros__parameters: ...}}``) are joined into
    one key (``agv1/flatness_controller``), as rcl reads them. Read once per version of the
    file (a fleet's vehicles read the same files).
    """
    try:
        st = os.stat(path)
        version = (st.st_mtime_ns, st.st_size)
    except OSError:
        version = None
    return [(k, dict(v)) for k, v in _sections(str(path), version)]


@functools.lru_cache(maxsize=64)
def _sections(path: str, version: Any) -> Tuple[Tuple[str, Dict[str, Any]], ...]:
    """``sections`` of one version of the file (cached)."""
    out: List[Tuple[str, Dict[str, Any]]] = []

    def walk(key: str, body: Any) -> None:
        if not isinstance(body, dict) or not body:
            raise ConfigError(f'params file {path}: section {key!r} has no ros__parameters')
        if 'ros__parameters' in body:
            params = body['ros__parameters']
            if not isinstance(params, dict):
                raise ConfigError(f'params file {path}: section {key!r} has no '
                                  'ros__parameters')
            out.append((key, _flatten(params)))
            return
        for sub, inner in body.items():
            if not isinstance(inner, dict):
                raise ConfigError(f'params file {path}: section {key!r} has no '
                                  'ros__parameters')
            walk(f'{key.rstrip("/")}/{sub}', inner)

    for key, body in read_params_file(path).items():
        walk(str(key), body)
    return tuple(out)


def load_params(path: str, node: Optional[str] = None, namespace: str = '',
                bare_in_namespace: bool = False) -> Dict[str, Any]:
    """
    Return the ``ros__parameters`` of the sections that apply to ``node`` in ``namespace``.

    They are merged in file order, as rcl applies one file (``key_matches``). With
    ``bare_in_namespace`` a key without a leading ``/`` is read inside ``namespace`` (what
    Nav2's launch files do to a user's params file with ``RewrittenYaml(root_key=...)``: one
    file for every vehicle), not at the root. ``node`` None: the sections every node reads.
    """
    fqn = node_fqn(node, namespace)
    ns = namespace.strip('/')
    merged: Dict[str, Any] = {}
    for key, params in sections(path):
        if bare_in_namespace and ns and not key.startswith('/'):
            key = f'/{ns}/{key}'
        if key_matches(key, fqn):
            merged.update(params)
    return merged


def sections_missed(path: str, node: str, namespace: str = '') -> List[str]:
    """Return the keys of ``path`` that name ``node`` but miss it in ``namespace`` (a warning)."""
    fqn = node_fqn(node, namespace)
    return [key for key, _ in sections(path)
            if key.rstrip('/').rsplit('/', 1)[-1] == node and not key_matches(key, fqn)]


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
PRESETS = ('ideal', 'realistic', 'stress', 'sensors')


def preset_files(preset: str) -> List[str]:
    """Return the params files of a plant preset in order (the default file, then its overlay)."""
    if preset not in PRESETS:
        raise ConfigError(f'plant preset must be one of {PRESETS}, got {preset!r}')
    files = [str(default_params_file())]
    if preset != 'ideal':
        files.append(str(config_file(f'{preset}.yaml')))
    return files


def load_layers(paths: Sequence[str], node: Optional[str] = None, namespace: str = '',
                bare_in_namespace: bool = False) -> Dict[str, Any]:
    """
    Merge ``load_params`` of several files in order: a later file wins.

    (rcl itself lets a node's own section win over a later file's ``/**``; the nodes apply
    their command line with this rule instead, ``nodes.common.run_node``, so a later file, a
    launch argument or a ``-p`` always wins.)
    """
    merged: Dict[str, Any] = {}
    for path in paths:
        merged.update(load_params(path, node, namespace, bare_in_namespace))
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


def node_values(files: Sequence[str], nodes: Sequence[str], namespace: str = '',
                bare_in_namespace: bool = False) -> Dict[str, Any]:
    """Merge the values every node in ``nodes`` (in ``namespace``) reads from ``files``."""
    values: Dict[str, Any] = {}
    for node in nodes:
        values.update(load_layers(files, node, namespace, bare_in_namespace))
    return values


def _yaml_value(text: str) -> Any:
    """Read a ``-p name:=value`` value as rcl does (YAML; ``1e-3`` is a float there too)."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    if isinstance(value, str) and re.fullmatch(r'[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+', value):
        return float(value)  # (YAML 1.1 reads an exponent without a '.' as a string)
    return value


#: Nodes that read another node's sections of a params file first (their own win): the Nav2
#: controller_server drop-in takes the controller's tuning, presets included.
INHERITS = {'controller_server': ('flatness_controller',)}


def command_line_params(argv: Sequence[str], node: str) -> Tuple[str, str, Dict[str, Any]]:
    """
    Return (namespace, node name, values) that the ``--ros-args`` of ``argv`` give ``node``.

    Every ``--params-file`` and ``-p name:=value`` (or ``-p node:name:=value``) in order, a
    later one winning: rcl instead lets a node's own section of a file beat a later file's
    ``/**`` and every ``-p`` (``-p route_file:=dock`` beside the package's file did nothing),
    so the nodes apply this on top. ``-r __ns:=`` and ``-r __node:=`` set the name matched.
    A node of ``INHERITS`` reads the sections of the nodes it names first.
    """
    namespace, name = '', node
    items: List[Tuple[str, str]] = []
    inside = False
    it = iter(argv)
    for arg in it:
        if arg == '--ros-args':
            inside = True
        elif arg == '--':
            inside = False
        elif inside and arg in ('-p', '--param', '--params-file', '-r', '--remap'):
            value = next(it, None)
            if value is None:
                break
            if arg in ('-r', '--remap'):
                lhs, _, rhs = value.partition(':=')
                target, _, lhs = lhs.rpartition(':')  # (node:__ns:=... is for one node)
                if target in ('', node) and lhs == '__ns':
                    namespace = rhs
                elif target in ('', node) and lhs == '__node':
                    name = rhs
            else:
                items.append((arg, value))
    values: Dict[str, Any] = {}
    for arg, value in items:
        if arg == '--params-file':
            for section in INHERITS.get(node, ()):  # (under the node's own name, later wins)
                values.update(load_params(value, section, namespace))
            values.update(load_params(value, name, namespace))
            continue
        lhs, sep, rhs = value.partition(':=')
        if not sep:
            continue
        target, _, pname = lhs.rpartition(':')
        if target in ('', name, node_fqn(name, namespace)):
            values[pname] = _yaml_value(rhs)
    return namespace, name, values
