"""eco_bag is ROS-free: importing every one of its modules loads no rclpy, not even through
eco_common. (tests/test_layout.py checks that no eco_bag module imports rclpy itself.)"""
from __future__ import annotations

import pkgutil
import subprocess
import sys

import eco_bag


def test_importing_every_module_loads_no_rclpy():
    modules = sorted(f'eco_bag.{m.name}' for m in pkgutil.iter_modules(eco_bag.__path__))
    assert {'eco_bag.bag_reader', 'eco_bag.mcap_bag', 'eco_bag.qos_yaml'} <= set(modules)
    code = ('import importlib, sys\n'
            f'for name in {modules!r}:\n'
            '    importlib.import_module(name)\n'
            "import eco_bag.bag_reader as r\n"
            "r._decoder(r.RawMessage('/spat', 'std_msgs/msg/String', 0, 0, b''))\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy'))\n")
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == '[]'
