"""Workspace conventions: every package is a complete ament_python package, and lint is clean."""
from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.parent for p in (ROOT / 'src').glob('*/package.xml'))


def test_expected_packages_exist():
    names = {p.name for p in PACKAGES}
    assert {'spat_sim', 'eco_planner_pkg', 'eco_control_pkg', 'dbw_can_bridge',
            'eco_bag', 'eval_recorder', 'eco_eval', 'eco_bringup', 'eco_common'} <= names


@pytest.mark.parametrize('pkg', PACKAGES, ids=lambda p: p.name)
def test_package_layout(pkg: Path):
    manifest = ET.parse(pkg / 'package.xml').getroot()
    assert manifest.get('format') == '3'
    assert manifest.findtext('name') == pkg.name
    assert manifest.find('export/build_type').text == 'ament_python'
    for needed in ('setup.py', 'setup.cfg', f'resource/{pkg.name}', f'{pkg.name}/__init__.py',
                   'test'):
        assert (pkg / needed).exists(), f'{pkg.name} lacks {needed}'
    assert f'lib/{pkg.name}' in (pkg / 'setup.cfg').read_text()


def test_ruff_lint_is_clean():
    result = subprocess.run([sys.executable, '-m', 'ruff', 'check', 'src', 'tests', 'tools',
                             'conftest.py'], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
