"""Plugins found through a setuptools entry-point group: the one loader of the bench.

Planners (eco_planner_pkg.registry) and DBW profiles (dbw_can_bridge.profiles) are both
classes registered under an entry-point group, with a versioned base class. A plugin that
fails to import, is not a subclass of the base, has another API version or is refused by the
registry's `check` is logged and skipped, so one broken third-party plugin does not take a
node down; asking for it by name then fails with the list of the ones that do load.
"""
from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import EntryPoint, entry_points

from eco_common.formatting import did_you_mean

_log = logging.getLogger(__name__)

# Scanning the installed distributions' metadata takes ~10 ms, and a lockstep sweep builds
# a planner and three DBW codecs per run; the scan is kept per group and search path, so a
# path added later (a plugin installed into a test's tmp dir) is scanned anew.
_SCANNED: dict[tuple[str, tuple[str, ...]], tuple[EntryPoint, ...]] = {}


def _entry_points(group: str) -> tuple[EntryPoint, ...]:
    key = (group, tuple(sys.path))
    found = _SCANNED.get(key)
    if found is None:
        found = _SCANNED[key] = tuple(entry_points(group=group))
    return found


class UnknownPluginError(LookupError):
    """The requested plugin is not among the loadable ones; the message lists them."""

    def __init__(self, kind: str, name: str, available: list[str]):
        super().__init__(f'unknown {kind} {name!r}{did_you_mean(name, available)}; available '
                         f'{kind}s: {", ".join(available) if available else "(none)"}')
        self.name = name
        self.available = available


def _warn(logger, text: str) -> None:
    logger = logger or _log
    (logger.warning if hasattr(logger, 'warning') else logger.warn)(text)


@dataclass(frozen=True)
class PluginRegistry:
    group: str               # the entry-point group, e.g. 'eco_planner.planners'
    base: type               # every plugin subclasses it
    api_version: int         # and carries this class attribute `api_version`
    kind: str                # 'planner', 'DBW profile': for messages
    builtin: dict[str, str] = field(default_factory=dict)  # name -> 'module:Class' fallback
    error: type[UnknownPluginError] = UnknownPluginError
    check: Callable[[type], str | None] | None = None  # why a loaded class is unusable, or None
    compatible: tuple[int, ...] = ()  # older API versions that still load (bumped compatibly)

    def available(self) -> dict[str, EntryPoint]:
        """Every registered plugin by name, not yet imported (entry points override the
        built-in table, which lets a source checkout without metadata work)."""
        out = {name: EntryPoint(name, target, self.group)
               for name, target in self.builtin.items()}
        out.update({ep.name: ep for ep in _entry_points(self.group)})
        return out

    def load_class(self, ep: EntryPoint, logger=None) -> type | None:
        """Import one entry point; None (with a logged reason) when it is unusable."""
        try:
            cls = ep.load()
        except Exception as err:  # any import-time failure of a plugin must not stop a node
            _warn(logger, f'{self.kind} plugin {ep.name!r} ({ep.value}) failed to import and '
                          f'is skipped: {type(err).__name__}: {err}')
            return None
        if not (isinstance(cls, type) and issubclass(cls, self.base)):
            _warn(logger, f'{self.kind} plugin {ep.name!r} ({ep.value}) is not a '
                          f'{self.base.__name__}; skipped')
            return None
        version = getattr(cls, 'api_version', None)
        if version != self.api_version and version not in self.compatible:
            expected = ' or '.join(str(v) for v in (self.api_version, *self.compatible))
            _warn(logger, f'{self.kind} plugin {ep.name!r} has API version {version}, '
                          f'expected {expected}; skipped')
            return None
        problem = self.check(cls) if self.check else None
        if problem:
            _warn(logger, f'{self.kind} plugin {ep.name!r} ({ep.value}): {problem}; skipped')
            return None
        return cls

    def loadable(self, logger=None) -> dict[str, type]:
        """The plugin classes that import cleanly, by name; broken ones are logged."""
        out = {}
        for name, ep in sorted(self.available().items()):
            cls = self.load_class(ep, logger)
            if cls is not None:
                out[name] = cls
        return out

    def get(self, name: str, logger=None) -> type:
        """The named plugin class; `error` (an UnknownPluginError) lists the loadable ones."""
        eps = self.available()
        cls = self.load_class(eps[name], logger) if name in eps else None
        if cls is None:
            raise self.error(self.kind, name, sorted(self.loadable(logger)))
        return cls
