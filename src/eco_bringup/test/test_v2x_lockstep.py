"""The V2X chain in the lockstep simulator (issue 24): a card with scenario.v2x.transport
etsi_spatem sends spat_sim's documents through the RSU emulator's encoder and the bridge's
receiver core in process (v2x_bridge.link), as the full graph does over UDP. The chain may
change a run only by the message's own resolution: it must judge the same run the direct
path does, within what TimeMark's 0.1 s can move."""
from __future__ import annotations

import pytest
import yaml
from eco_bringup.sim.lockstep import LockstepConfig, run_lockstep
from eco_bringup.sim.sweep_cli import shipped_card

pytestmark = pytest.mark.slow


def _g(result) -> float:
    return next(i.value for i in result.report.indicators if i.name == 'G')


def test_the_chain_with_a_clock_offset_judges_the_run_as_the_direct_path_does():
    card = yaml.safe_load(open(shipped_card('v2x-spatem')))
    chain = run_lockstep(LockstepConfig.from_card(card))
    direct = run_lockstep(LockstepConfig.from_card(card, ['scenario.v2x.transport=ros',
                                                          'scenario.v2x.clock_offset_s=0']))
    status = chain.v2x_status
    assert status['rejected'] == {} and status['accepted'] == len(chain.spat)
    # the RSU's clock reads 0.8 s behind; in process the delivery adds nothing to it
    assert status['clock_offset_s'] == pytest.approx(0.8, abs=1e-3)
    assert status['clock_corrections'] == 0
    assert not direct.v2x_status
    for run in (chain, direct):
        assert run.end_reason == 'exit point reached'
        assert run.crossing.state == 'green' and run.crossing.margin_s >= 0.25
    # the same revisions (none added by the bridge), the same crossing within about a
    # planning step (0.1 s: a green start rounded 0.05 s earlier can move the planned
    # arrival to the previous step), the same G within what that can move
    assert chain.revisions == direct.revisions
    assert abs(chain.crossing.t - direct.crossing.t) <= 0.15
    assert _g(chain) == pytest.approx(_g(direct), abs=0.005)
    assert {d.source for _t, d in chain.spat} == {'etsi_spatem station 1001 from lockstep'}


def test_the_chain_carries_j2735_frames_as_it_carries_spatem(request):
    """transport j2735 with the tests' stand-in frame module: the same run as SPATEM gives."""
    asn1 = request.getfixturevalue('j2735_asn1_files')
    card = yaml.safe_load(open(shipped_card('v2x-spatem')))
    spatem = run_lockstep(LockstepConfig.from_card(card))
    j2735 = run_lockstep(LockstepConfig.from_card(card, ['scenario.v2x.transport=j2735',
                                                         f'scenario.v2x.j2735_asn1={asn1}']))
    assert j2735.v2x_status['rejected'] == {}
    assert {d.source for _t, d in j2735.spat} == {'j2735 from lockstep'}
    # J2735 frames carry the same SPAT: the same documents, the same drive
    assert [d.groups for _t, d in j2735.spat] == [d.groups for _t, d in spatem.spat]
    assert j2735.crossing == spatem.crossing and _g(j2735) == _g(spatem)


@pytest.fixture
def j2735_asn1_files(etsi_asn1_dir):
    """The stand-in J2735 frame module and the ETSI files it imports, joined by ':' as the
    card takes them (skipped, or failed under make test, without the ETSI files)."""
    from pathlib import Path
    stand_in = Path(__file__).resolve().parents[2] / 'v2x_bridge' / 'test' / 'j2735_stand_in.asn'
    return ':'.join([str(stand_in),
                     *(str(etsi_asn1_dir / name)
                       for name in ('dsrc_2_2_1.asn', 'cdd_2_2_1.asn'))])
