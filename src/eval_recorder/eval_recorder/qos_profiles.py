"""rclpy QoSProfile <-> rosbag2's QoS entries (eco_bag.qos_yaml), and the playback rules.

The recorder stores each publisher's offer with `profile_to_dict`. For playback
(`playback_profile`) the rules are those of `ros2 bag play`: discovery does not carry the
history, so every recorded offer says `history: unknown, depth: 0`; the publisher gets
keep-last PLAYBACK_DEPTH (RELIABLE_PLAYBACK_DEPTH for a reliable, volatile topic), the
offered reliability and durability (so /spat stays transient-local), and deadline / lifespan / liveliness only where one was set (infinite is
rclpy's 'unspecified').
"""
from __future__ import annotations

from eco_bag.qos_yaml import QOS_KEYS, QosYamlError, duration_dict, duration_ns, load_override_file
from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

_HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                4: 'best_available'}
_DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
               4: 'best_available'}
_LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
               5: 'best_available'}

# rmw_qos_profile_default.depth: the history rosbag2 gives a playback publisher, since
# discovery does not carry the original history (recorded as 'unknown', depth 0).
PLAYBACK_DEPTH = 10
# A reliable keep-last writer overwrites its oldest sample once the history is full, acked
# or not: with 10, a recorder that is not scheduled for 100 ms of a 100 Hz replay lost
# reliable messages (1,098 of 1,134 /control/status recorded back under load). A volatile
# topic's history is never handed to late joiners, so a deep one only costs memory; a
# transient-local one (/spat) keeps rosbag2's 10, which is what a late joiner gets.
RELIABLE_PLAYBACK_DEPTH = 1000
_DURATION_KEYS = ('deadline', 'lifespan', 'liveliness_lease_duration')
# The policies that decide whether a publisher and a subscription match (history and
# lifespan do not): offers that differ in one of them cannot be merged into one offer.
_COMPATIBILITY = ('reliability', 'durability', 'deadline', 'liveliness',
                  'liveliness_lease_duration')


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


def _policy(enum, key: str, value, where: str):
    """A policy from its Jazzy name ('best_effort') or its pre-Jazzy integer (2)."""
    if isinstance(value, bool):
        raise QosYamlError(f'{where}: {key} must be a policy name, not {value!r}')
    try:
        policy = enum(value) if isinstance(value, int) else enum[str(value).upper()]
    except (KeyError, ValueError):
        names = ', '.join(m.name.lower() for m in enum)
        raise QosYamlError(f'{where}: {key} {value!r} is not one of {names}') from None
    # 'unknown' is what discovery reports when it cannot tell: let the middleware choose.
    return enum.SYSTEM_DEFAULT if policy.name == 'UNKNOWN' else policy


def dict_to_profile(entry: dict, where: str = 'QoS profile') -> QoSProfile:
    """One offered_qos_profiles (or override) entry as an rclpy QoSProfile.

    Missing keys keep rclpy's defaults (an override file may give only some policies);
    an unknown history, or none, is keep-last PLAYBACK_DEPTH; 'unknown' policies become
    system_default and infinite durations 'unspecified', so the result is always a
    profile rmw accepts.
    """
    if not isinstance(entry, dict):
        raise QosYamlError(f'{where}: expected a mapping of QoS policies, got {entry!r}')
    unknown = sorted(set(entry) - set(QOS_KEYS))
    if unknown:
        raise QosYamlError(f'{where}: unexpected key {unknown[0]!r} (QoS keys: '
                           f'{", ".join(QOS_KEYS)})')
    kwargs = {}
    for key, enum in (('reliability', ReliabilityPolicy), ('durability', DurabilityPolicy),
                      ('liveliness', LivelinessPolicy)):
        if key in entry:
            kwargs[key] = _policy(enum, key, entry[key], where)
    for key in _DURATION_KEYS:
        if key in entry:
            kwargs[key] = Duration(nanoseconds=duration_ns(entry[key], key, where))
    if 'avoid_ros_namespace_conventions' in entry:
        kwargs['avoid_ros_namespace_conventions'] = bool(entry['avoid_ros_namespace_conventions'])
    depth = entry.get('depth', 0)
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 0:
        raise QosYamlError(f'{where}: depth must be a non-negative integer, got {depth!r}')
    history = _policy(HistoryPolicy, 'history', entry.get('history', 'unknown'), where)
    if history == HistoryPolicy.KEEP_ALL:
        return QoSProfile(history=history, **kwargs)
    if history == HistoryPolicy.KEEP_LAST and depth > 0:
        return QoSProfile(history=history, depth=depth, **kwargs)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=PLAYBACK_DEPTH, **kwargs)


def playback_profile(offers: list[dict], where: str = 'QoS profile'):
    """The profile to publish a recorded topic with, as `ros2 bag play` chooses it.

    No recorded offer: the default (reliable, volatile, keep-last RELIABLE_PLAYBACK_DEPTH).
    Offers that agree on every policy that decides matching: the first one, with keep-last
    `playback_depth` history (discovery never told us the original history). Offers that disagree: the
    default again, with the reason as the second value (None otherwise).
    """
    default = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RELIABLE_PLAYBACK_DEPTH)
    if not offers:
        return default, None
    profiles = [dict_to_profile(o, f'{where} offer {i + 1}') for i, o in enumerate(offers)]

    def key(p):
        return tuple(int(getattr(p, k).nanoseconds) if k in _DURATION_KEYS
                     else int(getattr(p, k)) for k in _COMPATIBILITY)
    if any(key(p) != key(profiles[0]) for p in profiles[1:]):
        return default, (f'{where}: the {len(profiles)} recorded publishers offered '
                         'different QoS; publishing with the default (reliable, volatile)')
    first = profiles[0]
    first.history = HistoryPolicy.KEEP_LAST
    first.depth = playback_depth(first)
    return first, None


def playback_depth(profile: QoSProfile) -> int:
    """The keep-last depth a playback publisher with this reliability and durability gets."""
    if (profile.reliability == ReliabilityPolicy.RELIABLE
            and profile.durability == DurabilityPolicy.VOLATILE):
        return RELIABLE_PLAYBACK_DEPTH
    return PLAYBACK_DEPTH


def load_overrides(path) -> dict[str, QoSProfile]:
    """A `--qos-profile-overrides-path` file (rosbag2's format): topic -> QoSProfile."""
    return {topic: dict_to_profile(entry, f'{path}: {topic}')
            for topic, entry in load_override_file(path).items()}
