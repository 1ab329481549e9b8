"""A seeded V2X channel model: loss, latency, noise on likely_end, and a stale (silent) mode.

ROS-free and reproducible: one seed gives the same losses, delays and noise on every run.
Loss, latency and noise draw from separate streams, so changing one knob does not
reshuffle the others. Every send consumes one draw from each stream whatever happens to
the message, so the pattern of losses depends only on the seed and the message count.
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, replace

import numpy as np
from eco_common.errors import FieldError
from eco_common.spat_codec import SignalGroup, SpatDocument


class ChannelError(FieldError):
    """A V2X channel setting is invalid; names the field and the reason."""


@dataclass(frozen=True)
class ChannelConfig:
    latency_s: float = 0.0         # added to every delivery; stamp keeps the generation time
    latency_jitter_s: float = 0.0  # plus a uniform [0, jitter] delay per message
    loss_probability: float = 0.0  # each publication is dropped with this probability
    likely_end_noise_s: float = 0.0  # std dev of Gaussian noise on future likely_end
    stale_after_s: float = 0.0     # stop publishing this long after start; 0 = never
    seed: int = 0

    def __post_init__(self):
        for name in ('latency_s', 'latency_jitter_s', 'likely_end_noise_s', 'stale_after_s'):
            value = getattr(self, name)
            if not _is_number(value) or not math.isfinite(value) or value < 0.0:
                raise ChannelError(name, f'must be a finite number >= 0, got {value!r}')
        p = self.loss_probability
        if not _is_number(p) or not 0.0 <= p <= 1.0:
            raise ChannelError('loss_probability', f'must be in [0, 1], got {p!r}')
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ChannelError('seed', f'must be an integer >= 0, got {self.seed!r}')


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass
class ChannelStats:
    offered: int = 0
    lost: int = 0
    suppressed_stale: int = 0
    delivered: int = 0


def perturb_likely_end(doc: SpatDocument, now: float, sigma: float,
                       rng: np.random.Generator) -> SpatDocument:
    """Noise on likely_end of events not yet over, clipped to [min_end, max_end].

    Clipping keeps the document valid; an event whose end is certain (min_end == max_end)
    is therefore left exactly as it is.
    """
    groups = []
    for group in doc.groups:
        noise = rng.normal(0.0, 1.0, size=len(group.events)) * sigma
        events = []
        for ev, dn in zip(group.events, noise, strict=True):
            if sigma > 0.0 and ev.likely_end > now:
                likely = min(max(ev.likely_end + float(dn), ev.min_end), ev.max_end)
                ev = replace(ev, likely_end=likely)
            events.append(ev)
        groups.append(SignalGroup(group.id, tuple(events)))
    return replace(doc, groups=tuple(groups))


class V2xChannel:
    """Carries documents from the generator to the publisher, degraded as configured."""

    def __init__(self, config: ChannelConfig, start_time: float):
        self.config = config
        self.start_time = start_time
        self.stale = False  # the runtime toggle; stale_after_s is the scheduled one
        self.stats = ChannelStats()
        loss_seq, delay_seq, noise_seq = np.random.SeedSequence(config.seed).spawn(3)
        self._loss_rng = np.random.default_rng(loss_seq)
        self._delay_rng = np.random.default_rng(delay_seq)
        self._noise_rng = np.random.default_rng(noise_seq)
        self._queue: list[tuple[float, int, SpatDocument]] = []
        self._sent = 0

    def reconfigure(self, config: ChannelConfig) -> None:
        """Change the knobs at runtime; the random streams carry on (the seed is kept)."""
        self.config = replace(config, seed=self.config.seed)

    def is_stale(self, now: float) -> bool:
        after = self.config.stale_after_s
        return self.stale or (after > 0.0 and now - self.start_time >= after)

    def send(self, doc: SpatDocument, now: float) -> float | None:
        """Offer a document generated at `now`; returns its delivery time, or None if dropped."""
        cfg = self.config
        self.stats.offered += 1
        lost = self._loss_rng.random() < cfg.loss_probability
        jitter = self._delay_rng.random() * cfg.latency_jitter_s
        noisy = perturb_likely_end(doc, now, cfg.likely_end_noise_s, self._noise_rng)
        if self.is_stale(now):
            self.stats.suppressed_stale += 1
            return None
        if lost:
            self.stats.lost += 1
            return None
        due = now + cfg.latency_s + jitter
        heapq.heappush(self._queue, (due, self._sent, noisy))
        self._sent += 1
        return due

    def due(self, now: float) -> list[SpatDocument]:
        """Documents whose delivery time has come, in delivery order."""
        out = []
        while self._queue and self._queue[0][0] <= now:
            out.append(heapq.heappop(self._queue)[2])
        self.stats.delivered += len(out)
        return out

    def next_delivery(self) -> float | None:
        return self._queue[0][0] if self._queue else None
