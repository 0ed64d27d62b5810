"""What a sweep did: :class:`SweepSummary`, the counts and paths :func:`skfsi.sweep.sweep`
returns (as its ``as_dict()``), declared once for the JSON, the report and ``--help``."""

from __future__ import annotations

from dataclasses import dataclass

from ..result import Result, quantity

__all__ = ["SweepSummary"]


@dataclass(frozen=True)
class SweepSummary(Result):
    """The outcome of one :func:`~skfsi.sweep.sweep` call (its records hold the results)."""

    cases: int = quantity("", "distinct cases of the grid (scenes x levels)")
    computed: int = quantity("", "cases computed now, ok or failed")
    skipped: int = quantity("", "cases skipped: their record exists and re-hashes to its name")
    failed: int = quantity("", "of the computed, those whose record is a failure")
    skipped_failed: int = quantity(
        "", "of the skipped, failure records (recompute: --retry-failed)"
    )
    invalid: int = quantity("", "torn or mismatched records found and recomputed")
    duplicates: int = quantity("", "grid rows repeating a case")
    levels: list = quantity("", "model levels swept")
    out: str = quantity("", "the sweep directory")
    results_csv: str = quantity("", "the table of all records, rebuilt from them")
    records: int = quantity("", "rows of that table (all records in the directory)")
    executor: str = quantity("", "where the cases ran")
    warned: int = quantity(
        "", "cases of the grid whose record holds warnings (summarised on stderr)"
    )
    seconds: float = quantity("s", "wall time of the sweep")
    message: str = quantity("", "what was done")
