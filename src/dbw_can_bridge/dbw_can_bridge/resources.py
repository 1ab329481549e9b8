"""Find the package's data files (dbc/, config/) in a source tree or an installed share dir."""
from __future__ import annotations

from pathlib import Path

PACKAGE = 'dbw_can_bridge'


def package_file(subdir: str, name: str) -> Path:
    """The file next to the sources when running from a tree, else from the share dir.

    The source tree wins so an edited YAML or DBC takes effect without a rebuild.
    """
    source = Path(__file__).resolve().parents[1] / subdir / name
    if source.is_file():
        return source
    shared = None
    try:
        from ament_index_python.packages import get_package_share_directory
        shared = Path(get_package_share_directory(PACKAGE)) / subdir / name
    except (ImportError, LookupError, ValueError):
        pass
    if shared is not None and shared.is_file():
        return shared
    raise FileNotFoundError(f'{subdir}/{name} not found next to the sources ({source}) nor in '
                            f'the {PACKAGE} share directory; run make build PKG={PACKAGE}')
