"""Find DBW profiles through the 'eco_bench.dbw_profiles' entry-point group and load one.

Mirrors the planner registry (eco_planner_pkg.registry): a profile that fails to import,
is not a `DbwProfile` or has another API version is logged and skipped; asking for an
unknown name raises `UnknownProfileError` listing the profiles that do load.

Extension hook: a lab's profile is a `DbwProfile` subclass in its own distribution with

    entry_points={'eco_bench.dbw_profiles': ['my_car = my_pkg.my_car:MyCarProfile']}

and `vehicle.dbw_profile: my_car` in the card. No file of this package changes. The
bench's own profiles (eco_dbw, pacmod3) are registered the same way in setup.py; they are
also known without package metadata (a source checkout) through BUILTIN.
"""
from __future__ import annotations

import logging
from importlib import import_module
from importlib.metadata import EntryPoint, entry_points

from dbw_can_bridge.profile_api import DBW_PROFILE_API_VERSION, DbwProfile

GROUP = 'eco_bench.dbw_profiles'
DEFAULT_PROFILE = 'eco_dbw'
BUILTIN = {
    'eco_dbw': 'dbw_can_bridge.profiles.eco_dbw:EcoDbwProfile',
    'pacmod3': 'dbw_can_bridge.profiles.pacmod3:Pacmod3Profile',
}

_log = logging.getLogger(__name__)


class UnknownProfileError(LookupError):
    """The requested DBW profile is not among the loadable ones."""

    def __init__(self, name: str, available: list[str]):
        super().__init__(f'unknown DBW profile {name!r}; available profiles: '
                         f'{", ".join(available) if available else "(none)"}')
        self.name = name
        self.available = available


def available_profiles() -> dict[str, str]:
    """Every registered profile, by name -> 'module:Class' (not yet imported)."""
    out = dict(BUILTIN)
    out.update({ep.name: ep.value for ep in entry_points(group=GROUP)})
    return out


def _load(name: str, target: str, logger=None) -> type[DbwProfile] | None:
    try:
        module, _, attr = target.partition(':')
        cls = EntryPoint(name, target, GROUP).load() if attr else import_module(module)
    except Exception as err:  # any import-time failure of a profile must not stop the node
        (logger or _log).warning(f'DBW profile {name!r} ({target}) failed to import and is '
                                 f'skipped: {type(err).__name__}: {err}')
        return None
    if not (isinstance(cls, type) and issubclass(cls, DbwProfile)):
        (logger or _log).warning(f'DBW profile {name!r} ({target}) is not a DbwProfile; '
                                 'skipped')
        return None
    if getattr(cls, 'api_version', None) != DBW_PROFILE_API_VERSION:
        (logger or _log).warning(f'DBW profile {name!r} has API version {cls.api_version}, '
                                 f'expected {DBW_PROFILE_API_VERSION}; skipped')
        return None
    return cls


def loadable_profiles(logger=None) -> dict[str, type[DbwProfile]]:
    out = {}
    for name, target in sorted(available_profiles().items()):
        cls = _load(name, target, logger)
        if cls is not None:
            out[name] = cls
    return out


def profile_class(name: str, logger=None) -> type[DbwProfile]:
    targets = available_profiles()
    cls = _load(name, targets[name], logger) if name in targets else None
    if cls is None:
        raise UnknownProfileError(name, sorted(loadable_profiles(logger)))
    return cls


def load_profile(name: str = DEFAULT_PROFILE, logger=None) -> DbwProfile:
    """The named profile, ready to use; UnknownProfileError lists the available ones."""
    return profile_class(name or DEFAULT_PROFILE, logger)()
