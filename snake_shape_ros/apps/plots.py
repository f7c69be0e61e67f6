"""Figures of shape changes and of the random-trial benchmark, in the style of the paper's Figs. 4, 5, 7.

Every function writes one PNG from a :class:`snake_shape_ros.core.runlog.RunLog` (or the benchmark's
per-trial dicts) and returns its path.  Figures are drawn with matplotlib's object API on the
Agg canvas, so nothing here needs a display or touches pyplot's global state.  ROS-free.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from snake_shape_ros.core import geometry
from snake_shape_ros.core.model import SnakeModel

GROUNDED_COLOUR = 'black'
LIFTED_COLOUR = 'tab:red'
LIMIT_STYLE = {'color': 'grey', 'linestyle': '--', 'linewidth': 1.0}
TARGET_STYLE = {'linestyle': ':', 'linewidth': 1.4}
# Small enough that the figures the results page cites keep doc/results/ within 2 MB.
DPI = 80


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    return path


def _series(log) -> dict:
    """Stacked arrays of the log with the desired pose and target filled in when missing."""
    data = log.arrays()
    if len(data['t']) == 0:
        raise ValueError('the run log holds no samples')
    w = data['w']
    # Mocap logs may wrap the yaw; the plots want a continuous theta0.
    w[:, 2] = np.unwrap(w[:, 2])
    data['w_d'] = np.asarray(log.w_d, dtype=float) if log.w_d is not None else w[0].copy()
    data['target'] = None if log.target is None else np.asarray(log.target, dtype=float)
    return data


def _body_series(model: SnakeModel, data: dict) -> tuple[np.ndarray, np.ndarray]:
    """Link centres (T, n + 1, 2) [m] and link yaws (T, n + 1) [rad] of every sample."""
    return model.link_centres(data['w'], data['phi']), model.link_yaws(data['w'], data['phi'])


def _shift_times(data: dict) -> np.ndarray:
    """Return the times of the phase shifts [s]."""
    phase = data['phase']
    return data['t'][1:][phase[1:] != phase[:-1]]


def _mark_shifts(ax, shifts) -> None:
    for t in shifts:
        ax.axvline(t, color='0.85', linewidth=0.8, zorder=0)


def _joint_points(centres, theta, half_link_length: float) -> np.ndarray:
    """Head tip, yaw joints 1..n and tail end of one state, shape (n + 2, 2) [m]."""
    e = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    tip = centres[0] + half_link_length * e[0]
    joints = centres[:-1] - half_link_length * e[:-1]
    tail = centres[-1] - half_link_length * e[-1]
    return np.vstack([tip, joints, tail])


def _draw_body(ax, centres, theta, grounded, robot, colour='tab:blue', wheels=True, alpha=1.0) -> None:
    """Top view of one state: link chain, head tip, wheel pairs (filled grounded, hollow red lifted)."""
    l_half = robot.half_link_length_m
    chain = _joint_points(centres, theta, l_half)
    ax.plot(chain[:, 0], chain[:, 1], '-', color=colour, linewidth=2.2, alpha=alpha, solid_capstyle='round')
    ax.plot(chain[1:-1, 0], chain[1:-1, 1], 'o', color=colour, markersize=2.5, alpha=alpha)
    ax.plot(
        *chain[0], marker='o', markersize=7, color='tab:orange', markeredgecolor='k', alpha=alpha, zorder=5
    )
    if not wheels:
        return
    normals = geometry.lateral_axes(theta[1:])
    half = 0.5 * robot.track_m * normals
    for i in range(len(grounded)):
        ends = np.stack([centres[i + 1] + half[i], centres[i + 1] - half[i]])
        if grounded[i]:
            ax.plot(ends[:, 0], ends[:, 1], '-', color=GROUNDED_COLOUR, linewidth=0.8, alpha=alpha)
            ax.plot(ends[:, 0], ends[:, 1], 's', color=GROUNDED_COLOUR, markersize=4, alpha=alpha)
        else:
            ax.plot(ends[:, 0], ends[:, 1], ':', color=LIFTED_COLOUR, linewidth=0.8, alpha=alpha)
            ax.plot(
                ends[:, 0],
                ends[:, 1],
                's',
                markerfacecolor='none',
                markeredgecolor=LIFTED_COLOUR,
                markersize=5,
                markeredgewidth=1.2,
                alpha=alpha,
            )


def _snapshot_rows(data: dict, count: int) -> np.ndarray:
    """``count`` sample rows evenly spread in time, first and last included."""
    t = data['t']
    times = np.linspace(t[0], t[-1], max(1, count))
    return np.unique(np.clip(np.searchsorted(t, times), 0, len(t) - 1))


def _bounds(points, pad: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Square-ish limits around ``points`` (..., 2) [m] with ``pad`` [m] margin."""
    flat = points.reshape(-1, 2)
    low, high = flat.min(axis=0) - pad, flat.max(axis=0) + pad
    centre, half = 0.5 * (low + high), 0.5 * (high - low).max()
    return (centre[0] - half, centre[0] + half), (centre[1] - half, centre[1] + half)


def _draw_top_views(axes, data, robot, model, rows) -> None:
    centres, theta = _body_series(model, data)
    xlim, ylim = _bounds(centres[rows], robot.half_link_length_m + robot.track_m)
    w_d = data['w_d']
    for ax, k in zip(axes, rows, strict=False):
        _draw_body(ax, centres[k], theta[k], data['grounded'][k], robot)
        ax.plot(w_d[0], w_d[1], '+', color='tab:green', markersize=10, markeredgewidth=1.5, zorder=6)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_aspect('equal', adjustable='box')
        ax.set_title(f't = {data["t"][k]:.1f} s, phase {data["phase"][k]}', fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(True, linewidth=0.3)


def _legend_for_top_view(fig) -> None:
    handles = [
        Line2D([], [], color='tab:blue', linewidth=2.2, label='links'),
        Line2D(
            [], [], marker='o', linestyle='none', color='tab:orange', markeredgecolor='k', label='head tip'
        ),
        Line2D([], [], marker='s', linestyle='none', color=GROUNDED_COLOUR, label='grounded wheels'),
        Line2D(
            [],
            [],
            marker='s',
            linestyle='none',
            markerfacecolor='none',
            markeredgecolor=LIFTED_COLOUR,
            label='lifted wheels',
        ),
        Line2D(
            [],
            [],
            marker='+',
            linestyle='none',
            color='tab:green',
            markersize=10,
            label='desired head point (link 1 centre)',
        ),
    ]
    fig.legend(handles=handles, loc='lower center', ncol=len(handles), fontsize=8, frameon=False)


def plot_run(log, robot, path, title: str | None = None) -> Path:
    """Time responses of one shape change (like Fig. 5) and a top-view sequence (like Fig. 7(b)).

    Panels: head x0 and y0 [m], theta0 [rad] (desired dotted), d_min [m] with the collision
    threshold dashed, every phi_i [rad] with +-phi_limit dashed and the targets dotted, the tail
    joint's input u_n [rad/s], the phase, the grounded/lifted pattern of every wheel pair, then
    eight top views of the body.  Faint vertical lines mark the phase shifts.

    Parameters
    ----------
    log : RunLog
        The samples (from the simulator, the benchmark or a CSV).
    robot : RobotParams
        Geometry (``half_link_length_m``, ``track_m``), ``phi_limit_rad`` and
        ``self_collision_distance_m``.
    path : str or pathlib.Path
        PNG to write (folders are made).
    title : str, optional
        Figure title.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    data = _series(log)
    model = SnakeModel.from_params(robot)
    t, w, phi, u = data['t'], data['w'], data['phi'], data['u']
    n = phi.shape[1]
    centres, _ = _body_series(model, data)
    d_min = geometry.min_self_distance(centres)
    shifts = _shift_times(data)

    fig = _new_figure(15.0, 22.0)
    grid = fig.add_gridspec(
        6,
        4,
        height_ratios=[1, 1, 1.3, 1, 1.7, 1.7],
        hspace=0.42,
        wspace=0.32,
        left=0.06,
        right=0.98,
        top=0.95,
        bottom=0.04,
    )
    axes = {}
    names = [['x0', 'y0'], ['theta0', 'd_min'], ['phi', 'u_n'], ['phase', 'wheels']]
    for r, row in enumerate(names):
        for c, name in enumerate(row):
            axes[name] = fig.add_subplot(grid[r, 2 * c : 2 * c + 2], sharex=axes.get('x0'))

    w_d = data['w_d']
    for key, col, label in (('x0', 0, 'x0 [m]'), ('y0', 1, 'y0 [m]'), ('theta0', 2, 'θ0 [rad]')):
        ax = axes[key]
        ax.plot(t, w[:, col], color='tab:blue', label='measured')
        ax.axhline(w_d[col], color='k', label='desired', **TARGET_STYLE)
        ax.set_ylabel(label)
        err = np.abs(w[:, col] - w_d[col]).max()
        unit = 'rad' if col == 2 else 'm'
        ax.set_title(f'{label.split()[0]}: max |error| {err * 1e3:.2f} m{unit}', fontsize=10)
        # Keep a small error visible as small: never zoom tighter than +-5 mm / 5 mrad.
        span = max(1.2 * err, 5e-3)
        ax.set_ylim(w_d[col] - span, w_d[col] + span)
        ax.legend(loc='upper right', fontsize=8)

    ax = axes['d_min']
    ax.plot(t, d_min, color='tab:purple')
    ax.axhline(
        robot.self_collision_distance_m,
        label=f'collision {robot.self_collision_distance_m:.2f} m',
        **LIMIT_STYLE,
    )
    ax.set_ylabel('d_min [m]')
    ax.set_ylim(0.0, max(float(d_min.max()) * 1.1, robot.self_collision_distance_m * 1.5))
    ax.set_title(f'self-distance (|i - j| >= 3): min {d_min.min():.3f} m', fontsize=10)
    ax.legend(loc='lower right', fontsize=8)

    ax = axes['phi']
    colours = [f'C{i % 10}' for i in range(n)]
    for i in range(n):
        ax.plot(t, phi[:, i], color=colours[i], label=f'φ{i + 1}')
        if data['target'] is not None:
            ax.axhline(data['target'][i], color=colours[i], **TARGET_STYLE)
    for sign in (1.0, -1.0):
        ax.axhline(sign * robot.phi_limit_rad, **LIMIT_STYLE)
    ax.set_ylabel('φ_i [rad]')
    # Headroom above the limit for the legend.
    ax.set_ylim(-1.12 * robot.phi_limit_rad, 1.45 * robot.phi_limit_rad)
    ax.set_title(f'joint angles (limit ±{robot.phi_limit_rad:.2f} rad dashed, targets dotted)', fontsize=10)
    ax.legend(loc='upper left', fontsize=7, ncol=n, columnspacing=0.8, handlelength=1.2)

    ax = axes['u_n']
    ax.step(t, u[:, -1], where='post', color='tab:red')
    ax.set_ylabel(f'u{n} = dφ{n}/dt [rad/s]')
    step = np.abs(np.diff(u[:, -1])).max() if len(t) > 1 else 0.0
    ax.set_title(f'tail joint input (largest step {step:.3f} rad/s)', fontsize=10)

    ax = axes['phase']
    ax.step(t, data['phase'], where='post', color='k')
    ax.set_ylabel('phase (SCP joint)')
    ax.set_yticks(range(1, n + 1))
    ax.set_ylim(0.5, n + 0.5)
    ax.set_xlabel('t [s]')

    ax = axes['wheels']
    pattern = data['grounded'].T.astype(float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    ax.imshow(
        pattern,
        aspect='auto',
        interpolation='nearest',
        cmap='Greys',
        vmin=-0.3,
        vmax=1.0,
        extent=(t[0], t[-1] + dt, n + 0.5, 0.5),
    )
    ax.set_yticks(range(1, n + 1))
    ax.set_ylabel('wheel pair')
    ax.set_title('wheel pairs: dark = grounded, light = lifted', fontsize=10)
    ax.set_xlabel('t [s]')

    for name, ax in axes.items():
        ax.grid(True, linewidth=0.3)
        if name != 'wheels':
            _mark_shifts(ax, shifts)
        if name not in ('phase', 'wheels'):
            ax.tick_params(labelbottom=False)
    axes['x0'].set_xlim(t[0], t[-1])

    rows = _snapshot_rows(data, 8)
    top = [fig.add_subplot(grid[4 + k // 4, k % 4]) for k in range(len(rows))]
    _draw_top_views(top, data, robot, model, rows)
    _legend_for_top_view(fig)
    fig.suptitle(title or 'shape change', fontsize=13)
    return _save(fig, path)


def plot_top_view(log, robot, path, snapshots: int = 8) -> Path:
    """Top-view sequence of the body alone (like Fig. 7(b)), bigger than in :func:`plot_run`.

    Parameters
    ----------
    log : RunLog
        The samples.
    robot : RobotParams
        Geometry.
    path : str or pathlib.Path
        PNG to write.
    snapshots : int
        Number of snapshots, evenly spread in time from the first to the last sample.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    data = _series(log)
    model = SnakeModel.from_params(robot)
    rows = _snapshot_rows(data, snapshots)
    cols = min(4, len(rows))
    lines = math.ceil(len(rows) / cols)
    fig = _new_figure(4.0 * cols, 4.0 * lines + 0.8)
    axes = [fig.add_subplot(lines, cols, k + 1) for k in range(len(rows))]
    _draw_top_views(axes, data, robot, model, rows)
    for ax in axes:
        ax.set_xlabel('x [m]', fontsize=8)
        ax.set_ylabel('y [m]', fontsize=8)
    _legend_for_top_view(fig)
    fig.suptitle('top view of the body (head tip = orange dot)', fontsize=12)
    fig.subplots_adjust(left=0.06, right=0.98, top=0.9, bottom=0.14, wspace=0.3, hspace=0.35)
    return _save(fig, path)


def plot_shapes(shapes: dict, robot, path) -> Path:
    """Top views of the named shapes (``config/shapes.yaml``), head at the origin facing +x.

    Parameters
    ----------
    shapes : dict of str to Shape
        From :func:`snake_shape_ros.shapes.load_shapes`.
    robot : RobotParams
        Geometry.
    path : str or pathlib.Path
        PNG to write.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    model = SnakeModel.from_params(robot)
    phis = np.array([shape.angles for shape in shapes.values()])
    w = np.zeros((len(phis), 3))
    centres, theta = model.link_centres(w, phis), model.link_yaws(w, phis)
    xlim, ylim = _bounds(centres, robot.half_link_length_m + robot.track_m)
    cols = min(4, len(phis))
    lines = math.ceil(len(phis) / cols)
    fig = _new_figure(3.6 * cols, 3.8 * lines + 0.6)
    for k, shape in enumerate(shapes.values()):
        ax = fig.add_subplot(lines, cols, k + 1)
        _draw_body(ax, centres[k], theta[k], np.ones(robot.n_joints, dtype=bool), robot)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_aspect('equal', adjustable='box')
        singular = ', singular' if shape.singular else ''
        ax.set_title(f'{shape.name}\nd_min {shape.d_min_m:.3f} m{singular}', fontsize=9)
        ax.locator_params(nbins=5)
        ax.tick_params(labelsize=7)
        ax.grid(True, linewidth=0.3)
    fig.suptitle('named shapes (config/shapes.yaml): head tip = orange dot, head facing +x', fontsize=12)
    fig.subplots_adjust(left=0.05, right=0.98, top=0.92, bottom=0.04, wspace=0.3, hspace=0.4)
    return _save(fig, path)


def _trial_column(trials, key: str) -> np.ndarray:
    return np.array([float(trial.get(key, np.nan)) for trial in trials], dtype=float)


def plot_benchmark(
    trials, path, phi_limit: float = math.pi / 2, collision_distance: float = 0.18, title: str | None = None
) -> Path:
    """Summary of the random-trial benchmark (like Fig. 4): phi_max, d_min, elapsed time, head error.

    When the trials have ``phase_elapsed_s``, a third row shows the time spent in each phase.

    Parameters
    ----------
    trials : list of dict
        One dict per trial with ``success`` (bool), ``elapsed_s`` [s], ``phi_max_rad`` [rad],
        ``d_min_m`` [m] and ``head_pos_err_max_m`` [m]; missing or non-finite values are not drawn.
    path : str or pathlib.Path
        PNG to write.
    phi_limit : float
        Joint limit drawn dashed [rad].
    collision_distance : float
        Self-collision distance drawn dashed [m].
    title : str, optional
        Figure title (default: the success count and rate).

    Returns
    -------
    pathlib.Path
        The written file.
    """
    if not trials:
        raise ValueError('no trials to plot')
    success = np.array([bool(trial.get('success', False)) for trial in trials])
    index = np.arange(1, len(trials) + 1)
    phi_max = _trial_column(trials, 'phi_max_rad')
    d_min = _trial_column(trials, 'd_min_m')
    elapsed = _trial_column(trials, 'elapsed_s')
    head = _trial_column(trials, 'head_pos_err_max_m')
    fail = ~success

    phase_times = [t['phase_elapsed_s'] for t in trials if t.get('success') and t.get('phase_elapsed_s')]
    fig = _new_figure(13.0, 13.0 if phase_times else 9.0)
    grid = fig.add_gridspec(3 if phase_times else 2, 2)
    axes = np.array([[fig.add_subplot(grid[r, c]) for c in range(2)] for r in range(2)])

    def scatter(ax, values, ylabel, line, line_label):
        ax.plot(index[success], values[success], '.', color='tab:blue', markersize=4, label='success')
        if fail.any():
            ax.plot(
                index[fail],
                values[fail],
                'x',
                color='tab:red',
                markersize=7,
                markeredgewidth=1.5,
                label='failure',
            )
        ax.axhline(line, label=line_label, **LIMIT_STYLE)
        ax.set_xlabel('trial')
        ax.set_ylabel(ylabel)
        ax.grid(True, linewidth=0.3)
        ax.legend(loc='best', fontsize=8)

    finite = np.isfinite(phi_max)
    scatter(axes[0, 0], phi_max, 'φ_max [rad]', phi_limit, f'limit {phi_limit:.3f} rad')
    top = np.nanmax(phi_max) if finite.any() else np.nan
    axes[0, 0].set_ylim(0.0, 1.08 * max(phi_limit, top if finite.any() else 0.0))
    axes[0, 0].set_title(f'largest |φ_i| per trial (max {top:.3f} rad)', fontsize=10)
    scatter(axes[0, 1], d_min, 'd_min [m]', collision_distance, f'{collision_distance:.2f} m')
    axes[0, 1].set_ylim(bottom=0.0)
    low = np.nanmin(d_min) if np.isfinite(d_min).any() else np.nan
    axes[0, 1].set_title(f'smallest self-distance per trial (min {low:.3f} m)', fontsize=10)

    ax = axes[1, 0]
    ok = np.isfinite(elapsed)
    if ok.any():
        bins = np.linspace(0.0, np.nanmax(elapsed[ok]) * 1.02 + 1e-9, 30)
        ax.hist(
            [elapsed[ok & success], elapsed[ok & fail]],
            bins=bins,
            stacked=True,
            color=['tab:blue', 'tab:red'],
            label=['success', 'failure'],
        )
        ax.legend(fontsize=8)
    ax.set_xlabel('elapsed time [s]')
    ax.set_ylabel('trials')
    done = elapsed[ok & success]
    if done.size:
        ax.set_title(
            f'time to finish: success {done.min():.0f} .. {done.max():.0f} s '
            f'(median {np.median(done):.0f} s)',
            fontsize=10,
        )
    ax.grid(True, linewidth=0.3)

    ax = axes[1, 1]
    positive = np.isfinite(head) & (head > 0.0)
    if positive.any():
        bins = np.logspace(np.log10(head[positive].min()) - 0.1, np.log10(head[positive].max()) + 0.1, 30)
        ax.hist(
            [head[positive & success], head[positive & fail]],
            bins=bins,
            stacked=True,
            color=['tab:blue', 'tab:red'],
            label=['success', 'failure'],
        )
        ax.set_xscale('log')
        ax.legend(fontsize=8)
        ax.set_title(
            f'largest head position error per trial (max {head[positive].max() * 1e3:.2f} mm)', fontsize=10
        )
    ax.set_xlabel('max |(x0, y0) - (x0d, y0d)| [m]')
    ax.set_ylabel('trials')
    ax.grid(True, linewidth=0.3)

    if phase_times:
        ax = fig.add_subplot(grid[2, :])
        columns = np.asarray(phase_times, dtype=float).T
        ax.boxplot(list(columns), whis=(0, 100))
        ax.set_xticks(range(1, len(columns) + 1), [str(i) for i in range(1, len(columns) + 1)])
        ax.set_xlabel('phase (SCP joint; relief phases count to the phase they relieve)')
        ax.set_ylabel('time in phase [s]')
        medians = ', '.join(f'{np.median(c):.0f}' for c in columns)
        ax.set_title(
            f'time per phase, successful trials (whiskers min..max; medians {medians} s)', fontsize=10
        )
        ax.grid(True, linewidth=0.3)

    rate = 100.0 * success.mean()
    fig.suptitle(
        title or f'benchmark: {success.sum()} of {len(trials)} trials succeeded ({rate:.1f} %)', fontsize=13
    )
    fig.subplots_adjust(left=0.07, right=0.98, top=0.93, bottom=0.06, wspace=0.22, hspace=0.36)
    return _save(fig, path)


def plot_comparison(logs: dict, robot, path, title: str | None = None) -> Path:
    """Head errors of several runs over time (e.g. 'proposed' vs 'naive'), and their final bodies.

    Parameters
    ----------
    logs : dict of str to RunLog
        Runs by name; each is compared with its own desired head pose.
    robot : RobotParams
        Geometry.
    path : str or pathlib.Path
        PNG to write.
    title : str, optional
        Figure title.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    if not logs:
        raise ValueError('no runs to compare')
    model = SnakeModel.from_params(robot)
    fig = _new_figure(14.0, 9.0)
    grid = fig.add_gridspec(
        4, 2, width_ratios=[1.5, 1.0], hspace=0.45, wspace=0.2, left=0.07, right=0.98, top=0.92, bottom=0.07
    )
    err_axes = [fig.add_subplot(grid[k, 0]) for k in range(4)]
    top = fig.add_subplot(grid[:, 1])
    labels = ['x0 - x0d [m]', 'y0 - y0d [m]', 'θ0 - θ0d [rad]', '|head error| [m]']
    every_centre = []
    series = {name: _series(log) for name, log in logs.items()}
    t_end = max(float(data['t'][-1]) for data in series.values())
    for k, (name, data) in enumerate(series.items()):
        colour = f'C{k % 10}'
        err = data['w'] - data['w_d']
        err[:, 2] = geometry.wrap_angle(err[:, 2])
        dist = np.hypot(err[:, 0], err[:, 1])
        summary = (
            f'{name}: max |x0| {np.abs(err[:, 0]).max():.3f} m, |y0| {np.abs(err[:, 1]).max():.3f} m, '
            f'|θ0| {np.abs(err[:, 2]).max():.3f} rad'
        )
        for c in range(3):
            err_axes[c].plot(data['t'], err[:, c], color=colour, label=summary if c == 0 else name)
        err_axes[3].semilogy(data['t'], np.maximum(dist, 1e-7), color=colour, label=name)
        if data['t'][-1] < t_end:
            # A run that ended early stays where it ended: draw that as a dashed hold.
            hold = [data['t'][-1], t_end]
            for c in range(3):
                err_axes[c].plot(hold, [err[-1, c]] * 2, '--', color=colour, linewidth=1.0)
            err_axes[3].plot(hold, [max(dist[-1], 1e-7)] * 2, '--', color=colour, linewidth=1.0)
        centres, theta = _body_series(model, data)
        every_centre.append(centres[[0, -1]])
        _draw_body(
            top, centres[0], theta[0], data['grounded'][0], robot, colour='0.6', wheels=False, alpha=0.7
        )
        _draw_body(top, centres[-1], theta[-1], data['grounded'][-1], robot, colour=colour, wheels=False)
        top.plot(data['w'][:, 0], data['w'][:, 1], '-', color=colour, linewidth=0.8)
    for ax, label in zip(err_axes, labels, strict=True):
        ax.set_ylabel(label)
        ax.grid(True, linewidth=0.3)
    err_axes[0].legend(fontsize=8, loc='best')
    err_axes[3].set_xlabel('t [s] (dashed: the run has ended, the head stays)')
    err_axes[3].set_ylim(bottom=1e-6)
    xlim, ylim = _bounds(np.concatenate(every_centre), robot.half_link_length_m * 2)
    top.set_xlim(*xlim)
    top.set_ylim(*ylim)
    top.set_aspect('equal', adjustable='box')
    top.grid(True, linewidth=0.3)
    top.set_xlabel('x [m]')
    top.set_ylabel('y [m]')
    top.set_title('start (grey) and final bodies, head paths (thin)', fontsize=10)
    top.legend(
        handles=[
            Line2D([], [], color=f'C{k % 10}', linewidth=2.2, label=name) for k, name in enumerate(logs)
        ],
        fontsize=9,
        loc='best',
    )
    fig.suptitle(title or 'head error: ' + ' vs '.join(logs), fontsize=13)
    return _save(fig, path)


def build_parser():
    """Command-line options of ``python -m snake_shape_ros.apps.plots``."""
    from snake_shape_ros.apps import cli

    parser = cli.ArgumentParser(
        prog='plots',
        description='Draw the Fig. 5 / 7 / 8 style figures of every goal in a recorded bag (MCAP).',
    )
    parser.add_argument('--bag', required=True, help='the .mcap file (demo or ros2 bag record -s mcap)')
    parser.add_argument('--out', required=True, help='folder for the PNG files')
    parser.add_argument('--namespace', default='', help="the robot's namespace, when it has one")
    parser.add_argument(
        '--head-topic', help='head pose topic (default: sim/head_pose_truth when recorded, else head_pose)'
    )
    cli.add_shape_option(parser, '--target', 'target shape to draw (default: from the bag)')
    parser.add_argument('--run', type=int, help='draw only goal K (1-based; default: every goal)')
    parser.add_argument('--csv', action='store_true', help='also write each goal as a run-log CSV')
    parser.add_argument('--summary', help='also write a JSON summary of the bag and of every goal drawn')
    return parser


def goal_summary(log) -> dict:
    """Figures of one goal's run log: rows, times, head errors against w_d, final joint error."""
    data = _series(log)
    err = data['w'] - data['w_d']
    final = None if data['target'] is None else float(np.abs(data['phi'][-1] - data['target']).max())
    return {
        'rows': len(data['t']),
        't_start_s': float(data['t'][0]),
        't_end_s': float(data['t'][-1]),
        'head_pos_err_max_m': float(np.hypot(err[:, 0], err[:, 1]).max()),
        'head_yaw_err_max_rad': float(np.abs(geometry.wrap_angle(err[:, 2])).max()),
        'final_joint_err_max_rad': final,
        'phases': sorted({int(p) for p in data['phase']}),
    }


def main(args=None) -> int:
    """Draw the figures of a bag; exit 0, or 2 with a one-line reason for a bag that cannot be drawn."""
    import sys

    from snake_shape_ros import params
    from snake_shape_ros.bag.reader import read_bag

    options = build_parser().parse_args(args)
    robot = params.load_robot()
    try:
        target = options.target
        found = read_bag(options.bag, robot, namespace=options.namespace, head_topic=options.head_topic)
    except (OSError, ValueError) as exc:
        print(f'plots: {exc}', file=sys.stderr)
        return 2
    runs = list(enumerate(found.runs, start=1))
    if options.run is not None:
        runs = [(k, log) for k, log in runs if k == options.run]
        if not runs:
            print(f'plots: the bag has {len(found.runs)} goal(s), no goal {options.run}', file=sys.stderr)
            return 2
    stem = Path(options.bag).stem
    out = Path(options.out)
    print(
        f'{options.bag}: {len(found.runs)} goal(s); topics '
        + ', '.join(f'{k}={v}' for k, v in found.topics.items())
    )
    logs = {}
    for k, log in runs:
        if target is not None:
            log.target = np.asarray(target, dtype=float)
        name = f'{stem}_goal{k}'
        title = f'{stem}, goal {k} ({found.topics["head"]})'
        written = [plot_run(log, robot, out / f'{name}_time_response.png', title=title)]
        written.append(plot_top_view(log, robot, out / f'{name}_top_view.png'))
        if options.csv:
            log.write_csv(out / f'{name}_log.csv')
            written.append(out / f'{name}_log.csv')
        logs[f'goal {k}'] = log
        print(
            f'goal {k}: t {log.t[0]:.1f}..{log.t[-1]:.1f} s, {len(log.t)} rows -> '
            + ', '.join(map(str, written))
        )
    path = plot_comparison(logs, robot, out / f'{stem}_head_error.png', title=f'head error: {stem}')
    print(f'head error: {path}')
    if options.summary:
        import json

        from snake_shape_ros.tools import provenance

        summary = {
            'bag': str(options.bag),
            'bag_bytes': Path(options.bag).stat().st_size,
            'messages': sum(found.message_counts.values()),
            'message_counts': found.message_counts,
            'topics_read': found.topics,
            'goals': {name: goal_summary(log) for name, log in logs.items()},
            'provenance': provenance.collect(__spec__.name, args),
        }
        Path(options.summary).parent.mkdir(parents=True, exist_ok=True)
        Path(options.summary).write_text(json.dumps(summary, indent=1), encoding='utf-8')
        print(f'summary: {options.summary}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
