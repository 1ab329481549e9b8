"""QoS profiles in rosbag2 Jazzy's (metadata v9) YAML form (ROS-free: no rclpy).

Jazzy writes policies as lower-case names ('keep_last', 'reliable', ...) and durations
as {sec, nsec}, with RMW_DURATION_INFINITE as {sec: 9223372036, nsec: 854775807}. The
channel metadata holds the list as a YAML string; metadata.yaml holds it as a list.
Reading also accepts the pre-Jazzy integer form (history: 1), as rosbag2 does.

This module is the YAML side: entries as dicts, durations, the override file's mapping.
The conversion to and from rclpy's QoSProfile (and the playback rules of `ros2 bag play`)
is `eval_recorder.qos_profiles`, beside the nodes that need rclpy.
"""
from __future__ import annotations

from pathlib import Path

import yaml


class QosYamlError(ValueError):
    """A QoS profile entry (recorded offer or override file) that cannot be used."""


QOS_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
INFINITE_NS = 9223372036854775807
# Infinity as older RMWs reported it; normalised to RMW_DURATION_INFINITE like rosbag2 does.
LEGACY_INFINITE = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)}


def duration_dict(nanoseconds: int) -> dict:
    if nanoseconds <= 0 or nanoseconds >= INFINITE_NS:
        # rclpy reports 'unset' as 0; rosbag2 stores unset and infinite alike as infinite.
        nanoseconds = INFINITE_NS
    sec, nsec = divmod(int(nanoseconds), 1_000_000_000)
    if (sec, nsec) in LEGACY_INFINITE:
        sec, nsec = divmod(INFINITE_NS, 1_000_000_000)
    return {'sec': sec, 'nsec': nsec}


def duration_ns(value, key: str, where: str) -> int:
    """{sec, nsec} in nanoseconds; infinity (and 'unset', 0) is 0, rclpy's 'unspecified'."""
    if not isinstance(value, dict) or set(value) - {'sec', 'nsec'} or 'sec' not in value \
            or 'nsec' not in value:
        raise QosYamlError(f'{where}: {key} must be {{sec: S, nsec: N}}, got {value!r}')
    try:
        sec, nsec = int(value['sec']), int(value['nsec'])
    except (TypeError, ValueError):
        raise QosYamlError(f'{where}: {key} must hold integers, got {value!r}') from None
    if sec < 0 or nsec < 0:
        raise QosYamlError(f'{where}: {key} may not be negative')
    if (sec, nsec) in LEGACY_INFINITE:
        return 0
    ns = sec * 1_000_000_000 + nsec
    return 0 if ns >= INFINITE_NS else ns


def dump_profiles(profiles: list[dict]) -> str:
    """The channel-metadata string form (a YAML sequence), keys in rosbag2's order."""
    if not profiles:
        return ''
    return yaml.safe_dump([{k: p[k] for k in QOS_KEYS} for p in profiles],
                          sort_keys=False, default_flow_style=False)


def load_profiles(text: str) -> list[dict]:
    if not text:
        return []
    try:
        loaded = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise QosYamlError(f'offered_qos_profiles is not valid YAML ({err})') from None
    if not isinstance(loaded, list):
        raise QosYamlError('offered_qos_profiles is not a YAML sequence')
    return loaded


def load_override_file(path) -> dict[str, dict]:
    """A `--qos-profile-overrides-path` file (rosbag2's format): topic -> its entry."""
    try:
        loaded = yaml.safe_load(Path(path).read_text())
    except OSError as err:
        raise QosYamlError(f'{path}: {err.strerror}') from None
    except yaml.YAMLError as err:
        raise QosYamlError(f'{path}: not valid YAML ({err})') from None
    if not isinstance(loaded, dict):
        raise QosYamlError(f'{path}: expected a mapping of topic names to QoS profiles')
    return {str(topic): entry for topic, entry in loaded.items()}
