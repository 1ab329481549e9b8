"""Find planner plugins through the 'eco_planner.planners' entry-point group and load one.

A plugin that fails to import (or has the wrong API version) is logged and skipped, so one
broken third-party plugin does not take the planner down; asking for it by name then fails
with the list of the ones that do load.
"""
from __future__ import annotations

import logging
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from eco_planner_pkg.plugin_api import PLANNER_API_VERSION, PlannerPlugin

GROUP = 'eco_planner.planners'

_log = logging.getLogger(__name__)


class UnknownPlannerError(LookupError):
    """The requested planner is not among the loadable plugins."""

    def __init__(self, name: str, available: list[str]):
        super().__init__(f'unknown planner {name!r}; available planners: '
                         f'{", ".join(available) if available else "(none)"}')
        self.name = name
        self.available = available


def available_planners() -> dict[str, EntryPoint]:
    """Every entry point registered in the group, by name (not yet imported)."""
    return {ep.name: ep for ep in entry_points(group=GROUP)}


def _warn(logger, text: str) -> None:
    if logger is None:
        _log.warning(text)
    elif hasattr(logger, 'warning'):
        logger.warning(text)
    else:
        logger.warn(text)


def load_plugin_class(ep: EntryPoint, logger=None) -> type[PlannerPlugin] | None:
    """Import one entry point; None (with a logged reason) when it is unusable."""
    try:
        cls = ep.load()
    except Exception as err:  # any import-time failure of a plugin must not stop the node
        _warn(logger, f'planner plugin {ep.name!r} ({ep.value}) failed to import and is '
                      f'skipped: {type(err).__name__}: {err}')
        return None
    if not (isinstance(cls, type) and issubclass(cls, PlannerPlugin)):
        _warn(logger, f'planner plugin {ep.name!r} ({ep.value}) is not a PlannerPlugin; skipped')
        return None
    if getattr(cls, 'api_version', None) != PLANNER_API_VERSION:
        _warn(logger, f'planner plugin {ep.name!r} has API version {cls.api_version}, '
                      f'expected {PLANNER_API_VERSION}; skipped')
        return None
    return cls


def loadable_planners(logger=None) -> dict[str, type[PlannerPlugin]]:
    """The plugin classes that import cleanly, by name; broken ones are logged and skipped."""
    out = {}
    for name, ep in sorted(available_planners().items()):
        cls = load_plugin_class(ep, logger)
        if cls is not None:
            out[name] = cls
    return out


def planner_class(name: str, logger=None) -> type[PlannerPlugin]:
    eps = available_planners()
    cls = load_plugin_class(eps[name], logger) if name in eps else None
    if cls is None:
        raise UnknownPlannerError(name, sorted(loadable_planners(logger)))
    return cls


def load_planner(name: str, params: dict[str, Any] | None = None,
                 logger=None) -> PlannerPlugin:
    """Instantiate and configure the named planner; UnknownPlannerError lists the others."""
    plugin = planner_class(name, logger)()
    plugin.configure(dict(params or {}))
    return plugin
