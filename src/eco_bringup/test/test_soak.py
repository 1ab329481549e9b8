"""The soak figures' CAN-log side, on a hand-written candump trace."""
from __future__ import annotations

import numpy as np
from eco_bringup.soak import THROTTLE_CMD, VEHICLE_STATE, SoakFigures, can_frames, render


def test_can_frames_are_read_by_id_in_time_order(tmp_path):
    log = tmp_path / 'can.log'
    log.write_text('(100.020000) vcan0 1B2#0000000000000000\n'
                   '(100.010000) vcan0 1B2#0000000000000000\n'
                   '(100.021000) vcan0 1A0#0000000000000000\n')
    frames = can_frames(log)
    assert np.allclose(frames[VEHICLE_STATE], [100.01, 100.02])
    assert np.allclose(frames[THROTTLE_CMD], [100.021])


def test_render_names_each_target_and_verdict():
    fig = SoakFigures(duration_s=600, commands=30000, state_age_p50_ms=3.0,
                      state_age_p99_ms=12.0, transport_p50_ms=0.6, transport_p99_ms=2.5,
                      jitter_p99_ms=4.0, ecu_timeouts=0, cpu_percent={'tracker': 20.0})
    text = render(fig)
    assert fig.verdicts() == {'ecu_timeouts': True, 'state_age_p99_ms': True,
                              'transport_p99_ms': False, 'jitter_p99_ms': True}
    assert '| 12.00 ms | ≤ 15 ms' in text and '| tracker | 20.0 |' in text
