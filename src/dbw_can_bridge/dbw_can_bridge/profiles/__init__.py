"""Find DBW profiles through the 'eco_bench.dbw_profiles' entry-point group and load one.

Through eco_common.plugins.PluginRegistry, the loader the planners use too: a profile that fails to import,
is not a `DbwProfile` or has another API version is logged and skipped; asking for an
unknown name raises `UnknownProfileError` listing the profiles that do load.

Extension hook: a lab's profile is a `DbwProfile` subclass in its own distribution with

    entry_points={'eco_bench.dbw_profiles': ['my_car = my_pkg.my_car:MyCarProfile']}

and `vehicle.dbw_profile: my_car` in the card. No file of this package changes. The
bench's own profiles (eco_dbw, pacmod3) are registered the same way in setup.py; they are
also known without package metadata (a source checkout) through BUILTIN.
"""
from __future__ import annotations

from eco_common.plugins import PluginRegistry, UnknownPluginError

from dbw_can_bridge.profile_api import DBW_PROFILE_API_VERSION, DbwProfile

GROUP = 'eco_bench.dbw_profiles'
DEFAULT_PROFILE = 'eco_dbw'
BUILTIN = {
    'eco_dbw': 'dbw_can_bridge.profiles.eco_dbw:EcoDbwProfile',
    'pacmod3': 'dbw_can_bridge.profiles.pacmod3:Pacmod3Profile',
}


class UnknownProfileError(UnknownPluginError):
    """The requested DBW profile is not among the loadable ones."""


REGISTRY = PluginRegistry(GROUP, DbwProfile, DBW_PROFILE_API_VERSION, 'DBW profile',
                          builtin=BUILTIN, error=UnknownProfileError)


def available_profiles() -> dict[str, str]:
    """Every registered profile, by name -> 'module:Class' (not yet imported)."""
    return {name: ep.value for name, ep in REGISTRY.available().items()}


def loadable_profiles(logger=None) -> dict[str, type[DbwProfile]]:
    return REGISTRY.loadable(logger)


def profile_class(name: str, logger=None) -> type[DbwProfile]:
    return REGISTRY.get(name, logger)


def load_profile(name: str = DEFAULT_PROFILE, logger=None) -> DbwProfile:
    """The named profile, ready to use; UnknownProfileError lists the available ones."""
    return profile_class(name or DEFAULT_PROFILE, logger)()
