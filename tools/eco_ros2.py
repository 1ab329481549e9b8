"""Where the tests that run the real ROS 2 tools (`ros2 launch`, launch_pytest) get them.

A system ROS 2 Jazzy (/opt/ros/jazzy, sourced by eco_env.sh: the Docker image and CI), else
the vendored upstream Jazzy sources that `make ros2-tools` installs into .ros2-tools/site.
`ros2_env()` is what a process running them needs added to its environment, or None when
neither exists (the tests then skip with NO_ROS2).
"""
from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SYSTEM_ROS = Path('/opt/ros/jazzy/setup.bash')
VENDORED = ROOT / '.ros2-tools' / 'site'
NO_ROS2 = ('no ros2 launch here: no /opt/ros/jazzy and no vendored tools; install them with '
           '`make ros2-tools` (../shared/vendor/ros2-jazzy-python) to run the launch tests')


def ros2_env() -> dict | None:
    """Environment additions under which the ROS 2 tools run, or None when there are none."""
    if SYSTEM_ROS.is_file() and os.environ.get('ROS_DISTRO') == 'jazzy':
        return {}  # eco_env.sh sourced the system ROS: its ros2 is on PATH
    if (VENDORED / 'bin' / 'ros2').is_file():
        return {'PYTHONPATH': f'{VENDORED}:{os.environ.get("PYTHONPATH", "")}',
                'PATH': f'{VENDORED / "bin"}:{os.environ["PATH"]}',
                'AMENT_PREFIX_PATH': f'{os.environ.get("AMENT_PREFIX_PATH", "")}:{VENDORED}'}
    return None
