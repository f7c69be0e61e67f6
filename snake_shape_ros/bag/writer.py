"""A rosbag2-format MCAP file: the file format side of recording (no rclpy in here).

What ``ros2 bag info`` / ``ros2 bag play`` (rosbag2's MCAP storage plugin) and Foxglove read from
an MCAP file, and what :class:`McapBagWriter` therefore writes:

- the header profile ``ros2``;
- one schema per message type, named like ``sensor_msgs/msg/JointState``, encoding ``ros2msg``:
  the type's ``.msg`` text followed by every type it uses, each after a line of 80 ``=`` and
  ``MSG: pkg/Type`` (the concatenated form rosbag2 writes; decoders need the nested types);
- one channel per topic, message encoding ``cdr``, with the channel metadata
  ``offered_qos_profiles`` (the publishers' QoS as rosbag2's YAML, metadata version 9: policy
  names as strings, durations as sec/nsec) and ``topic_type_hash`` (``RIHS01_…``);
- the messages as the publishers serialised them (CDR bytes), ``log_time`` = receive time and
  ``publish_time`` = the DDS source timestamp (when it was sent, system clock) [ns];
- the summary with statistics, chunk and message indexes (``ros2 bag info`` reads the counts,
  start and duration from there);
- a metadata record named ``rosbag2`` with ``ROS_DISTRO`` and ``serialized_metadata`` (the bag's
  ``metadata.yaml`` content), and any extra metadata records the caller adds (the demo stores
  its goal in one named ``snake_shape_ros``).
"""

from __future__ import annotations

import importlib
import os
import threading
from collections.abc import Iterable
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

ROS_DISTRO = 'jazzy'
METADATA_VERSION = 9  # rosbag2's metadata.yaml version of Jazzy
SEPARATOR = '=' * 80
_BASIC = {
    'boolean': 'bool',
    'octet': 'byte',
    'float': 'float32',
    'double': 'float64',
    'long double': 'float64',
}


# ---------------------------------------------------------------------------- message definitions
def _message_class(namespaces, name: str):
    """Return the class of ``pkg/<ns>/Name``; action parts like ``ChangeShape_Feedback`` too."""
    module = importlib.import_module('.'.join(namespaces))
    found = getattr(module, name, None)
    if found is None and '_' in name:  # an action's Goal/Result/Feedback/FeedbackMessage
        base, part = name.split('_', 1)
        action = getattr(module, base)
        found = getattr(action, part, None) or getattr(action.Impl, part)
    return found


def _share_dirs(package: str, module_file: str) -> list[Path]:
    """Candidate ``share/<package>`` folders: the ament prefixes, then the one beside the module."""
    dirs = [
        Path(p) / 'share' / package for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p
    ]
    here = Path(module_file).resolve()
    for parent in list(here.parents)[:7]:  # <prefix>/lib/pythonX.Y/site-packages/<pkg>/msg/_x.py
        dirs.append(parent / 'share' / package)
    return [d for d in dirs if d.is_dir()]


def _idl_type(slot) -> tuple[str, object | None]:
    """Return the .msg spelling of a rosidl_parser type and, for a message, (namespaces, name)."""
    cls = type(slot).__name__
    if cls == 'BasicType':
        return _BASIC.get(slot.typename, slot.typename), None
    if cls in ('UnboundedString', 'UnboundedWString'):
        return 'string' if cls == 'UnboundedString' else 'wstring', None
    if cls in ('BoundedString', 'BoundedWString'):
        return f'{"string" if cls == "BoundedString" else "wstring"}<={slot.maximum_size}', None
    if cls == 'NamespacedType':
        return f'{slot.namespaces[0]}/{slot.name}', (tuple(slot.namespaces), slot.name)
    inner, ref = _idl_type(slot.value_type)
    if cls == 'Array':
        return f'{inner}[{slot.size}]', ref
    if cls == 'BoundedSequence':
        return f'{inner}[<={slot.maximum_size}]', ref
    return f'{inner}[]', ref  # UnboundedSequence


def _own_text(msg_class, namespaces, name: str) -> str:
    """Return the type's own definition: its .msg file where found (constants, comments), or its fields."""
    package = namespaces[0]
    module_file = importlib.import_module('.'.join(namespaces)).__file__
    if namespaces[-1] == 'msg':
        for share in _share_dirs(package, module_file):
            path = share / 'msg' / f'{name}.msg'
            if path.is_file():
                return path.read_text(encoding='utf-8').strip()
    fields = msg_class.get_fields_and_field_types()
    return '\n'.join(
        f'{_idl_type(slot)[0]} {field}' for field, slot in zip(fields, msg_class.SLOT_TYPES, strict=True)
    )


def message_definition(msg_class) -> str:
    """Return the concatenated ``ros2msg`` definition of ``msg_class`` and every type it uses.

    Parameters
    ----------
    msg_class : type
        A rosidl-generated message class (e.g. ``sensor_msgs.msg.JointState``).
    """
    module = msg_class.__module__.split('.')
    top = (tuple(module[:2]), msg_class.__name__)
    blocks, seen, queue = [], {top}, [(msg_class, *top)]
    while queue:
        cls, namespaces, name = queue.pop(0)
        text = _own_text(cls, namespaces, name)
        blocks.append(text if not blocks else f'{SEPARATOR}\nMSG: {namespaces[0]}/{name}\n{text}')
        for slot in cls.SLOT_TYPES:
            ref = _idl_type(slot)[1]
            if ref is not None and ref not in seen:
                seen.add(ref)
                queue.append((_message_class(*ref), *ref))
    return '\n'.join(blocks) + '\n'


# ---------------------------------------------------------------------------- QoS
def _duration(ns: int) -> dict:
    return {'sec': int(ns // 1_000_000_000), 'nsec': int(ns % 1_000_000_000)}


def qos_yaml(profiles: Iterable) -> str:
    """rosbag2's ``offered_qos_profiles`` string (metadata version 9) of rclpy QoSProfiles."""
    out = []
    for qos in profiles:
        out.append(
            {
                'history': qos.history.name.lower(),
                'depth': int(qos.depth),
                'reliability': qos.reliability.name.lower(),
                'durability': qos.durability.name.lower(),
                'deadline': _duration(qos.deadline.nanoseconds),
                'lifespan': _duration(qos.lifespan.nanoseconds),
                'liveliness': qos.liveliness.name.lower(),
                'liveliness_lease_duration': _duration(qos.liveliness_lease_duration.nanoseconds),
                'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
            }
        )
    return yaml.safe_dump(out, sort_keys=False) if out else ''


# ---------------------------------------------------------------------------- the file
class McapBagWriter:
    """Write one rosbag2-format MCAP file; thread-safe (callbacks write, another thread closes).

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.mcap`` file (folders are made).
    """

    def __init__(self, path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(self.path, 'wb')  # closed in close()
        self._writer = Writer(self._stream, compression=CompressionType.ZSTD)
        self._writer.start(profile='ros2', library='snake_shape_ros bag_writer')
        self._lock = threading.Lock()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._topics: dict[str, dict] = {}
        self._extra: dict[str, dict] = {}
        self._first_ns: int | None = None
        self._last_ns = 0
        self._count = 0
        self._closed = False

    @property
    def topics(self) -> list[str]:
        """Topics with a channel, in the order they were added."""
        with self._lock:
            return list(self._channels)

    def message_counts(self) -> dict[str, int]:
        """Messages written per topic."""
        with self._lock:
            return {name: info['count'] for name, info in self._topics.items()}

    def add_topic(
        self, topic: str, type_name: str, definition: str, offered_qos: str = '', type_hash: str = ''
    ):
        """Register ``topic`` of ``type_name`` (``pkg/msg/Type``) with its ros2msg definition.

        A topic already added is left as it is.
        """
        with self._lock:
            if self._closed or topic in self._channels:
                return
            schema = self._schemas.get(type_name)
            if schema is None:
                schema = self._writer.register_schema(type_name, 'ros2msg', definition.encode())
                self._schemas[type_name] = schema
            metadata = {'offered_qos_profiles': offered_qos, 'topic_type_hash': type_hash}
            self._channels[topic] = self._writer.register_channel(topic, 'cdr', schema, metadata)
            self._topics[topic] = {
                'type': type_name,
                'offered_qos_profiles': offered_qos,
                'type_description_hash': type_hash,
                'count': 0,
            }

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        """Write one serialised message received at ``log_time_ns``; ignored after close.

        ``publish_time_ns`` is when the publisher sent it (DDS source timestamp; default: the
        receive time), which is what rosbag2 stores as the MCAP publish time.
        """
        with self._lock:
            if self._closed:
                return
            sent = int(log_time_ns if publish_time_ns is None else publish_time_ns)
            self._writer.add_message(self._channels[topic], int(log_time_ns), bytes(data), sent)
            self._topics[topic]['count'] += 1
            self._count += 1
            self._first_ns = log_time_ns if self._first_ns is None else min(self._first_ns, log_time_ns)
            self._last_ns = max(self._last_ns, log_time_ns)

    def add_metadata(self, name: str, data: dict) -> None:
        """Add a metadata record (string keys and values), written when the file is closed."""
        with self._lock:
            self._extra[name] = {str(k): str(v) for k, v in data.items()}

    def _bag_metadata(self) -> dict:
        """Return the ``metadata.yaml`` content of the bag so far (rosbag2's ``BagMetadata``)."""
        start = self._first_ns or 0
        duration = self._last_ns - start if self._count else 0
        return {
            'rosbag2_bagfile_information': {
                'version': METADATA_VERSION,
                'storage_identifier': 'mcap',
                'duration': {'nanoseconds': duration},
                'starting_time': {'nanoseconds_since_epoch': start},
                'message_count': self._count,
                'topics_with_message_count': [
                    {
                        'topic_metadata': {
                            'name': name,
                            'type': info['type'],
                            'serialization_format': 'cdr',
                            'offered_qos_profiles': info['offered_qos_profiles'],
                            'type_description_hash': info['type_description_hash'],
                        },
                        'message_count': info['count'],
                    }
                    for name, info in self._topics.items()
                ],
                'compression_format': '',
                'compression_mode': '',
                'relative_file_paths': [self.path.name],
                'files': [
                    {
                        'path': self.path.name,
                        'starting_time': {'nanoseconds_since_epoch': start},
                        'duration': {'nanoseconds': duration},
                        'message_count': self._count,
                    }
                ],
                'custom_data': {},
                'ros_distro': ROS_DISTRO,
            }
        }

    def close(self) -> None:
        """Write the metadata records and the summary, and close the file (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            serialized = yaml.safe_dump(self._bag_metadata(), sort_keys=False)
            self._writer.add_metadata(
                'rosbag2', {'ROS_DISTRO': ROS_DISTRO, 'serialized_metadata': serialized}
            )
            for name, data in self._extra.items():
                self._writer.add_metadata(name, data)
            self._writer.finish()
            self._stream.close()
