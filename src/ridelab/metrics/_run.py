"""All metrics of one run: the contract keys plus the extension keys of later modules."""

from __future__ import annotations

from typing import Any

from ridelab.metrics._contract import contract_metrics

__all__ = ["run_metrics"]


def run_metrics(result: Any) -> dict[str, Any]:
    """Everything ``metrics.json`` holds for one run (contract keys first)."""
    return contract_metrics(result)
