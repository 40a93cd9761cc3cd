"""The import graph: no cycle inside the package, and a core that imports nothing of ROS."""

import ast
from pathlib import Path
import sys

PKG = Path(__file__).resolve().parents[1] / 'tractor_trailer_ros'
ROS = ('rclpy', 'rosidl', 'builtin_interfaces', 'rcl_interfaces')


def _module(path):
    rel = path.relative_to(PKG.parent).with_suffix('')
    parts = list(rel.parts)
    if parts[-1] == '__init__':
        parts = parts[:-1]
    return '.'.join(parts)


def _imports(path):
    """Every module imported anywhere in a file (also inside functions), resolved."""
    mod = _module(path)
    package = mod if path.name == '__init__.py' else mod.rpartition('.')[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split('.')
                base = base[:len(base) - node.level + 1]
                target = '.'.join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            out.add(target)
            out.update(f'{target}.{a.name}' for a in node.names)
    return out


def _graph():
    files = {_module(p): p for p in PKG.rglob('*.py')}
    return {m: {i for i in _imports(p) if i in files and i != m} for m, p in files.items()}, files


def test_no_import_cycle():
    graph, _ = _graph()
    state = {}

    def visit(m, stack):
        state[m] = 1
        for n in graph[m]:
            if state.get(n) == 1:
                cycle = stack[stack.index(n):] + [n]
                raise AssertionError('import cycle: ' + ' -> '.join(cycle))
            if n not in state:
                visit(n, stack + [n])
        state[m] = 2

    sys.setrecursionlimit(10000)
    for m in sorted(graph):
        if m not in state:
            visit(m, [m])


def test_core_imports_no_ros_and_nothing_of_ours_outside_core():
    _, files = _graph()
    for mod, path in files.items():
        if not mod.startswith('tractor_trailer_ros.core'):
            continue
        for imp in _imports(path):
            top = imp.split('.')[0]
            assert top not in ROS and not top.endswith('_msgs') and not top.endswith('_srvs'), \
                f'{mod} imports {imp}'
            if top == 'tractor_trailer_ros':
                assert imp.startswith('tractor_trailer_ros.core'), f'{mod} imports {imp}'


def test_layers_import_one_way():
    """Layers: apps -> nodes -> analysis -> bag -> decoding, cdr, config_file -> core."""
    rank = {'core': 0, 'decoding': 1, 'cdr': 1, 'config_file': 1, 'bag': 2, 'analysis': 3,
            'nodes': 4, 'apps': 5}
    graph, _ = _graph()
    for mod, deps in graph.items():
        layer = mod.split('.')[1] if mod.count('.') else None
        for dep in deps:
            other = dep.split('.')[1] if dep.count('.') else None
            if layer in rank and other in rank:
                assert rank[other] <= rank[layer], f'{mod} ({layer}) imports {dep} ({other})'


def test_no_module_name_in_two_rooms():
    """``core/mpc.py`` beside ``core/controllers/mpc.py`` made a reader ask which one is meant."""
    seen = {}
    for p in PKG.rglob('*.py'):
        if p.name != '__init__.py':
            seen.setdefault(p.name, []).append(str(p.relative_to(PKG)))
    assert not {n: ps for n, ps in seen.items() if len(ps) > 1}


def test_the_controller_node_stays_a_thin_adapter():
    path = PKG / 'nodes' / 'flatness_controller.py'
    tree = ast.parse(path.read_text())
    node = next(n for n in tree.body if isinstance(n, ast.ClassDef)
                and n.name == 'FlatnessControllerNode')
    kinds = (ast.FunctionDef, ast.AsyncFunctionDef)
    methods = [f.name for f in node.body if isinstance(f, kinds)]
    assert len(methods) < 15, methods
    assert len(path.read_text().splitlines()) < 300
