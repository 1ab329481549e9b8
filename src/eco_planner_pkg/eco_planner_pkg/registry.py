"""Find planner plugins through the 'eco_planner.planners' entry-point group and load one.

A plugin that fails to import (or has the wrong API version) is logged and skipped, so one
broken third-party plugin does not take the planner down; asking for it by name then fails
with the list of the ones that do load.
"""
from __future__ import annotations

from importlib.metadata import EntryPoint
from typing import Any

from eco_common.plugins import PluginRegistry, UnknownPluginError

from eco_planner_pkg.plugin_api import PLANNER_API_VERSION, PlannerPlugin

GROUP = 'eco_planner.planners'


class UnknownPlannerError(UnknownPluginError):
    """The requested planner is not among the loadable plugins."""


REGISTRY = PluginRegistry(GROUP, PlannerPlugin, PLANNER_API_VERSION, 'planner',
                          error=UnknownPlannerError)


def available_planners() -> dict[str, EntryPoint]:
    """Every entry point registered in the group, by name (not yet imported)."""
    return REGISTRY.available()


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
