"""spat_sim's flat parameters (the spat_sim_node ParamSpecs) -> its pure cores.

The node, the supervisor's red-light ground truth and the lockstep simulator all build the
signal from the same flat parameter dict through these functions, so they cannot disagree
about the plan (plan_file, red_offset), the anchor or the extension.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from spat_sim.actuation import ActuationError, ExtensionConfig
from spat_sim.degradation import ChannelConfig, ChannelError, V2xChannel
from spat_sim.generator import GeneratorConfig, SpatGenerator
from spat_sim.plan_file import PlanFileError, load_plan
from spat_sim.signal_plan import PlanError, SignalPlan

# What a bad parameter set raises; the node turns it into a ParameterError.
CONFIG_ERRORS = (PlanError, PlanFileError, ActuationError, ChannelError, ValueError)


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
    """The signal as it runs (no V2X degradation): the node's generator, the ground truth."""
    return SpatGenerator(signal_plan(values), extension_config(values),
                         generator_config(values), start_time)


@dataclass
class SpatCore:
    """What spat_sim_node runs: the generator and the degraded channel behind it."""
    generator: SpatGenerator
    channel: V2xChannel
    publish_period_s: float


def make_spat_core(values: Mapping[str, Any], start_time: float) -> SpatCore:
    channel = V2xChannel(channel_config(values), start_time)
    channel.stale = bool(values['stale'])
    return SpatCore(make_generator(values, start_time), channel,
                    float(values['publish_period_s']))
