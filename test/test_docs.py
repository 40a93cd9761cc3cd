"""README and doc/: short, true to the schema, every command they give exists as written."""

import importlib
import importlib.util
from pathlib import Path
import re
import shlex

import pytest
from tractor_trailer_ros.core.parameters import markdown_table

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / 'README.md', *sorted((ROOT / 'doc').glob('*.md'))]
#: Where dated, run-by-run measurements belong (benchmarks: each row its date and machine).
DATED = {'history.md', 'benchmarks.md'}


def _commands(text):
    """Yield every command line of a page: code blocks, and inline code that starts like one."""
    starts = ('python ', 'bash ', 'ros2 ', 'source ')
    block = False
    lines = text.splitlines()
    joined = []
    for line in lines:  # join continuation lines ('\\' at the end)
        if joined and joined[-1].endswith('\\'):
            joined[-1] = joined[-1][:-1] + ' ' + line.strip()
        else:
            joined.append(line)
    for line in joined:
        if line.strip().startswith('```'):
            block = not block
            continue
        if block or line.startswith('    '):
            cmd = line.strip().split('  #')[0].split(' # ')[0].strip()
            if cmd.startswith(starts):
                yield cmd
        for inline in re.findall(r'`([^`]+)`', line):
            if inline.startswith(starts):
                yield inline


def _options(path):
    return set(re.findall(r"add_argument\(\s*'(--[a-z0-9-]+)'", path.read_text()))


def _app_flags(module, args):
    """Say which ``--flags`` of ``args`` the parser of ``module`` (an app) does not know."""
    mod = importlib.import_module(module)
    if not hasattr(mod, 'build_parser'):
        return None
    known = set(mod.build_parser()._option_string_actions)
    bad = [w.split('=')[0] for w in args if w.startswith('--') and w.split('=')[0] not in known]
    return f'{module} has no {bad}' if bad else None


def _check(cmd):
    """Return what is wrong with ``cmd`` (None: it names things that exist, as written)."""
    words = [w for w in shlex.split(cmd.split('&&')[-1].replace('[', ' ').replace(']', ' '))
             if w not in ('|', '...', '…')]
    if words[:1] == ['source']:
        return None if words[1].startswith('/') or (ROOT / words[1]).exists() \
            else f'no {words[1]}'
    if words[0] == 'bash':
        return None if (ROOT / words[1]).is_file() else f'no {words[1]}'
    if words[0] == 'python' and words[1] == '-m':
        if importlib.util.find_spec(words[2]) is None:
            return f'no module {words[2]}'
        return _app_flags(words[2], words[3:])
    if words[0] == 'python':
        script = ROOT / words[1]
        if not script.is_file():
            return f'no {words[1]}'
        flags = [w.split('=')[0] for w in words[2:] if w.startswith('--')]
        known = _options(script) | set(re.findall(r"'(--[a-z0-9-]+)'", script.read_text()))
        bad = [f for f in flags if f not in known | {'--help'}]
        return f'{words[1]} has no {bad}' if bad else None
    if words[:3] == ['ros2', 'run', 'tractor_trailer_ros']:
        setup = (ROOT / 'setup.py').read_text()
        if f"'{words[3]} = " not in setup:
            return f'no executable {words[3]}'
        app = f'tractor_trailer_ros.apps.{words[3]}'
        return _app_flags(app, words[4:]) if importlib.util.find_spec(app) else None
    if words[:3] == ['ros2', 'launch', 'tractor_trailer_ros']:
        launch = ROOT / 'launch' / words[3]
        if not launch.is_file():
            return f'no launch/{words[3]}'
        text = launch.read_text()
        declared = set(re.findall(r"DeclareLaunchArgument\(\s*'([a-z_]+)'", text))
        declared |= {a for a, _ in re.findall(r"\('([a-z_]+)', '([a-z_/]+)'\)", text)}
        bad = [w.split(':=')[0] for w in words[4:] if ':=' in w
               and w.split(':=')[0] not in declared]
        return f'{words[3]} declares no {bad}' if bad else None
    return None  # (another package's command: not ours to check)


def test_readme_is_short_and_gives_the_two_commands_first():
    lines = (ROOT / 'README.md').read_text().splitlines()
    assert len(lines) <= 200
    first = '\n'.join(lines[:30])
    assert 'bash scripts/main.sh' in first and 'bash scripts/test.sh' in first


@pytest.mark.parametrize('page', PAGES, ids=lambda p: p.name)
def test_every_command_of_the_page_names_what_exists(page):
    cmds = list(_commands(page.read_text()))
    problems = [f'{c!r}: {why}' for c in cmds if (why := _check(c))]
    assert not problems, problems


@pytest.mark.parametrize('page', PAGES, ids=lambda p: p.name)
def test_links_resolve_and_only_history_and_benchmarks_are_dated(page):
    text = page.read_text()
    for target in re.findall(r'\]\(([^)#]+)\)', text):
        if not target.startswith('http'):
            assert (page.parent / target).exists(), f'{page.name}: broken link {target}'
    if page.name not in DATED:
        dated = re.findall(r'.{0,40}(?:\bsession\b|20\d\d-\d\d-\d\d).{0,40}', text)
        assert not dated, f'{page.name}: run-by-run narrative belongs in doc/history.md: {dated}'


def test_the_parameters_page_is_the_schema():
    text = (ROOT / 'doc' / 'parameters.md').read_text()
    assert markdown_table() in text, 'doc/parameters.md: regenerate its table from the schema'


def test_the_command_checker_catches_what_does_not_exist():
    assert _check('python bench/nowhere.py')
    assert _check('python bench/robustness.py --no-such-flag')
    assert _check('ros2 launch tractor_trailer_ros sim.launch.py nope:=1')
    assert _check('ros2 run tractor_trailer_ros teleport')
    assert _check('python -m tractor_trailer_ros.apps.nothing')
    assert _check('ros2 launch tractor_trailer_ros sim.launch.py namespace:=agv1') is None


def test_the_robustness_benchmark_builds_every_plant_of_its_grid(tmp_path):
    """The benchmark reads the presets' sections itself: renaming them broke it once."""
    import sys
    from tractor_trailer_ros.config_file import load_layers
    sys.path.insert(0, str(ROOT / 'bench'))
    try:
        import robustness
    finally:
        sys.path.pop(0)
    for plant in robustness.PLANTS:
        files = robustness.plant_files(plant, str(tmp_path))
        values = load_layers(files, 'plant_simulator')
        assert values.get('odom_delay', 0.0) >= 0.0
    lag = load_layers(robustness.plant_files('lag', str(tmp_path)), 'plant_simulator')
    assert lag['drive_lag'] == 0.05 and lag.get('odom_delay', 0.0) == 0.0
