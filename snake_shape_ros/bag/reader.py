"""Turn a recorded bag (rosbag2 MCAP) into the :class:`~snake_shape_ros.core.runlog.RunLog` of each goal.

It reads any MCAP bag with the robot's topics: one the demo recorded, or one ``ros2 bag record
-s mcap`` recorded on the robot PC.  Messages are decoded from the bag's own ``ros2msg`` schemas
(``mcap-ros2-support``), so no ROS install is needed to read one.  Topics, by role (relative names,
looked up under ``namespace``; a unique topic ending in the name is taken too):

========================================  =========  ==========================================
topic                                     needed     gives
========================================  =========  ==========================================
``yaw_velocity_controller/commands``      yes        one row per command: its time and u
``joint_states``                          yes        phi
``sim/head_pose_truth`` or ``head_pose``  yes        w (the simulator's ground truth when there)
``shape_control/status``                  no         the goals (state ACTIVE), phase, mode and
                                                     lifted wheels; without it, one goal
``pitch_position_controller/commands``    no         lifted wheels when there is no status
========================================  =========  ==========================================

Rows follow :func:`snake_shape_ros.core.runlog.append_commands`, the demo monitor's rule: one per yaw
command at its receive time, with the head pose and joint angles *stamped* at or before it (header
stamps, which are the bag's clock in the simulation and on the robot PC; a topic whose stamps are
a median ``CLOCK_MATCH_S`` or more off its receive times is on another PC's clock, and its receive
times are used),
and phase, mode and lifted wheels from the controller's status of that period.  Without a status
topic the pitch command sent just before gives the lifted wheels.  A goal is a stretch of status
messages with state ACTIVE; its rows are the commands from its first period to the period that
ends it (whose command is the zero input at the end).  ``w_d`` is the head pose of the goal's
first row.  Times are [s] since ``time_origin`` (default: the bag's first message).  The demo
stores its goal's target in a metadata record named ``snake_shape_ros``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from snake_shape_ros.core.runlog import RunLog, append_commands, latest_index
from snake_shape_ros.ros.conversions import BadMessageError, joint_positions, planar_pose

TOPICS = {
    'yaw': 'yaw_velocity_controller/commands',
    'pitch': 'pitch_position_controller/commands',
    'joints': 'joint_states',
    'truth': 'sim/head_pose_truth',
    'mocap': 'head_pose',
    'status': 'shape_control/status',
}
STATE_ACTIVE = 1  # ShapeControlStatus.STATE_ACTIVE
DEMO_METADATA = 'snake_shape_ros'
# A header stamp this close to the receive time is on the bag's clock (else: another PC's clock).
CLOCK_MATCH_S = 2.0


@dataclass
class BagRuns:
    """The goals found in a bag and what they were read from.

    Attributes
    ----------
    runs : list of RunLog
        One per goal, in time order.
    topics : dict of str to str
        Role (``yaw``, ``joints``, ``head``, ...) to the bag topic read for it.
    metadata : dict
        The demo's metadata record (method, target, ...) when the bag has one.
    message_counts : dict of str to int
        Messages per topic of the whole bag (its summary statistics).
    """

    runs: list = field(default_factory=list)
    topics: dict = field(default_factory=dict)
    metadata: dict = field(default_factory=dict)
    message_counts: dict = field(default_factory=dict)


def _find_topic(channels: set, name: str, namespace: str) -> str | None:
    exact = '/' + '/'.join(p for p in (namespace.strip('/'), name) if p)
    if exact in channels:
        return exact
    ending = sorted(c for c in channels if c.endswith('/' + name))
    if len(ending) > 1:
        raise ValueError(f'more than one topic ends in {name}: {", ".join(ending)}; give the namespace')
    return ending[0] if ending else None


def resolve_topics(channels, namespace: str = '', head_topic: str | None = None) -> dict:
    """Map every role to a topic of the bag; raise ValueError naming what is missing."""
    channels = set(channels)
    found = {role: _find_topic(channels, name, namespace) for role, name in TOPICS.items()}
    if head_topic is not None:
        head = (
            head_topic if head_topic in channels else _find_topic(channels, head_topic.strip('/'), namespace)
        )
        if head is None:
            raise ValueError(f'the bag has no topic {head_topic}')
    else:
        head = found['truth'] or found['mocap']
    topics = {'yaw': found['yaw'], 'joints': found['joints'], 'head': head}
    missing = [
        TOPICS[role] if role != 'head' else 'head_pose' for role, topic in topics.items() if topic is None
    ]
    if missing:
        raise ValueError(f'the bag has no {", ".join(missing)} (topics: {", ".join(sorted(channels))})')
    for role in ('pitch', 'status'):
        if found[role] is not None:
            topics[role] = found[role]
    return topics


def _stamp_s(header) -> float:
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


def _on_bag_clock(stamps, received) -> np.ndarray:
    """Return a topic's sample times: header stamps on the bag's clock, else the receive times.

    Stamps whose median distance from the receive times exceeds ``CLOCK_MATCH_S`` come from
    another PC's clock (a mocap PC without time sync); their receive times are used then.
    """
    stamps, received = np.asarray(stamps, dtype=float), np.asarray(received, dtype=float)
    if len(stamps) and np.median(np.abs(stamps - received)) > CLOCK_MATCH_S:
        return received
    return stamps


def read_bag(path, robot, namespace: str = '', head_topic: str | None = None, time_origin=None) -> BagRuns:
    """Read the goals of a bag as run logs; see the module docstring.

    Parameters
    ----------
    path : str or pathlib.Path
        An ``.mcap`` file.
    robot : RobotParams
        Joint names and the pitch angles that mean lifted.
    namespace : str
        The robot's namespace, when its topics were pushed into one.
    head_topic : str, optional
        The head pose topic (default: ``sim/head_pose_truth`` when recorded, else ``head_pose``).
    time_origin : float, optional
        Time [s of the bag's clock] that becomes t = 0 (default: the bag's first message).

    Raises
    ------
    ValueError
        When a needed topic is missing or ambiguous, or no command was recorded.
    """
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        channels = {c.topic for c in summary.channels.values()} if summary else set()
        topics = resolve_topics(channels, namespace, head_topic)
        metadata = {}
        for record in reader.iter_metadata():
            if record.name == DEMO_METADATA:
                metadata = dict(record.metadata)
        role_of = {topic: role for role, topic in topics.items()}
        samples = {role: ([], [], [], []) for role in ('head', 'joints', 'yaw', 'pitch')}
        statuses = []
        for _schema, channel, message, ros in reader.iter_decoded_messages(topics=list(role_of)):
            role, log_s, sent_s = role_of[channel.topic], message.log_time * 1e-9, message.publish_time * 1e-9
            try:
                if role == 'head':
                    value, t = planar_pose(ros), _stamp_s(ros.header)
                elif role == 'joints':
                    value, t = joint_positions(ros, robot.yaw_joint_names), _stamp_s(ros.header)
                elif role == 'status':
                    lifted = np.array(ros.lifted, dtype=bool)
                    statuses.append(
                        (
                            _stamp_s(ros.header),
                            ros.state == STATE_ACTIVE,
                            ros.phase,
                            ros.mode,
                            lifted,
                            sent_s,
                        )
                    )
                    continue
                elif len(ros.data) == robot.n_joints:
                    value, t = np.array(ros.data, dtype=float), log_s
                else:
                    continue
            except BadMessageError:
                continue  # the controller drops it too
            for column, item in zip(samples[role], (t, value, sent_s, log_s), strict=True):
                column.append(item)
    if not samples['yaw'][0]:
        raise ValueError(f'{path}: no yaw command of {robot.n_joints} joints in the bag')
    if time_origin is None:
        stats = summary.statistics if summary else None
        time_origin = stats.message_start_time * 1e-9 if stats and stats.message_count else 0.0
    target = metadata.get('target_joint_angles')
    runs = _split_runs(samples, statuses, robot, time_origin)
    for run in runs:
        run.target = None if target is None else np.array(json.loads(target), dtype=float)
    counts = {}
    if summary is not None and summary.statistics is not None:
        counts = {
            summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()
        }
    return BagRuns(runs=runs, topics=topics, metadata=metadata, message_counts=counts)


def _goal_windows(statuses) -> list:
    """(start, end) stamps of every ACTIVE stretch of the status; the whole bag without status."""
    if not statuses:
        return [(-np.inf, np.inf)]
    windows, start = [], None
    for t, active, *_ in sorted(statuses, key=lambda s: s[0]):
        if active and start is None:
            start = t
        elif not active and start is not None:
            windows.append((start, t))
            start = None
    return windows + ([(start, np.inf)] if start is not None else [])


def _split_runs(samples, statuses, robot, time_origin: float) -> list:
    """One RunLog per goal: the commands from its first period to the one that ends it."""
    times, commands, sent, _received = (np.array(column) for column in samples['yaw'])
    order = np.argsort(sent, kind='stable')  # one publisher: the order it sent them in
    times, commands, sent = times[order], commands[order], sent[order]
    lifted = None
    if not statuses and samples['pitch'][0]:
        # Without status, each yaw command gets the pitch command sent just before it.
        pitch = np.array([robot.lifted_from_pitch(p) for p in samples['pitch'][1]])
        index = latest_index(np.array(samples['pitch'][2]), sent)
        lifted = np.where((index >= 0)[:, None], pitch[np.maximum(index, 0)], False)
    statuses = sorted(statuses, key=lambda s: s[5])
    periods = tuple(list(column) for column in zip(*statuses, strict=True)) if statuses else None
    head = (_on_bag_clock(samples['head'][0], samples['head'][3]), np.array(samples['head'][1]))
    joints = (_on_bag_clock(samples['joints'][0], samples['joints'][3]), np.array(samples['joints'][1]))
    if not len(head[0]) or not len(joints[0]):
        raise ValueError('the bag has no usable head pose or joint state')
    every = RunLog()
    append_commands(every, times, commands, head, joints, periods, lifted, sent)
    t = np.array(every.t)
    period = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    runs = []
    for begin, end in _goal_windows(statuses):
        # A command received just after its period's status stamp: half a period of slack.
        log = every.subset((t >= begin - 0.5 * period) & (t <= end + 0.5 * period))
        if log.t:
            log.t = [row - time_origin for row in log.t]
            log.w_d = log.w[0].copy()
            runs.append(log)
    return runs
