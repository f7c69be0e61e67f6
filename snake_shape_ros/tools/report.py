"""Write the results page and the README's headline table from the artifacts under ``doc/results/``.

Usage::

    python -m snake_shape_ros.tools.report [--root DIR] [--check]

``doc/results/manifest.yaml`` lists the page's sections in order.  Each section names its
``renderer`` (a key of :data:`RENDERERS`), the JSON ``artifacts`` it reads every figure from, the
``plots`` (PNG files beside them) it embeds and, optionally, ``files`` it links (a script), a
``text`` for the reader and a ``headline`` label: a section with one becomes a row of the README's
headline table, linked to the section (at most :data:`MAX_HEADLINES`).  An artifact is a file
name, or a mapping with ``file``, an optional ``label`` (the column or row it fills) and an
optional ``command`` (used when the artifact records none).  Each section ends with the artifacts,
the command that made each (its ``provenance`` block, :mod:`snake_shape_ros.tools.provenance`),
the commit and the machine.

Writes ``doc/results.md`` (MyST Markdown for the Sphinx site; figures as ``results/<file>``) and
the block of ``README.md`` between :data:`BEGIN` and :data:`END`.  The output depends on the
files alone (no time of generation), so running it again on a clean tree changes nothing.
``--check`` writes nothing and exits 1 when either would change, or when ``doc/results/`` holds a
file the manifest does not cite.  Exit status 2 for a manifest or README that cannot be used.
"""

from __future__ import annotations

import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from snake_shape_ros.apps import cli

RESULTS_DIR = Path('doc') / 'results'
PAGE = Path('doc') / 'results.md'
README = Path('README.md')
MANIFEST = 'manifest.yaml'
BEGIN = '<!-- headline-results:begin -->'
END = '<!-- headline-results:end -->'
MAX_HEADLINES = 10
MISSING = '–'


class ReportError(Exception):
    """A manifest, artifact or README that the report cannot use; the message says which."""


@dataclass
class Artifact:
    """One JSON file of a section, read."""

    file: str
    data: dict
    label: str | None = None
    command: str | None = None

    @property
    def provenance(self) -> dict:
        """The artifact's provenance block (empty when it has none)."""
        return self.data.get('provenance') or {}


@dataclass
class Section:
    """One entry of the manifest."""

    title: str
    renderer: str
    artifacts: list[Artifact]
    plots: list[str] = field(default_factory=list)
    files: list[str] = field(default_factory=list)
    text: str = ''
    headline: str | None = None

    @property
    def anchor(self) -> str:
        """The heading's anchor: the GitHub / MyST slug of the title."""
        return slug(self.title)


def slug(title: str) -> str:
    """GitHub's and MyST's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r'[^\w\- ]', '', title.strip().lower()).replace(' ', '-')


# --- number formatting: every figure on the page goes through one of these ------------------------


def _finite(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _significant(value: float, digits: int) -> str:
    """``value`` to ``digits`` significant digits, without an exponent or trailing zeros."""
    if value == 0:
        return '0'
    decimals = max(0, digits - 1 - math.floor(math.log10(abs(value))))
    text = format(round(value, decimals), f'.{decimals}f')
    return text.rstrip('0').rstrip('.') if '.' in text else text


def num(value, fmt: str = '.3g', scale: float = 1.0, unit: str = '') -> str:
    """``value * scale`` formatted with ``fmt`` and ``unit``; a dash when absent or not finite.

    A ``.Ng`` format gives N significant digits without an exponent (1.2e+02 reads 120).
    """
    if not _finite(value):
        return MISSING
    value = value * scale
    match = re.fullmatch(r'\.(\d+)g', fmt)
    text = _significant(value, int(match.group(1))) if match else format(value, fmt)
    return text + (f' {unit}' if unit else '')


def spread(entry, fmt: str = '.3g', scale: float = 1.0, unit: str = '', keys=('min', 'median', 'max')) -> str:
    """Format the named keys of a dict as ``a / b / c unit`` (min / median / max by default)."""
    if not isinstance(entry, dict) or not any(_finite(entry.get(k)) for k in keys):
        return MISSING
    return ' / '.join(num(entry.get(k), fmt, scale) for k in keys) + (f' {unit}' if unit else '')


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    """Return a Markdown pipe table."""
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    lines += ['| ' + ' | '.join(str(cell) for cell in row) + ' |' for row in rows]
    return lines


# --- renderers: (section) -> (Markdown lines, headline figure) -------------------------------------


def _label(artifact: Artifact, default: str) -> str:
    return artifact.label or default


def _ms(entry, key: str) -> str:
    return num((entry or {}).get(key), '.3g', 1e3)


def _ratio(entry) -> str:
    entry = entry or {}
    if not (_finite(entry.get('max')) and _finite(entry.get('median')) and entry['median'] > 0):
        return MISSING
    return f'{entry["max"] / entry["median"]:.2f}×'


# Keys of an ``acceptance`` block that are totals, not guarantees.
ACCEPTANCE_TOTALS = ('accepted', 'trials', 'runs', 'total')


def _kept(value) -> str:
    """``kept/total`` of a guarantee's entry: a count, or a dict with the count and its total."""
    if isinstance(value, dict):
        kept = next((value[k] for k in ('accepted', 'kept', 'held', 'passed') if k in value), None)
        total = next((value[k] for k in ('trials', 'runs', 'total') if k in value), None)
        return MISSING if kept is None else f'{kept}/{total}' if total is not None else str(kept)
    return MISSING if value is None else str(value)


def _guarantees(block) -> dict:
    """Return the per-guarantee entries of an ``acceptance`` block (``guarantees``, or its other keys)."""
    if not isinstance(block, dict):
        return {}
    per = block.get('guarantees')
    return per if isinstance(per, dict) else {k: v for k, v in block.items() if k not in ACCEPTANCE_TOTALS}


def _acceptance_rows(artifacts: list[Artifact]) -> list[tuple[str, list[str]]]:
    """Rows of an optional ``acceptance`` block: the accepted count, then the count per guarantee.

    The block is ``{accepted: N, trials: T, guarantees: {name: n or {accepted: n, trials: t}}}``;
    without ``guarantees`` its other keys are the guarantees.  Guarantees in name order.
    """
    blocks = [a.data.get('acceptance') for a in artifacts]
    if not any(isinstance(b, dict) for b in blocks):
        return []
    rows = []
    if any(isinstance(b, dict) and 'accepted' in b for b in blocks):
        cells = []
        for a, b in zip(artifacts, blocks, strict=True):
            b = b if isinstance(b, dict) else {}
            total = b.get('trials', b.get('runs', a.data.get('trials')))
            cells.append(_kept({'accepted': b['accepted'], 'trials': total}) if 'accepted' in b else MISSING)
        rows.append(('accepted (every guarantee)', cells))
    names = sorted({name for b in blocks for name in _guarantees(b)})
    rows += [(f'accepted: {name}', [_kept(_guarantees(b).get(name)) for b in blocks]) for name in names]
    return rows


def _preview(data: dict) -> str:
    block = data.get('preview')
    if not block:
        return MISSING
    fallbacks = block.get('fallback_trials', [])
    if not fallbacks:
        return f'{block.get("trials")} trials, no fallback'
    parts = []
    for entry in fallbacks:
        runs = ', '.join(f'a_g {num(a.get("a_g"), "g")} {a.get("result")}' for a in entry.get('attempts', []))
        parts.append(f'trial {entry.get("trial")}: {runs}')
    return f'{block.get("trials")} trials; ' + '; '.join(parts)


def _agreement(data: dict) -> str:
    block = data.get('selection_agreement')
    if not block:
        return MISSING
    text = f'{num(100 * block.get("share", math.nan), ".1f")} % of {block.get("selections")}'
    if _finite(block.get('phase1_share')):
        text += (
            f' ({num(100 * block["phase1_share"], ".1f")} % of {block.get("phase1_selections")} in phase 1)'
        )
    return text


def _count(entry) -> str:
    if not isinstance(entry, dict):
        return MISSING
    return f'{entry.get("total")} in {entry.get("trials")} trials (at most {entry.get("max")} per trial)'


def _phase_medians(data: dict) -> str:
    phases = data.get('phase_elapsed_s') or []
    values = [num(p.get('median'), '.3g') for p in phases]
    return ', '.join(values) + ' s' if values else MISSING


def render_benchmark(section: Section) -> tuple[list[str], str]:
    """Section V benchmark summaries: one column per artifact, one row per figure."""
    arts = section.artifacts
    labels = [_label(a, f'n = {a.data.get("n_joints", 8)}, `{a.data.get("profile", "?")}`') for a in arts]

    def row(name, cell):
        return [name, *[cell(a.data) for a in arts]]

    def optional(key):
        return any(a.data.get(key) for a in arts)

    rows = [
        row('outcome', _outcome),
        row('deadlocks / time-outs', lambda d: f'{d.get("deadlocks")} / {d.get("timeouts")}'),
        row('joint-limit violations (samples)', lambda d: str(d.get('joint_limit_violations'))),
        row('d_min (≥ 0.18 m)', lambda d: num(d.get('d_min_m'), '.4f', unit='m')),
        row('φ_max', lambda d: num(d.get('phi_max_rad'), '.4f', unit='rad')),
        row('elapsed min / median / max', lambda d: spread(d.get('elapsed_s'), '.3g', unit='s')),
        row('time per phase (median)', _phase_medians),
        row(
            'head error max',
            lambda d: (
                f'{num(d.get("head_pos_err_max_m"), ".2g", 1e3, "mm")} / '
                f'{num(d.get("head_yaw_err_max_rad"), ".2g", 1e3, "mrad")}'
            ),
        ),
        row('final joint error max', lambda d: num(d.get('final_joint_err_max_rad'), '.2g', 1e3, 'mrad')),
        row('largest input step', lambda d: num(d.get('max_input_step_rad_s'), '.3f', unit='rad/s')),
        row(
            'largest step at a switch or phase shift',
            lambda d: num(d.get('max_switch_step_rad_s'), '.3f', unit='rad/s'),
        ),
        row('relief phases', lambda d: _count(d.get('relief_phases'))),
        row('selections without a feasible mode', lambda d: _count(d.get('infeasible_selections'))),
        row('phase-1 modes', lambda d: f'{(d.get("mode_selection_s") or {}).get("modes", MISSING):,}'),
        row(
            'phase-1 selection CPU median / p99 / max [ms]',
            lambda d: spread(d.get('mode_selection_cpu_s'), '.3g', 1e3, keys=('median', 'p99', 'max')),
        ),
        row('max / median', lambda d: _ratio(d.get('mode_selection_cpu_s'))),
    ]
    if any((a.data.get('mode_selection_work') or {}).get('count') for a in arts):
        rows.append(
            row(
                'phase-1 work median / max (evaluations)',
                lambda d: spread(d.get('mode_selection_work'), '.0f', keys=('median', 'max')),
            )
        )
    rows.append(
        row(
            'control step median / max [ms]',
            lambda d: spread(d.get('control_step_s'), '.2g', 1e3, keys=('median', 'max')),
        )
    )
    if optional('selection_agreement'):
        rows.append(row('fast choice = exhaustive (within 1 %)', _agreement))
    if optional('preview'):
        rows.append(row('goal preview', _preview))
    rows += [[name, *cells] for name, cells in _acceptance_rows(arts)]
    rows.append(row('wall time', lambda d: num(d.get('wall_s'), '.2g', 1 / 60, 'min')))
    lines = table(['', *labels], rows)
    first = arts[0].data
    if len(arts) == 1:
        headline = (
            f'{_outcome(first)}, elapsed '
            f'{spread(first.get("elapsed_s"), ".3g", unit="s")}, d_min {num(first.get("d_min_m"), ".3f")} m'
        )
    else:
        headline = '; '.join(f'{lab}: {_outcome(a.data)}' for lab, a in zip(labels, arts, strict=True))
    return lines, headline


def render_run(section: Section) -> tuple[list[str], str]:
    """One kinematic run (``simulate --summary``): its figures, one column per artifact."""
    arts = section.artifacts
    labels = [_label(a, f'`{a.data.get("profile", "?")}` profile') for a in arts]
    fields = [
        ('result', lambda d: f'{d.get("result")}: {d.get("message")}'),
        ('elapsed (simulated)', lambda d: num(d.get('elapsed_s'), '.1f', unit='s')),
        ('head position error max', lambda d: num(d.get('head_pos_err_max_m'), '.2g', 1e3, 'mm')),
        ('head yaw error max', lambda d: num(d.get('head_yaw_err_max_rad'), '.2g', 1e3, 'mrad')),
        ('final joint error max', lambda d: num(d.get('final_joint_err_max_rad'), '.2g', 1e3, 'mrad')),
        ('joint-limit violations (samples)', lambda d: str(d.get('joint_limit_violations', MISSING))),
        ('d_min', lambda d: num(d.get('d_min_m'), '.3f', unit='m')),
        ('φ_max', lambda d: num(d.get('phi_max_rad'), '.3f', unit='rad')),
        ('largest input step', lambda d: num(d.get('max_input_step_rad_s'), '.3f', unit='rad/s')),
        ('largest step at a switch', lambda d: num(d.get('max_switch_step_rad_s'), '.3f', unit='rad/s')),
    ]
    lines = table(['', *labels], [[name, *[cell(a.data) for a in arts]] for name, cell in fields])
    d = arts[0].data
    headline = (
        f'{d.get("result")} in {num(d.get("elapsed_s"), ".0f")} s, head '
        f'{num(d.get("head_pos_err_max_m"), ".2g", 1e3)} mm / '
        f'{num(d.get("head_yaw_err_max_rad"), ".2g", 1e3)} mrad'
    )
    return lines, headline


# Optional per-run figures of a robustness matrix, shown when any row has them.
ROBUSTNESS_OPTIONAL = (
    ('mode_fidelity', 'mode fidelity', '.3g', 1.0),
    ('pitch_torque_peak_nm', 'pitch torque peak [N m]', '.3g', 1.0),
)


def _meets(row: dict, targets: dict) -> bool:
    if 'meets_targets' in row:
        return bool(row['meets_targets'])
    limits = (
        ('head_pos_err_max_m', targets.get('head_m')),
        ('head_yaw_err_max_rad', targets.get('yaw_rad')),
        ('final_joint_err_max_rad', targets.get('final_joint_rad')),
    )
    return bool(row.get('success')) and all(
        _finite(row.get(key)) and (limit is None or row[key] <= limit) for key, limit in limits
    )


def _range(values, fmt: str, scale: float = 1.0) -> str:
    values = [v * scale for v in values if _finite(v)]
    if not values:
        return MISSING
    low, high = format(min(values), fmt), format(max(values), fmt)
    return low if low == high else f'{low}–{high}'


def render_robustness(section: Section) -> tuple[list[str], str]:
    """Robustness matrices: one row per (condition, pair), ranges over its repeats."""
    lines, met_all, runs_all = [], 0, 0
    for art in section.artifacts:
        data = art.data
        rows, targets = data.get('rows', []), data.get('targets', {})
        optional = [o for o in ROBUSTNESS_OPTIONAL if any(o[0] in r for r in rows)]
        groups = {}
        for r in rows:
            groups.setdefault((r.get('condition'), r.get('pair')), []).append(r)
        header = [
            'condition',
            'pair',
            'runs within the targets',
            'result',
            'elapsed [s]',
            'head [mm]',
            'yaw [rad]',
            'final joint error [rad]',
            'd_min [m]',
            'wheel slip [m]',
        ]
        header += [o[1] for o in optional]
        accepted = any('accepted' in r for r in rows)  # the acceptance judge's verdict per run
        if accepted:
            header.append('accepted')
        body = []
        for (condition, pair), mine in groups.items():
            met = sum(_meets(r, targets) for r in mine)
            results = ', '.join(sorted({str(r.get('result')) for r in mine}))
            cells = [condition, pair, f'{met}/{len(mine)}', results]
            for key, fmt, scale in (
                ('elapsed_s', '.0f', 1.0),
                ('head_pos_err_max_m', '.1f', 1e3),
                ('head_yaw_err_max_rad', '.3f', 1.0),
                ('final_joint_err_max_rad', '.3f', 1.0),
                ('d_min_m', '.3f', 1.0),
                ('wheel_slip_m', '.3f', 1.0),
            ):
                cells.append(_range([r.get(key) for r in mine], fmt, scale))
            cells += [_range([r.get(o[0]) for r in mine], o[2], o[3]) for o in optional]
            if accepted:
                cells.append(f'{sum(bool(r.get("accepted")) for r in mine)}/{len(mine)}')
            body.append(cells)
        met = sum(_meets(r, targets) for r in rows)
        met_all, runs_all = met_all + met, runs_all + len(rows)
        success = sum(bool(r.get('success')) for r in rows)
        if len(section.artifacts) > 1 or art.label:
            lines += [f'**{_label(art, art.file)}**', '']
        lines.append(
            f'{success}/{len(rows)} runs SUCCESS, {met}/{len(rows)} within the targets (head within '
            f'{num(targets.get("head_m"), "g", 1e3)} mm and {num(targets.get("yaw_rad"), "g")} rad, '
            f'final joint error ≤ {num(targets.get("final_joint_rad"), "g")} rad); '
            f'{num(data.get("wall_s"), ".2g", 1 / 60)} min '
            f'of wall time with {data.get("jobs", MISSING)} runs at a time.'
        )
        lines += ['', *table(header, body), '']
    return lines[:-1], f'{met_all}/{runs_all} runs within the targets'


def render_demo(section: Section) -> tuple[list[str], str]:
    """``make demo``'s summary: one row per method."""
    data = section.artifacts[0].data
    runs = data.get('runs') or {data.get('method', 'proposed'): data}
    body = [
        [
            f'`{name}`',
            f'{r.get("result")}: {r.get("message")}',
            num(r.get('elapsed_s'), '.1f'),
            num(r.get('head_pos_err_max_m'), '.1f', 1e3),
            num(r.get('head_yaw_err_max_rad'), '.3f'),
            num(r.get('final_joint_err_max_rad'), '.4f'),
            num(r.get('d_min_m'), '.3f'),
            num(r.get('wheel_slip_m'), '.3f'),
            num(r.get('wall_s'), '.0f'),
        ]
        for name, r in runs.items()
    ]
    header = [
        'method',
        'result',
        'elapsed [s]',
        'head [mm]',
        'yaw [rad]',
        'final joint error [rad]',
        'd_min [m]',
        'wheel slip [m]',
        'wall [s]',
    ]
    parts = [
        f'{name} head {num(r.get("head_pos_err_max_m"), ".3g", 1e3)} mm / '
        f'{num(r.get("head_yaw_err_max_rad"), ".3g")} rad'
        for name, r in runs.items()
    ]
    first = next(iter(runs.values()))
    headline = f'{first.get("result")} in {num(first.get("elapsed_s"), ".0f")} s (simulated); ' + '; '.join(
        parts
    )
    return table(header, body), headline


def render_bag(section: Section) -> tuple[list[str], str]:
    """Render a bag read back (``plots --bag --summary``): size, messages, the goals' figures."""
    data = section.artifacts[0].data
    counts = data.get('message_counts', {})
    lines = [
        f'{num(data.get("bag_bytes"), ".2g", 1e-6)} MB, {data.get("messages")} messages on '
        f'{len(counts)} topics.',
        '',
        *table(['topic', 'messages'], [[f'`{t}`', str(counts[t])] for t in sorted(counts)]),
        '',
    ]
    goals = data.get('goals', {})
    body = [
        [
            name,
            str(g.get('rows')),
            f'{num(g.get("t_start_s"), ".1f")}–{num(g.get("t_end_s"), ".1f")}',
            num(g.get('head_pos_err_max_m'), '.1f', 1e3),
            num(g.get('head_yaw_err_max_rad'), '.3f'),
            num(g.get('final_joint_err_max_rad'), '.4f'),
        ]
        for name, g in goals.items()
    ]
    lines += table(
        ['goal', 'run-log rows', 'time [s]', 'head [mm]', 'yaw [rad]', 'final joint error [rad]'], body
    )
    return lines, f'{data.get("messages")} messages, {num(data.get("bag_bytes"), ".2g", 1e-6)} MB'


def render_selection_scaling(section: Section) -> tuple[list[str], str]:
    """Phase-1 selection time of both selectors against n (``selection_scaling``)."""
    rows = section.artifacts[0].data.get('rows', [])
    body = [
        [
            str(r['n']),
            f'{r["modes"]:,}',
            f'{num(r.get("exhaustive_wall_median_s"), ".3g", 1e3)} '
            f'({num(r.get("exhaustive_cpu_median_s"), ".3g", 1e3)})',
            f'{num(r.get("fast_wall_median_s"), ".3g", 1e3)} ({num(r.get("fast_cpu_median_s"), ".3g", 1e3)})',
            num(r.get('fast_wall_max_s'), '.3g', 1e3),
            f'{r.get("fast_agrees")}/{r.get("states")}',
        ]
        for r in rows
    ]
    header = [
        'n',
        'modes in phase 1',
        'exhaustive: median wall (CPU) [ms]',
        'fast: median wall (CPU) [ms]',
        'fast: max wall [ms]',
        'fast = exhaustive',
    ]
    last = rows[-1] if rows else {}
    headline = (
        f'n = {last.get("n")}: {num(last.get("fast_cpu_median_s"), ".3g", 1e3)} ms (fast) against '
        f'{num(last.get("exhaustive_cpu_median_s"), ".3g", 1e3)} ms (exhaustive)'
    )
    return table(header, body), headline


def render_host_noise(section: Section) -> tuple[list[str], str]:
    """Render the machine's own spread of a fixed workload (``host_noise``)."""
    data = section.artifacts[0].data
    body = []
    for name in ('selection', 'loop'):
        f = data.get(name, {})
        body.append(
            [
                name,
                _ms(f, 'median'),
                _ms(f, 'p99'),
                _ms(f, 'p999'),
                _ms(f, 'max'),
                _ratio(f),
                f'{f.get("over_2x_median")} of {f.get("count")}',
            ]
        )
    header = [
        'workload',
        'median [ms]',
        'p99 [ms]',
        'p99.9 [ms]',
        'max [ms]',
        'max / median',
        'over 2× median',
    ]
    sel = data.get('selection', {})
    return table(header, body), f'max / median {_ratio(sel)} for work that never changes'


def render_jitter(section: Section) -> tuple[list[str], str]:
    """Command period statistics (``measure_jitter``), one row per artifact."""
    body = []
    for a in section.artifacts:
        d = a.data
        body.append(
            [
                _label(a, a.file),
                _ms(d, 'mean_s'),
                _ms(d, 'std_s'),
                _ms(d, 'p50_s'),
                _ms(d, 'p95_s'),
                _ms(d, 'p99_s'),
                _ms(d, 'max_s'),
                num(100 * d.get('late_over_10pct', math.nan), '.0f', unit='%'),
                num(d.get('loadavg_1min'), '.1f'),
            ]
        )
    header = [
        'run',
        'mean [ms]',
        'std [ms]',
        'p50 [ms]',
        'p95 [ms]',
        'p99 [ms]',
        'max [ms]',
        'periods > 10 % late',
        'load average',
    ]
    first = section.artifacts[0]
    headline = (
        f'p99 {_ms(first.data, "p99_s")} ms for a {_ms(first.data, "nominal_s")} ms period '
        f'({_label(first, first.file)})'
    )
    return table(header, body), headline


def render_shape_transitions(section: Section) -> tuple[list[str], str]:
    """Into and out of every named shape (``shape_transitions``): one row per run."""
    data = section.artifacts[0].data
    body = [
        [
            f'`{t.get("from")}` → `{t.get("to")}`',
            str(t.get('result')),
            num(t.get('elapsed_s'), '.0f'),
            num(t.get('head_pos_err_max_m'), '.3g', 1e3),
            num(t.get('head_yaw_err_max_rad'), '.3g', 1e3),
            num(t.get('final_joint_err_max_rad'), '.2g', 1e3),
            num(t.get('d_min_m'), '.3f'),
        ]
        for t in data.get('transitions', [])
    ]
    header = [
        'shape change',
        'result',
        'elapsed [s]',
        'head [mm]',
        'yaw [mrad]',
        'final joint error [mrad]',
        'd_min [m]',
    ]
    lines = [
        f'{data.get("successes")}/{data.get("runs")} SUCCESS, `{data.get("profile")}` profile.',
        '',
        *table(header, body),
    ]
    return lines, f'{data.get("successes")}/{data.get("runs")} SUCCESS'


def render_switch_kick(section: Section) -> tuple[list[str], str]:
    """One switch at rest on the plant (``tools/switch_kick``): one row per clearance and spread weight."""
    data = section.artifacts[0].data
    body = []
    for r in data.get('rows', []):
        switches = r.get('switches', [])
        ran = bool(switches)
        body.append(
            [
                num(r.get('clearance_m'), 'g', 1e3),
                num(r.get('spread_weight'), 'g'),
                'yes' if ran else 'no: ' + '; '.join(x for x in r.get('reasons', []) if x),
                num(r.get('pitch_move_rad'), '.3f'),
                _range([s.get('head_m') for s in switches], '.1f', 1e3) if ran else MISSING,
                _range([abs(s.get('head_yaw_rad', math.nan)) for s in switches], '.3f') if ran else MISSING,
            ]
        )
    header = [
        'clearance [mm]',
        'spread weight',
        'both postures feasible',
        'largest pitch move [rad]',
        'head per switch [mm]',
        'head turn per switch [rad]',
    ]
    modes = ' ↔ '.join(f'`{m}`' for m in data.get('modes', []))
    settings = len(data.get('rows', []))
    lines = [f'{modes}, `{data.get("realism")}` realism, {settings} settings.', '', *table(header, body)]
    return lines, ''


def render_head_tradeoff(section: Section) -> tuple[list[str], str]:
    """Head against final shape on the plant (``tools/head_tradeoff``): a table per artifact (pair)."""
    lines = []
    for artifact in section.artifacts:
        lines += [*([''] if lines else []), *_head_tradeoff_table(artifact.data)]
    return lines, ''


def _head_tradeoff_table(data: dict) -> list[str]:
    """One ``head_tradeoff`` artifact: its settings line and a row per clearance and dead zone."""
    groups = {}
    for r in data.get('rows', []):
        key = (r.get('clearance_m'), r.get('dead_zone_m'), r.get('dead_zone_rad'))
        groups.setdefault(key, []).append(r)
    body = []
    for (clearance, zone_m, zone_rad), mine in groups.items():
        off = _finite(zone_m) and zone_m >= 1.0
        body.append(
            [
                num(clearance, 'g', 1e3),
                'no head feedback' if off else f'{num(zone_m, "g", 1e3)} mm / {num(zone_rad, "g")} rad',
                f'{sum(bool(r.get("meets_targets")) for r in mine)}/{len(mine)}',
                ', '.join(sorted({str(r.get('result')) for r in mine})),
                _range([r.get('head_pos_err_max_m') for r in mine], '.1f', 1e3),
                _range([r.get('head_yaw_err_max_rad') for r in mine], '.3f'),
                _range([r.get('final_joint_err_max_rad') for r in mine], '.3f'),
                _range([r.get('elapsed_s') for r in mine], '.0f'),
            ]
        )
    header = [
        'clearance [mm]',
        'head dead zone',
        'runs within the targets',
        'result',
        'head [mm]',
        'yaw [rad]',
        'final joint error [rad]',
        'elapsed [s]',
    ]
    targets = data.get('targets', {})
    seeds = sorted({r.get('seed') for r in data.get('rows', [])})
    head = f'{num(targets.get("head_m"), "g", 1e3)} mm / {num(targets.get("yaw_rad"), "g")} rad'
    final = num(targets.get('final_joint_rad'), 'g')
    return [
        f'`{data.get("pair")}`, `{data.get("realism")}` realism, `{data.get("profile")}` profile, mocap '
        f'seeds {", ".join(str(v) for v in seeds)}; targets: head {head}, final joint error {final} rad.',
        '',
        *table(header, body),
    ]


def render_selection_agreement(section: Section) -> tuple[list[str], str]:
    """Render the profile's selector against the exhaustive one on phase-1 states (``selection_agreement``).

    One row for the profile's settings, then one per variant compared on the same states.
    """
    data = section.artifacts[0].data
    states = data.get('states')

    def percent(value, fmt):
        return num(value, fmt, 100.0)

    def cells(name, block):
        excess = block.get('cost_excess') or {}
        return [
            name,
            f'{block.get("agree")}/{states} ({percent(block.get("share"), ".1f")} %)',
            f'{block.get("same_mode")}/{states}',
            f'{percent(excess.get("median"), ".2g")} / {percent(excess.get("max"), ".2g")}',
            num(block.get('fast_cpu_s_median'), '.3g', 1e3),
        ]

    own = f'`{data.get("profile")}`: keep {data.get("selection_keep")}, budget {data.get("selection_budget")}'
    rows = [cells(own, data)]
    rows += [cells(', '.join(f'`{o}`' for o in v.get('overrides', [])), v) for v in data.get('variants', [])]
    header = [
        'selector',
        f'same mode or within {percent(data.get("tolerance"), "g")} % of its cost',
        'same mode',
        'cost above the exhaustive one, median / max [%]',
        'CPU median [ms]',
    ]
    lines = [
        f'n = {data.get("n")}: {states} phase-1 states of {data.get("trials")} trials; the '
        f'exhaustive selection took {num(data.get("exhaustive_cpu_s_median"), ".3g", 1e3)} ms CPU (median).',
        '',
        *table(header, rows),
    ]
    headline = f'n = {data.get("n")}: {percent(data.get("share"), ".1f")} % of {states} phase-1 states'
    return lines, headline


#: renderer name (the manifest's ``renderer``) -> function(section) -> (Markdown lines, headline figure)
RENDERERS = {
    'benchmark': render_benchmark,
    'selection_agreement': render_selection_agreement,
    'run': render_run,
    'robustness': render_robustness,
    'demo': render_demo,
    'bag': render_bag,
    'selection_scaling': render_selection_scaling,
    'host_noise': render_host_noise,
    'jitter': render_jitter,
    'shape_transitions': render_shape_transitions,
    'switch_kick': render_switch_kick,
    'head_tradeoff': render_head_tradeoff,
}


# --- the page -------------------------------------------------------------------------------------


def _machine(prov: dict) -> str:
    m = prov.get('machine')
    if not prov.get('recorded') or not isinstance(m, dict):
        return 'machine not recorded'
    parts = [m.get('cpu_model') or 'CPU model unknown', f'{m.get("cores")} cores']
    if _finite(m.get('memory_bytes')):
        parts.append(f'{m["memory_bytes"] / 2**30:.0f} GiB')
    if prov.get('load_average_start'):
        parts.append(f'load average {prov["load_average_start"][0]:.1f} at the start')
    return f'`{m.get("hostname")}`: ' + ', '.join(parts)


def provenance_lines(section: Section) -> list[str]:
    """Per artifact: its link, the command that made it, the commit and the machine."""
    lines = []
    for a in section.artifacts:
        prov = a.provenance
        command = prov.get('command') or a.command
        commit = prov.get('commit')
        where = f'commit `{commit[:10]}`' if commit else 'commit unknown'
        if prov.get('dirty'):
            where += ' with local changes'
        date = (prov.get('date') or '')[:10]
        lines.append(
            f'- [`{a.file}`](results/{a.file}): `{command}`; {where}'
            + (f', {date}' if date else '')
            + f'; {_machine(prov)}.'
        )
    lines += [f'- [`{name}`](results/{name})' for name in section.files]
    return lines


def _outcome(data: dict) -> str:
    """Give the accepted trials of a benchmark summary (one from before the acceptance check says so)."""
    if isinstance(data.get('acceptance'), dict):
        return f'{data["acceptance"].get("accepted")}/{data.get("trials")} accepted'
    return f"{data.get('successes')}/{data.get('trials')} succeeded (the controller's word, not judged)"


def measured_on(section: Section) -> str:
    """Date and commit of the section's oldest artifact, so a headline measured on older code says so."""
    # by the full time stamp: two artifacts of one day are told apart by the hour
    dated = sorted(
        (a.provenance.get('date') or '', a.provenance.get('commit') or '') for a in section.artifacts
    )
    stamp, commit = dated[0] if dated else ('', '')
    date = stamp[:10]
    return f'{date or "date unknown"}, `{commit[:7]}`' if commit else (date or 'unknown')


def render_section(section: Section) -> tuple[list[str], str]:
    """Return the Markdown of one section and its headline figure."""
    body, headline = RENDERERS[section.renderer](section)
    lines = [f'## {section.title}', '']
    if section.text:
        lines += [section.text.strip(), '']
    lines += [*body, '']
    for plot in section.plots:
        lines += [f'![{section.title}: {plot}](results/{plot})', '']
    lines += ['Artifacts:', '', *provenance_lines(section), '']
    return lines, headline


def _artifact(entry, results: Path) -> Artifact:
    if isinstance(entry, str):
        entry = {'file': entry}
    if not isinstance(entry, dict) or 'file' not in entry:
        raise ReportError(f'an artifact is a file name or a mapping with "file": {entry!r}')
    path = results / entry['file']
    try:
        data = json.loads(path.read_text(encoding='utf-8'))
    except (OSError, ValueError) as exc:
        raise ReportError(f'{path}: {exc}') from exc
    command = entry.get('command')
    if not (data.get('provenance') or {}).get('command') and not command:
        raise ReportError(f'{path}: no provenance.command in the file and no command in the manifest')
    return Artifact(entry['file'], data, entry.get('label'), command)


def load_manifest(results: Path) -> tuple[dict, list[Section]]:
    """Return the page's settings and its sections, every artifact read; ReportError on a bad entry."""
    path = results / MANIFEST
    try:
        manifest = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError) as exc:
        raise ReportError(f'{path}: {exc}') from exc
    sections = []
    for entry in manifest.get('sections', []):
        unknown = set(entry) - {'title', 'renderer', 'artifacts', 'plots', 'files', 'text', 'headline'}
        if unknown or entry.get('renderer') not in RENDERERS or not entry.get('artifacts'):
            raise ReportError(
                f'{path}: section {entry.get("title")!r}: needs a title, a renderer of '
                f'{", ".join(sorted(RENDERERS))} and artifacts'
                + (f'; unknown keys {sorted(unknown)}' if unknown else '')
            )
        for name in [*entry.get('plots', []), *entry.get('files', [])]:
            if not (results / name).is_file():
                raise ReportError(f'{path}: section {entry["title"]!r}: {results / name} is missing')
        sections.append(
            Section(
                title=entry['title'],
                renderer=entry['renderer'],
                artifacts=[_artifact(a, results) for a in entry['artifacts']],
                plots=list(entry.get('plots', [])),
                files=list(entry.get('files', [])),
                text=entry.get('text', ''),
                headline=entry.get('headline'),
            )
        )
    anchors = [s.anchor for s in sections]
    if len(set(anchors)) != len(anchors):
        raise ReportError(f'{path}: two sections share an anchor: {anchors}')
    if sum(s.headline is not None for s in sections) > MAX_HEADLINES:
        raise ReportError(f'{path}: more than {MAX_HEADLINES} headline rows')
    return manifest.get('page', {}), sections


def cited(sections: list[Section]) -> set[str]:
    """Every file of ``doc/results/`` the page cites, the manifest included."""
    names = {MANIFEST}
    for s in sections:
        names.update(a.file for a in s.artifacts)
        names.update(s.plots)
        names.update(s.files)
    return names


def build(root: Path) -> tuple[str, str, list[str]]:
    """Return the page, the README's headline block (markers included) and the uncited files of ``root``."""
    results = root / RESULTS_DIR
    page, sections = load_manifest(results)
    lines = [f'# {page.get("title", "Results")}', '']
    if page.get('intro'):
        lines += [page['intro'].strip(), '']
    headlines = []
    for section in sections:
        body, figure = render_section(section)
        lines += body
        if section.headline is not None:
            link = f'[{section.headline}]({PAGE.as_posix()}#{section.anchor})'
            headlines.append([link, figure, measured_on(section)])
    text = '\n'.join(lines).rstrip('\n') + '\n'
    block = '\n'.join([BEGIN, *table(['result', 'measured', 'measured on'], headlines), END])
    uncited = sorted(p.name for p in results.iterdir() if p.is_file() and p.name not in cited(sections))
    return text, block, uncited


def replace_block(readme: str, block: str) -> str:
    """``readme`` with the text from :data:`BEGIN` to :data:`END` replaced by ``block``."""
    start, end = readme.find(BEGIN), readme.find(END)
    if start < 0 or end < start or readme.count(BEGIN) != 1 or readme.count(END) != 1:
        raise ReportError(
            f'{README}: needs exactly one "{BEGIN}" and, after it, one "{END}" line where the headline '
            'results table goes'
        )
    return readme[:start] + block + readme[end + len(END) :]


def build_parser() -> cli.ArgumentParser:
    """Command-line options."""
    parser = cli.ArgumentParser(prog='report', description=__doc__.split('\n\n')[0])
    parser.add_argument('--root', default='.', help='the repository (default: the current folder)')
    parser.add_argument(
        '--check', action='store_true', help='write nothing; exit 1 when anything would change'
    )
    return parser


def main(args=None) -> int:
    """Write (or check) the page and the README block; see the module docstring."""
    options = build_parser().parse_args(args)
    root = Path(options.root)
    try:
        page, block, uncited = build(root)
        readme_old = (root / README).read_text(encoding='utf-8')
        readme = replace_block(readme_old, block)
    except (ReportError, OSError) as exc:
        print(f'report: {exc}', file=sys.stderr)
        return 2
    page_path = root / PAGE
    page_old = page_path.read_text(encoding='utf-8') if page_path.is_file() else None
    if options.check:
        stale = [
            str(p) for p, old, new in ((PAGE, page_old, page), (README, readme_old, readme)) if old != new
        ]
        for name in stale:
            print(f'report: {name} differs from the artifacts: run make report', file=sys.stderr)
        for name in uncited:
            print(f'report: {RESULTS_DIR / name} is not cited by {RESULTS_DIR / MANIFEST}', file=sys.stderr)
        return 1 if stale or uncited else 0
    if page != page_old:
        page_path.write_text(page, encoding='utf-8')
    if readme != readme_old:
        (root / README).write_text(readme, encoding='utf-8')
    for name in uncited:
        print(f'report: {RESULTS_DIR / name} is not cited by {RESULTS_DIR / MANIFEST}', file=sys.stderr)
    print(f'report: {page_path} and the headline table of {root / README}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
