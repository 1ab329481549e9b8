"""spat_sim's flat parameters (the spat_sim_node ParamSpecs) -> its pure cores.

The node, the supervisor's red-light ground truth and the lockstep simulator all build the
signal from the same flat parameter dict through these functions, so they cannot disagree
about the plan (plan_file, red_offset), the anchor or the extension.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from spat_sim.actuation import ActuationError, ExtensionConfig
from spat_sim.degradation import ChannelConfig, ChannelError, V2xChannel
from spat_sim.generator import GeneratorConfig, SpatGenerator
from spat_sim.lead_script import LeadScriptConfig, ScriptedLead
from spat_sim.plan_file import PlanFileError, load_plan
from spat_sim.signal_plan import PlanError, SignalPlan
from spat_sim.sumo.scenario import GreenBounds, ScenarioError, SumoScenario

# What a bad parameter set raises; the node turns it into a ParameterError.
CONFIG_ERRORS = (PlanError, PlanFileError, ActuationError, ChannelError, ScenarioError,
                 ValueError)
SIGNAL_SOURCES = ('plan', 'sumo')
# spat_sim_node's flat sumo_* parameters <-> SumoScenario fields (the one mapping, both ways)
SUMO_FIELDS = {'sumo_major_lanes': 'major_lanes', 'sumo_major_speed': 'major_speed',
               'sumo_minor_speed': 'minor_speed', 'sumo_all_red_s': 'all_red_s',
               'sumo_max_gap_s': 'max_gap_s', 'sumo_detector_gap_s': 'detector_gap_s',
               'sumo_step_s': 'step_s', 'sumo_start_s': 'start_s'}


def signal_plan(values: Mapping[str, Any]) -> SignalPlan:
    """The plan file when `plan_file` is set, else the plan parameters."""
    if values.get('plan_file'):
        return load_plan(values['plan_file'])
    return SignalPlan(red_s=float(values['red_s']), yellow_s=float(values['yellow_s']),
                      green_s=float(values['green_s']),
                      red_offset_s=float(values['red_offset']),
                      intersection_id=int(values['intersection_id']),
                      group_id=int(values['group_id']), stop_line=float(values['stop_line']))


def extension_config(values: Mapping[str, Any]) -> ExtensionConfig:
    return ExtensionConfig(mode=values['trigger_mode'],
                           red_extension_s=float(values['red_extension_s']),
                           max_extension_s=float(values['max_extension_s']),
                           trigger_distance_m=float(values['trigger_distance_m']),
                           trigger_time_s=float(values['trigger_time_s']),
                           repeat=bool(values['extension_repeat']))


def generator_config(values: Mapping[str, Any]) -> GeneratorConfig:
    return GeneratorConfig(
        anchor_mode=values['anchor'], cycle_start=float(values['cycle_start']),
        anchor_tolerance_s=float(values['anchor_tolerance_s']),
        provisional_anchor_tolerance_s=float(values['provisional_anchor_tolerance_s']),
        horizon_cycles=int(values['horizon_cycles']))


def channel_config(values: Mapping[str, Any]) -> ChannelConfig:
    return ChannelConfig(latency_s=float(values['latency_s']),
                         latency_jitter_s=float(values['latency_jitter_s']),
                         loss_probability=float(values['loss_probability']),
                         likely_end_noise_s=float(values['likely_end_noise_s']),
                         stale_after_s=float(values['stale_after_s']),
                         seed=int(values['seed']))


def make_generator(values: Mapping[str, Any], start_time: float) -> SpatGenerator:
    """The signal as it runs (no V2X degradation): the node's generator, the ground truth.
    With `source: sumo` the source is SUMO's (`make_spat_core`), which only one party may
    run: the ground truth is then its record, not a second generator."""
    if values.get('source', 'plan') == 'sumo':
        raise ValueError('source: sumo has one signal, spat_sim\'s own SUMO: judge by its '
                         'record (SumoSpatSource.record), not by a second generator')
    return SpatGenerator(signal_plan(values), extension_config(values),
                         generator_config(values), start_time)


def make_sumo_source(values: Mapping[str, Any], start_time: float):
    """SUMO's actuated intersection as the signal source (spat_sim.sumo.source)."""
    from spat_sim.sumo.source import SumoSpatSource
    return SumoSpatSource(sumo_scenario(values), start_time, float(values['sumo_warmup_s']),
                          str(values.get('sumo_dir', '') or ''),
                          int(values['intersection_id']), int(values['group_id']),
                          float(values.get('sumo_fault_after_s', 0.0)),
                          str(values.get('sumo_fault', 'stop')))


LEAD_SOURCES = ('none', 'script', 'sumo')
# spat_sim_node's flat lead_* parameters <-> LeadScriptConfig fields (the one mapping)
LEAD_SCRIPT_FIELDS = {f'lead_{f.name}': f.name for f in dataclasses.fields(LeadScriptConfig)
                      if f.name != 'vehicle_id'}


def lead_script_config(values: Mapping[str, Any]) -> LeadScriptConfig:
    return LeadScriptConfig(**{name: str(values[key]) if name == 'placement'
                               else float(values[key])
                               for key, name in LEAD_SCRIPT_FIELDS.items()})


@dataclass
class SpatCore:
    """What spat_sim_node runs: the generator (or SUMO's source), the degraded channel and
    the vehicle ahead (a ScriptedLead, SUMO's source itself, or None)."""
    generator: Any  # SpatGenerator, or spat_sim.sumo.source.SumoSpatSource
    channel: V2xChannel
    publish_period_s: float
    lead: Any = None   # .lead(now) -> LeadPrediction | None, .record: the truth
    lead_period_s: float = 0.1


def make_spat_core(values: Mapping[str, Any], start_time: float) -> SpatCore:
    channel = V2xChannel(channel_config(values), start_time)
    channel.stale = bool(values['stale'])
    source = make_sumo_source(values, start_time) if values.get('source') == 'sumo' \
        else make_generator(values, start_time)
    kind = values.get('lead_source', 'none')
    if kind == 'sumo' and values.get('source') != 'sumo':
        raise ValueError('lead_source: sumo needs source: sumo (the lead is a SUMO vehicle)')
    lead = None
    if kind == 'script':
        lead = ScriptedLead(lead_script_config(values))
    elif kind == 'sumo':
        lead = source
    return SpatCore(source, channel, float(values['publish_period_s']), lead,
                    float(values.get('lead_period_s', 0.1)))


def sumo_flat(scenario: SumoScenario, warmup_s: float) -> dict[str, Any]:
    """A SumoScenario as spat_sim_node's sumo_* parameters (the stop line, yellow and seed
    are the node's own `stop_line`, `yellow_s` and `seed`)."""
    flat: dict[str, Any] = {key: getattr(scenario, name) for key, name in SUMO_FIELDS.items()}
    flat.update({
        'sumo_demand': [f'{movement}={float(vph):g}'
                        for movement, vph in sorted(scenario.demand.items())],
        'sumo_major_green_min_s': scenario.major_green.min_s,
        'sumo_major_green_max_s': scenario.major_green.max_s,
        'sumo_minor_green_min_s': scenario.minor_green.min_s,
        'sumo_minor_green_max_s': scenario.minor_green.max_s,
        'sumo_warmup_s': float(warmup_s)})
    return flat


def sumo_scenario(values: Mapping[str, Any]) -> SumoScenario:
    """spat_sim_node's parameters as the SUMO scenario (the inverse of `sumo_flat`)."""
    demand = {}
    for item in values['sumo_demand']:
        movement, sep, vph = str(item).partition('=')
        try:
            demand[movement.strip()] = float(vph) if sep else None
        except ValueError:
            demand[movement.strip()] = None
        if demand[movement.strip()] is None:
            raise ScenarioError('sumo_demand', f'{item!r} is not MOVEMENT=veh/h')
    return SumoScenario(
        stop_line=float(values['stop_line']), yellow_s=float(values['yellow_s']),
        seed=int(values['seed']), demand=demand,
        major_green=GreenBounds(float(values['sumo_major_green_min_s']),
                                float(values['sumo_major_green_max_s'])),
        minor_green=GreenBounds(float(values['sumo_minor_green_min_s']),
                                float(values['sumo_minor_green_max_s'])),
        **{name: values[key] for key, name in SUMO_FIELDS.items()})
