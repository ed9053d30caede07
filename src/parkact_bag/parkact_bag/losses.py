"""Samples a recording lacks, counted as they are recorded (no ROS here).

A topic that carries a sample every period is missing one wherever two consecutive stamps are
more than a period and a half apart: ``round(gap / period) - 1`` of them. The period is the
topic's own, learnt from its first samples (the median spacing: the ground truth may come every
n periods). The recorder adds the middleware's own count of samples it lost (the DDS
sample-lost event) and writes both into the file's metadata (``parkact_losses``), which
``parkact report`` shows per topic.

A stream can also end in silence while its writer is still on the graph: a reader that DDS
never served again after a stall, or a writer paused. Nothing tells those apart from the
recorder's side, so the silence is reported as it is, ``silent_at_end_s`` (wall seconds between
the last sample and the end of the recording), never folded into the samples counted missing.
"""
from __future__ import annotations

import json
import statistics

METADATA_NAME = "parkact_losses"


class LossCounter:
    """Gaps in one topic's stamps (s)."""

    def __init__(self, learn: int = 50):
        self.learn = learn
        self.period_s: float | None = None
        self.samples = 0
        self.missing = 0
        self.out_of_order = 0
        self.middleware_lost = 0
        self.silent_at_end_s = 0.0
        self._last: float | None = None
        self._diffs: list[float] = []

    def observe(self, stamp_s: float) -> None:
        self.samples += 1
        last, self._last = self._last, stamp_s
        if last is None:
            return
        d = stamp_s - last
        if d <= 0.0:
            self.out_of_order += 1
            self._last = max(last, stamp_s)
            return
        if self.period_s is None:
            self._diffs.append(d)
            if len(self._diffs) >= self.learn:
                self.period_s = statistics.median(self._diffs)
                self.missing += sum(max(0, round(x / self.period_s) - 1) for x in self._diffs)
            return
        if d > 1.5 * self.period_s:
            self.missing += round(d / self.period_s) - 1

    def figures(self) -> dict:
        return {"samples": self.samples, "period_s": self.period_s, "missing_by_stamp": self.missing,
                "middleware_lost": self.middleware_lost, "out_of_order": self.out_of_order,
                "silent_at_end_s": self.silent_at_end_s}


def to_metadata(counters: dict[str, LossCounter]) -> dict[str, str]:
    """The MCAP metadata record's ``{topic: JSON}``."""
    return {topic: json.dumps(c.figures()) for topic, c in sorted(counters.items())}


def from_metadata(data: dict[str, str]) -> dict[str, dict]:
    return {topic: json.loads(text) for topic, text in data.items()}
