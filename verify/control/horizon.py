r"""Choosing an MPC horizon: the shortest one feasible from x(0), plus a margin.

The paper grows the prediction horizon "until a feasible solution is found". Done one step at a time
this needs up to N NLP builds; here the horizon is doubled from ``n_start`` until the NLP at x(0) is
feasible, then bisected between the last infeasible and the first feasible N (about
:math:`2\log_2 N` builds, each a cold solve), so that case-1 and case-2 horizons are found by the same
rule. The horizon used is then :math:`N_{min} + \max(2, \lceil 0.2 N_{min}\rceil)`
(:data:`HORIZON_MARGIN`, :data:`HORIZON_MARGIN_MIN`): a shortest-feasible horizon leaves the
terminal constraint active at x(0), and the margin absorbs the plant--prediction mismatch of the
sampled loop.

"Infeasible" here is IPOPT's verdict (a local solver: it proves nothing); the search is a horizon
heuristic, reported as such beside every timing, not a certificate.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from verify.control.base import NotApplicableError

__all__ = ["HORIZON_MARGIN", "HORIZON_MARGIN_MIN", "HorizonSearch", "shortest_feasible_horizon", "with_margin"]

#: Relative horizon margin over the shortest feasible N.
HORIZON_MARGIN = 0.2
#: Minimum absolute margin (intervals).
HORIZON_MARGIN_MIN = 2


def with_margin(n_min: int, *, rel: float = HORIZON_MARGIN, least: int = HORIZON_MARGIN_MIN) -> int:
    """:math:`N_{min} + \\max(least, \\lceil rel\\, N_{min} \\rceil)`."""
    return n_min + max(least, math.ceil(rel * n_min))


@dataclass(frozen=True)
class HorizonSearch:
    """Outcome: the shortest feasible N, the N used, and every (N, feasible, status) tried."""

    n_min: int
    n_used: int
    tried: tuple[tuple[int, bool, str], ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        """The search (shortest feasible horizon, the one used, every horizon tried) as a JSON-serialisable dict.

        Returns
        -------
        dict
            Plain lists, numbers and strings (the ``--json`` form).
        """
        return {"shortest_feasible": self.n_min, "used": self.n_used,
                "rule": f"N_min + max({HORIZON_MARGIN_MIN}, ceil({HORIZON_MARGIN} N_min)); N_min by doubling then bisection",
                "tried": [{"N": n, "feasible": f, "status": s} for n, f, s in self.tried]}


def shortest_feasible_horizon(feasible_at: Callable[[int], tuple[bool, str]], *, n_start: int = 4,
                              n_max: int = 400, margin: Callable[[int], int] = with_margin) -> HorizonSearch:
    """Doubling then bisection on N with ``feasible_at(N) -> (feasible, status)``.

    Raises
    ------
    NotApplicableError
        If no N up to ``n_max`` is feasible.
    """
    tried: list[tuple[int, bool, str]] = []
    cache: dict[int, bool] = {}

    def test(N: int) -> bool:
        if N not in cache:
            ok, status = feasible_at(N)
            cache[N] = ok
            tried.append((N, ok, status))
        return cache[N]

    lo, hi = 0, n_start
    while not test(hi):
        lo = hi
        if hi >= n_max:
            raise NotApplicableError(f"no feasible horizon up to N = {n_max} from this state")
        hi = min(2 * hi, n_max)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if test(mid):
            hi = mid
        else:
            lo = mid
    return HorizonSearch(n_min=hi, n_used=margin(hi), tried=tuple(tried))


def search_for(make: Callable[[int], Any], x0: Sequence[float], **kw: Any) -> HorizonSearch:
    """:func:`shortest_feasible_horizon` for a controller factory ``make(N)`` with ``solve_at``."""

    def feasible_at(N: int) -> tuple[bool, str]:
        sol = make(N).solve_at(x0)
        return bool(sol.feasible), str(sol.status)

    return shortest_feasible_horizon(feasible_at, **kw)
