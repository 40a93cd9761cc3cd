"""The Table-3 report as Markdown and as the JSON object shared by simulate, demo and analyze."""

import json
import math
from typing import Any, Dict, Optional

from ..core.paper_fidelity import PAPER_TABLE3


def report_dict(scenario: str, controller: str, hitch_length: float, control_rate: float,
                samples: int, errors: Dict[str, Dict[str, float]],
                extra: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
    """Build the JSON report (SI units; hitch_length in m, control_rate in Hz)."""
    out: Dict[str, Any] = {'scenario': scenario, 'controller': controller,
                           'hitch_length': hitch_length, 'control_rate': control_rate,
                           'samples': samples, 'errors': errors}
    if extra:
        out.update(extra)
    return out


def to_json(report: Dict[str, Any]) -> str:
    """One-line JSON."""
    return json.dumps(report, sort_keys=False)


def markdown_table(report: Dict[str, Any]) -> str:
    """Table 3 of this run in mm and mm/s, beside the paper's values."""
    e = report['errors']
    rows = [('x error (mm)', 'x'), ('y error (mm)', 'y'), ('v error, trailer (mm/s)', 'v'),
            ('v error, tractor (mm/s)', 'v_tractor')]
    lines = [f"Scenario `{report['scenario']}`, controller `{report['controller']}`, "
             f"d = {report['hitch_length']} m, {report['control_rate']} Hz, "
             f"{report['samples']} samples",
             '',
             '| Items | RMS | Min | Max | paper RMS | paper Min | paper Max |',
             '|---|---:|---:|---:|---:|---:|---:|']
    for label, key in rows:
        s = e[key]
        p = PAPER_TABLE3.get(key)
        paper = ([f'{p[k] * 1e3:.4g}' for k in ('rms', 'min', 'max')] if p else ['', '', ''])
        lines.append(f"| {label} | {s['rms'] * 1e3:.4g} | {s['min'] * 1e3:.3g} | "
                     f"{s['max'] * 1e3:.4g} | " + ' | '.join(paper) + ' |')
    pos = e['position']
    lines.append('')
    lines.append(f"Position error |p_K - p_r|: RMS {pos['rms'] * 1e3:.4g} mm, "
                 f"max {pos['max'] * 1e3:.4g} mm, J = integral |e|^2 dt = "
                 f"{pos['integral_sq']:.6g} m^2 s")
    joints = report.get('max_hitch_angles')
    if joints:
        lines.append('Largest hitch angle per joint: ' + ', '.join(
            f'{name} {math.degrees(value):.1f} deg' for name, value in joints.items()))
    return '\n'.join(lines)
