"""Read this package's ROS 2 params files (``config/*.yaml``) without ROS, for ``simulate``."""

from pathlib import Path
from typing import Any, Dict, Optional

import yaml


class ConfigError(ValueError):
    """A params file that cannot be read or does not have the ROS 2 params layout."""


def read_params_file(path: str) -> Dict[str, Any]:
    """Return a params file's mapping of node names; ConfigError if unreadable or not one."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(f'cannot read params file {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        msg = f'params file {path} is not valid YAML: {exc}'.replace('\n', ' ')
        raise ConfigError(msg) from None
    if not isinstance(data, dict):
        raise ConfigError(f'params file {path}: expected a mapping of node names')
    return data


def load_params(path: str, node: Optional[str] = None) -> Dict[str, Any]:
    """Return the ``ros__parameters`` of the ``/**`` section merged with ``node``'s."""
    data = read_params_file(path)
    merged: Dict[str, Any] = {}
    for key in ('/**', node):
        if key is None or key not in data:
            continue
        section = data[key]
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
            raise ConfigError(f'params file {path}: section {key!r} has no ros__parameters')
        merged.update(section['ros__parameters'])
    return merged


def default_params_file() -> Path:
    """Locate ``config/tractor_trailer.yaml`` of the package (installed or source)."""
    here = Path(__file__).resolve().parent
    candidates = [here.parent / 'config' / 'tractor_trailer.yaml']
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory('tractor_trailer_ros'))
                          / 'config' / 'tractor_trailer.yaml')
    except Exception:  # noqa: B902 - no ament index (plain source checkout): skip
        pass
    for c in candidates:
        if c.is_file():
            return c
    raise ConfigError('config/tractor_trailer.yaml not found; pass --params-file')
