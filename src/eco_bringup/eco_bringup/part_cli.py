"""eco-run-part PART --run-dir DIR: run one part of an eco-run's node set for its lead.

The agent of parts.py, for a node set split across containers that share the run
directory: it waits for the lead's plan, starts each of its processes when the lead asks,
forwards the lead's signals, reports each exit and beats its heartbeat. It stops what it
runs, in stop order, when the lead says the run is done, when the lead falls silent, and
on SIGINT/SIGTERM (eco-run's Interrupt: later signals do not cut the ordered stop short).
It writes nothing into the run directory before the lead's plan is there, because eco-run
never starts in a run directory that is not empty.
"""
from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from eco_bringup.card import CardError, load_card
from eco_bringup.nodeset import node_set
from eco_bringup.parts import (
    HEARTBEAT_S,
    PARTS,
    SILENCE_S,
    LeadSide,
    beat,
    parts_dir,
    read_json,
    write_json,
)
from eco_bringup.run_cli import Interrupt
from eco_bringup.supervisor import Supervisor, tail

POLL_S = 0.05


def parse_args(args):
    parser = argparse.ArgumentParser(
        prog='eco-run-part', description="Run one part of an eco-run's node set, for the "
        'eco-run (started with --remote-parts) that shares the run directory.')
    parser.add_argument('part', help=f'the part: {", ".join(PARTS)}')
    parser.add_argument('--run-dir', required=True, help="the lead's run directory")
    parser.add_argument('--wait-s', type=float, default=300.0,
                        help="how long to wait for the lead's plan")
    return parser.parse_args(args)


def wait_for_plan(run_dir: Path, wait_s: float, stop: Interrupt) -> dict | None:
    deadline = time.monotonic() + wait_s
    path = parts_dir(run_dir) / 'plan.json'
    while not stop.requested and time.monotonic() < deadline:
        plan = read_json(path)
        if plan is not None:
            return plan
        time.sleep(0.2)
    return None


class Agent:
    def __init__(self, run_dir: Path, part: str, specs, stop_s: float):
        self.run_dir = run_dir
        self.part = part
        self.dir = parts_dir(run_dir)
        self.pending = list(specs)
        self.sup = Supervisor(run_dir / 'logs')
        self.stop_s = stop_s
        self.signal_offsets: dict[str, int] = {}
        self.reported: set[str] = set()
        self.lead = LeadSide(run_dir)
        self._last_beat = 0.0

    def start_requested(self) -> None:
        for spec in list(self.pending):
            if (self.dir / f'{spec.name}.start').exists():
                self.pending.remove(spec)
                try:
                    self.sup.start(spec)
                except RuntimeError as err:  # not installed: an exit the lead sees
                    write_json(self.dir / f'{spec.name}.exit', {'code': 127, 'tail': str(err)})
                    self.reported.add(spec.name)

    def forward_signals(self) -> None:
        for child in self.sup.children:
            path = self.dir / f'{child.spec.name}.signal'
            try:
                with open(path) as fh:
                    fh.seek(self.signal_offsets.get(child.spec.name, 0))
                    lines = fh.read()
                    self.signal_offsets[child.spec.name] = fh.tell()
            except OSError:
                continue
            for name in lines.split():
                if name in signal.Signals.__members__:
                    child.stopping = True
                    self.sup.signal(child, signal.Signals[name])

    def report_exits(self) -> None:
        for child in self.sup.children:
            code = child.proc.poll()
            if code is not None and child.spec.name not in self.reported:
                write_json(self.dir / f'{child.spec.name}.exit',
                           {'code': code, 'tail': tail(child.log_path)})
                self.reported.add(child.spec.name)

    def heartbeat(self) -> None:
        now = time.monotonic()
        if now - self._last_beat >= HEARTBEAT_S:
            self._last_beat = now
            beat(self.dir / f'{self.part}.alive', {'cpu_s': self.sup.sample_cpu()})

    def stop_all(self, why: str) -> None:
        if self.sup.alive():
            print(f'eco-run-part {self.part}: {why}; stopping {", ".join(self.sup.alive())}',
                  flush=True)
        self.sup.stop_all(self.stop_s)
        self.report_exits()
        self.heartbeat()

    def run(self, stop: Interrupt) -> int:
        while True:
            self.start_requested()
            self.forward_signals()
            self.report_exits()
            self.heartbeat()
            if self.lead.done():
                self.stop_all('the run is done')
                return 0
            if self.lead.silent():
                self.stop_all(f'the lead (eco-run) sent no heartbeat for {SILENCE_S:.0f} s')
                return 1
            if stop.requested:
                self.stop_all('stop requested')
                return 130
            time.sleep(POLL_S)


def main(args=None) -> int:
    opts = parse_args(sys.argv[1:] if args is None else args)
    if opts.part not in PARTS:
        print(f'eco-run-part: unknown part {opts.part}; the parts are {", ".join(PARTS)}',
              file=sys.stderr)
        return 2
    run_dir = Path(opts.run_dir)
    stop = Interrupt(f'eco-run-part {opts.part}')  # the first signal stops in order
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        print(f'eco-run-part {opts.part}: waiting for the lead in {run_dir}', flush=True)
        plan = wait_for_plan(run_dir, opts.wait_s, stop)
        if plan is None:
            print(f'eco-run-part {opts.part}: no plan from a lead in {run_dir} within '
                  f'{opts.wait_s:.0f} s (start eco-run with --run-dir {run_dir} '
                  '--remote-parts ...)', file=sys.stderr)
            return 2
        names = plan.get('parts', {}).get(opts.part)
        if names is None:
            print(f'eco-run-part {opts.part}: the lead runs this part itself; it left '
                  f'{", ".join(plan.get("parts", {})) or "no part"} to agents',
                  file=sys.stderr)
            return 2
        try:
            card = load_card(run_dir / 'card.yaml')
            specs = [s for s in node_set(card, run_dir, write=False) if s.name in names]
        except (CardError, ValueError) as err:
            print(f"eco-run-part {opts.part}: the lead's card cannot be used here: {err}",
                  file=sys.stderr)
            return 2
        print(f'eco-run-part {opts.part}: runs {", ".join(names) or "nothing"} for '
              f'card {card.name}', flush=True)
        agent = Agent(run_dir, opts.part, specs, card.run.limits.stop_s)
        return agent.run(stop)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


if __name__ == '__main__':
    sys.exit(main())
