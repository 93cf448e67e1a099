"""Wall time per stage, accumulated (for the run's ``timing_ms``)."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field


@dataclass
class Timing:
    """Wall time (s) and call count per stage."""

    total_s: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    calls: dict[str, int] = field(default_factory=lambda: defaultdict(int))

    def add(self, stage: str, seconds: float) -> None:
        """One call of ``stage`` that took ``seconds``."""
        self.total_s[stage] += seconds
        self.calls[stage] += 1

    def per_call_ms(self) -> dict[str, float]:
        """Mean milliseconds per call of each stage, sorted by name."""
        return {k: 1e3 * v / max(self.calls[k], 1) for k, v in sorted(self.total_s.items())}

    def merged(self, other: Timing) -> Timing:
        """A new record with both records' stages (sums where a stage is in both)."""
        out = Timing()
        for t in (self, other):
            for k, v in t.total_s.items():
                out.total_s[k] += v
                out.calls[k] += t.calls[k]
        return out
