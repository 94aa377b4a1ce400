"""Bounded work: a command's or scene's cost estimated before it starts (issue 11 item 4).

Every entry point that a number can make arbitrarily expensive — points of a sweep or a
scene map, load steps of a stretch, the integration time of a trajectory — compares its
estimate with a limit *before any work* and refuses above it, in one line naming the
estimate, the limit and the flag (or scene key) that raises it. The limits are set so
that the bundled scenes and every documented command stay far below them (the largest
bundled map has 40 000 points; a 0–200 pN stretch ~30 load steps).
"""
from __future__ import annotations

#: default limits (the flag or key named in the refusal raises them)
MAX_POINTS = 1_000_000          # points of one sweep or map (~1 h on 2 cores at 3 ms a point)
MAX_LOAD_STEPS = 20_000         # equilibria of one stretch (each ~0.1–1 s at N = 578)
MAX_TRAJECTORY_TIME = 1.0e7     # t̃ = γ̇t summed over a trajectory scene's runs


def refuse_above(what: str, estimate: float, limit: float, unit: str, raise_with: str) -> None:
    """ValueError (one line) when ``estimate`` exceeds ``limit``: what would be done, the
    estimate and the limit in ``unit``, and how to raise the limit."""
    if estimate > limit:
        raise ValueError(f"{what}: estimated {estimate:.3g} {unit}, above the limit of {limit:.3g}; "
                         f"raise it with {raise_with} if that is meant")


__all__ = ["MAX_POINTS", "MAX_LOAD_STEPS", "MAX_TRAJECTORY_TIME", "refuse_above"]
