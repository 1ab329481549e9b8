"""eco-bag recover RUN_DIR: make a killed recorder's bag readable by every tool again.

`recover` rewrites each truncated .mcap of the run directory (or the one file given)
into a valid, indexed MCAP with every message of the complete chunks plus what the torn
chunk still decodes to, keeps the original as <name>.mcap.truncated, and regenerates
metadata.yaml from what the files hold (the analogue of `mcap recover` and
`ros2 bag reindex`). Intact files are left as they are. Exit code 0 when the bag is
readable afterwards, 1 when it cannot be recovered (the reason is printed), 2 on bad usage.
"""
from __future__ import annotations

import argparse
import sys

from eco_bag.bag_recover import RecoverError, recover_bag


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='eco-bag', description=__doc__.split('\n')[0])
    sub = p.add_subparsers(dest='command', required=True)
    rec = sub.add_parser('recover', help='rewrite truncated MCAP files as indexed files and '
                                         'regenerate metadata.yaml (the original is kept)')
    rec.add_argument('bag', help='run directory (or one .mcap file)')
    return p


def main(args=None) -> int:
    ns = build_parser().parse_args(args)
    try:
        results = recover_bag(ns.bag)
    except RecoverError as err:
        print(f'eco-bag: {err}', file=sys.stderr)
        return 1
    except OSError as err:
        print(f'eco-bag: {err.filename or ns.bag}: {err.strerror}', file=sys.stderr)
        return 1
    for result in results:
        print(f'eco-bag: {result.describe()}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
