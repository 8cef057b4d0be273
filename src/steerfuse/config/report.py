"""How the reports put error bars on the rows (the `report:` section)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ReportParams:
    """Paired bootstrap of each row's test-RMSE difference to `reference` (steerfuse.reports.stats).

    `resamples` draws of the test pairs with replacement from a generator seeded with `seed`
    (so a report is reproducible), a `confidence` percentile interval; a difference whose
    interval excludes zero is reported as significant.
    """

    reference: str = "ours"
    bootstrap_resamples: int = 2000
    bootstrap_seed: int = 0
    confidence: float = 0.95

    def __post_init__(self) -> None:
        if self.bootstrap_resamples < 1:
            raise ValueError("bootstrap_resamples must be at least 1")
        if not 0.0 < self.confidence < 1.0:
            raise ValueError("confidence must be within (0, 1)")
        if not self.reference:
            raise ValueError("reference must name a row")
