"""The fuzzing corpus never crashes the receiver, and a short atheris run of tools/fuzz-v2x
finds no crash: each input through on_datagram gives a document or a named rejection."""
from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import atheris
import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[3]
FUZZ_TOOL = ROOT / 'tools' / 'fuzz-v2x'
CORPUS = Path(__file__).with_name('fuzz_corpus')
SHORT_RUN = 2000

_loader = importlib.machinery.SourceFileLoader('fuzz_v2x', str(FUZZ_TOOL))
_spec = importlib.util.spec_from_loader('fuzz_v2x', _loader)
fuzz_v2x = importlib.util.module_from_spec(_spec)
_loader.exec_module(fuzz_v2x)


def corpus_files() -> list[Path]:
    return sorted(p for p in CORPUS.iterdir() if p.is_file())


def test_corpus_holds_valid_and_broken_seeds():
    from v2x_bridge.receiver import ReceiverConfig, V2xReceiver
    names = [p.name for p in corpus_files()]
    assert len(names) >= 20
    reasons = set()
    for path in corpus_files():
        rx = V2xReceiver(ReceiverConfig(1, fuzz_v2x.STOP_LINE, group_ids=(1,)))
        reasons.add(rx.on_datagram(path.read_bytes(), fuzz_v2x.SENDER,
                                   fuzz_v2x.RECEIVE_T).reason)
    # valid messages that reach a document, and each layer's rejections
    assert {'', 'truncated', 'trailing_bytes', 'wrong_message_id',
            'intersection_status'} <= reasons


def test_the_corpus_is_what_the_tool_writes_plus_found_crashes(tmp_path):
    # the seeds are generated (tools/fuzz-v2x --write-seeds), not hand-edited; the only
    # other files are minimised crashes the fuzzer found, kept as regressions
    fuzz_v2x.write_seeds(tmp_path)
    written = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    held = {p.name: p.read_bytes() for p in corpus_files()}
    assert {name: held.get(name) for name in written} == written
    assert all(name.startswith('crash-') for name in set(held) - set(written))


@pytest.mark.parametrize('path', corpus_files(), ids=lambda p: p.name)
def test_every_corpus_input_passes_on_datagram_without_raising(path):
    data = path.read_bytes()
    harness = fuzz_v2x.Harness()
    harness.feed(data)  # both receivers; any exception fails the test
    # and every prefix and single-byte change of it too
    for cut in range(len(data)):
        harness.feed(data[:cut])
    for i in range(len(data)):
        harness.feed(data[:i] + bytes([data[i] ^ 0xff]) + data[i + 1:])


def test_a_short_atheris_run_finds_no_crash(tmp_path):
    # the run is in tools/fuzz-v2x's child process; atheris imported here too, so a venv
    # without it fails by name at collection, not in the child's output
    assert callable(atheris.Fuzz)
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(ROOT / 'src' / 'v2x_bridge'), *filter(None, [os.environ.get('PYTHONPATH')])])}
    seeds_before = corpus_files()
    done = subprocess.run([sys.executable, str(FUZZ_TOOL), f'-runs={SHORT_RUN}',
                           '--scratch', str(tmp_path), '-seed=1'],
                          capture_output=True, text=True, env=env, timeout=240, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    assert re.search(rf'^inputs run:\s+{SHORT_RUN} ', done.stdout, re.M), done.stdout
    assert re.search(r'^crashes:\s+0 ', done.stdout, re.M), done.stdout
    # the seeds were read, not written to: new inputs went to the scratch directory
    assert corpus_files() == seeds_before
    assert any((tmp_path / 'corpus').iterdir())
    assert not (tmp_path / 'crashes').exists()
