"""Find planner plugins through the 'eco_planner.planners' entry-point group and load one.

A plugin that fails to import, has the wrong API version or parameters the node cannot
declare (plugin_api.parameter_problem) is logged and skipped, so one
broken third-party plugin does not take the planner down; asking for it by name then fails
with the list of the ones that do load.
"""
from __future__ import annotations

from collections.abc import Mapping
from importlib.metadata import EntryPoint
from typing import Any

from eco_common.formatting import did_you_mean
from eco_common.plugins import PluginRegistry, UnknownPluginError

from eco_planner_pkg.plugin_api import (
    PLANNER_API_COMPATIBLE,
    PLANNER_API_VERSION,
    PlannerPlugin,
    parameter_problem,
)

GROUP = 'eco_planner.planners'


class UnknownPlannerError(UnknownPluginError):
    """The requested planner is not among the loadable plugins."""


REGISTRY = PluginRegistry(GROUP, PlannerPlugin, PLANNER_API_VERSION, 'planner',
                          error=UnknownPlannerError, check=parameter_problem,
                          compatible=PLANNER_API_COMPATIBLE)


def available_planners() -> dict[str, EntryPoint]:
    """Every entry point registered in the group, by name (not yet imported)."""
    return REGISTRY.available()


def shipped_planners() -> dict[str, EntryPoint]:
    """The planners this package registers itself (config/planner.yaml holds their
    parameters); third-party plugins' entry points are left out."""
    return {name: ep for name, ep in available_planners().items()
            if ep.module.split('.')[0] == __name__.split('.')[0]}


def load_plugin_class(ep: EntryPoint, logger=None) -> type[PlannerPlugin] | None:
    """Import one entry point; None (with a logged reason) when it is unusable."""
    return REGISTRY.load_class(ep, logger)


def loadable_planners(logger=None) -> dict[str, type[PlannerPlugin]]:
    """The plugin classes that import cleanly, by name; broken ones are logged and skipped."""
    return REGISTRY.loadable(logger)


def planner_class(name: str, logger=None) -> type[PlannerPlugin]:
    return REGISTRY.get(name, logger)


def load_planner(name: str, params: dict[str, Any] | None = None,
                 logger=None) -> PlannerPlugin:
    """Instantiate and configure the named planner; UnknownPlannerError lists the others."""
    plugin = planner_class(name, logger)()
    plugin.configure(dict(params or {}))
    return plugin


def plugin_params_checked(name: str, values: Mapping[str, Any], path: str,
                          problems: list[str]) -> dict[str, Any]:
    """A card's table of one plugin's own parameters, each as the plugin declares it.

    Unknown names (with a suggestion), wrong types and out-of-range values are added to
    `problems` as one line each, '<path>.<key> …'; an unknown plugin is one line too. What
    is valid is returned, typed (an integer given for a number becomes a float)."""
    try:
        cls = planner_class(name)
    except UnknownPlannerError as err:
        problems.append(f'{path}: {err}')
        return {}
    specs = {spec.name: spec for spec in cls.parameters}
    typed: dict[str, Any] = {}
    for key, value in values.items():
        spec = specs.get(key)
        if spec is None:
            known = ', '.join(sorted(specs)) or '(none)'
            problems.append(f'{path}.{key}: not a parameter of planner {name!r}'
                            f'{did_you_mean(key, specs)}; its parameters: {known}')
            continue
        value, problem = spec.coerce(value)
        if problem:
            problems.append(f'{path}.{key}: {problem}')
            continue
        typed[key] = value
    return typed
