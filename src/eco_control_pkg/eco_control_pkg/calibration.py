"""Calibrated pedal maps measured on a vehicle model, written as the CSVs CalibratedPedalMap reads.

A calibration drive on a flat road measures, per speed and throttle step, the steady net
acceleration, and per brake command the decel beyond coasting. Here the "drive" is the
dbw_can_bridge vehicle model at steady state, which is what the example maps in config/
were made with:

    python -m eco_control_pkg.calibration --vehicle default --out src/eco_control_pkg/config
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

SPEEDS = tuple(float(v) for v in range(0, 21, 2))        # m/s
PEDALS = (0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0)
BRAKES = (0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)


def throttle_rows(params, speeds=SPEEDS, pedals=PEDALS) -> list[tuple[float, float, float]]:
    """(speed, throttle %, net flat-road acceleration) at steady actuator output."""
    m = params.effective_mass
    rows = []
    for v in speeds:
        resistance = params.drag_force(v) + params.rolling_force(0.0)
        for p in pedals:
            rows.append((v, p, round((params.throttle_force(p, v) - resistance) / m, 5)))
    return rows


def brake_rows(params, commands=BRAKES) -> list[tuple[float, float]]:
    """(brake command, achieved decel beyond coasting): the model's brake is ideal."""
    return [(c, round(min(c, params.max_brake_decel), 5)) for c in commands]


def write_csvs(params, out_dir: str | Path, suffix: str = 'default') -> tuple[Path, Path]:
    out_dir = Path(out_dir)
    throttle_path = out_dir / f'throttle_map_{suffix}.csv'
    brake_path = out_dir / f'brake_map_{suffix}.csv'
    with open(throttle_path, 'w', newline='') as f:
        f.write(f'# net flat-road acceleration, vehicle {params.name}, steady actuators\n')
        w = csv.writer(f)
        w.writerow(('speed_mps', 'throttle_pct', 'accel_mps2'))
        w.writerows(throttle_rows(params))
    with open(brake_path, 'w', newline='') as f:
        f.write(f'# brake decel beyond coasting, vehicle {params.name}\n')
        w = csv.writer(f)
        w.writerow(('brake_cmd_mps2', 'decel_mps2'))
        w.writerows(brake_rows(params))
    return throttle_path, brake_path


def main(argv=None) -> int:
    from dbw_can_bridge.vehicle_model import load_vehicle_params

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--vehicle', default='default', help='dbw_can_bridge vehicle name or YAML')
    ap.add_argument('--out', default='.', help='output directory')
    args = ap.parse_args(argv)
    params = load_vehicle_params(args.vehicle)
    for path in write_csvs(params, args.out, Path(args.vehicle).stem):
        print(path)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

