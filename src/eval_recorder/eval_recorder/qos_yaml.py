"""QoS profiles in rosbag2 Jazzy's (metadata v9) form, and back to rclpy profiles.

Jazzy writes policies as lower-case names ('keep_last', 'reliable', ...) and durations
as {sec, nsec}, with RMW_DURATION_INFINITE as {sec: 9223372036, nsec: 854775807}. The
channel metadata holds the list as a YAML string; metadata.yaml holds it as a list.
"""
from __future__ import annotations

import yaml

QOS_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
INFINITE_NS = 9223372036854775807
# Infinity as older RMWs reported it; normalised to RMW_DURATION_INFINITE like rosbag2 does.
_LEGACY_INFINITE = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)}

_HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                4: 'best_available'}
_DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
               4: 'best_available'}
_LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
               5: 'best_available'}


def duration_dict(nanoseconds: int) -> dict:
    if nanoseconds <= 0 or nanoseconds >= INFINITE_NS:
        # rclpy reports 'unset' as 0; rosbag2 stores unset and infinite alike as infinite.
        nanoseconds = INFINITE_NS
    sec, nsec = divmod(int(nanoseconds), 1_000_000_000)
    if (sec, nsec) in _LEGACY_INFINITE:
        sec, nsec = divmod(INFINITE_NS, 1_000_000_000)
    return {'sec': sec, 'nsec': nsec}


def profile_to_dict(profile) -> dict:
    """An rclpy QoSProfile as one Jazzy offered_qos_profiles entry."""
    return {
        'history': _HISTORY.get(int(profile.history), 'unknown'),
        'depth': int(profile.depth),
        'reliability': _RELIABILITY.get(int(profile.reliability), 'unknown'),
        'durability': _DURABILITY.get(int(profile.durability), 'unknown'),
        'deadline': duration_dict(profile.deadline.nanoseconds),
        'lifespan': duration_dict(profile.lifespan.nanoseconds),
        'liveliness': _LIVELINESS.get(int(profile.liveliness), 'unknown'),
        'liveliness_lease_duration': duration_dict(profile.liveliness_lease_duration.nanoseconds),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


def dump_profiles(profiles: list[dict]) -> str:
    """The channel-metadata string form (a YAML sequence), keys in rosbag2's order."""
    if not profiles:
        return ''
    return yaml.safe_dump([{k: p[k] for k in QOS_KEYS} for p in profiles],
                          sort_keys=False, default_flow_style=False)


def load_profiles(text: str) -> list[dict]:
    if not text:
        return []
    loaded = yaml.safe_load(text)
    if not isinstance(loaded, list):
        raise ValueError('offered_qos_profiles is not a YAML sequence')
    return loaded


def dict_to_profile(entry: dict):
    """One offered_qos_profiles entry back to an rclpy QoSProfile (for replay)."""
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    def policy(enum, value):
        try:
            return enum[str(value).upper()]
        except KeyError:
            return enum.SYSTEM_DEFAULT

    def duration(d):
        ns = int(d['sec']) * 1_000_000_000 + int(d['nsec'])
        return Duration(nanoseconds=0 if ns >= INFINITE_NS else ns)

    history = policy(HistoryPolicy, entry['history'])
    return QoSProfile(
        history=history,
        depth=max(1, int(entry['depth'])) if history == HistoryPolicy.KEEP_LAST else 0,
        reliability=policy(ReliabilityPolicy, entry['reliability']),
        durability=policy(DurabilityPolicy, entry['durability']),
        deadline=duration(entry['deadline']),
        lifespan=duration(entry['lifespan']),
        liveliness=policy(LivelinessPolicy, entry['liveliness']),
        liveliness_lease_duration=duration(entry['liveliness_lease_duration']),
        avoid_ros_namespace_conventions=bool(entry['avoid_ros_namespace_conventions']),
    )
