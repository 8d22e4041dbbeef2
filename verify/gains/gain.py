"""The result types of the gains stage: :class:`Gain` (K, P, kappa as exact rationals, with their
nearest doubles) and :class:`GainCheck` (the outcome of :func:`verify.gains.validate_gain`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from verify.errors import InputError, check_shape
from verify.gains.numbers import exact_matrix, exact_value, exact_vector, is_nested
from verify.numeric.arrays import readonly
from verify.numeric.exact import exact_string
from verify.numeric.linalg import Mat, Vec, eye, to_floats

__all__ = ["GAIN_KINDS", "Gain", "GainCheck"]


#: The kinds of :class:`Gain`, i.e. where its numbers come from.
GAIN_KINDS = ("lmi", "lqr", "lyapunov", "mpc", "preset")


@dataclass(frozen=True)
class Gain:
    r"""A feedback gain with its Lyapunov matrix and decay rate.

    The exact rationals are the gain; the float arrays are derived from them.

    Parameters
    ----------
    name
        Preset or recipe name (``"paper_clf"``, ``"lmi_k0.1"``...).
    kind
        One of :data:`GAIN_KINDS`.
    K_exact
        Feedback ``v = K z``, exact: a vector (length n) for a single input; for m > 1 inputs a
        tuple of m rows of n entries. A single row given as a matrix (``((k1, .., kn),)``) is read
        as the vector.
    P_exact
        Lyapunov matrix (n x n), exact.
    kappa_exact
        Decay rate of eq:CLF_derivative, exact.
    objective
        How the numbers were chosen (``"max log det Upsilon"``, ``"LQR (CARE)"``...).
    notes
        Free-text provenance and comparisons, one sentence each.
    params
        Recipe parameters (exact decimal strings, JSON-able), e.g. ``Q``, ``R``, ``delta``.
    stage_cost
        ``(Q, R)`` exact, for an MPC terminal cost: :func:`validate_gain` then also checks
        :math:`(A+BK)^\top P + P(A+BK) + Q + K^\top R K \preceq 0` (Proposition 3 b). R is a
        scalar for m = 1 and an m x m matrix for m > 1 (a scalar given there means R I).

    Attributes
    ----------
    K, P : numpy.ndarray
        Nearest doubles of ``K_exact`` (shape ``(n,)`` for m = 1, ``(m, n)`` for m > 1) and
        ``P_exact`` (``(n, n)``), read-only.
    kappa : float
        Nearest double of ``kappa_exact``.
    n : int
        State dimension.
    m : int
        Number of inputs (rows of K).
    K_rows : tuple of tuples of Fraction
        K exactly as m rows (``(K_exact,)`` for m = 1).
    K_matrix : numpy.ndarray
        K as an ``(m, n)`` float array (``(1, n)`` for m = 1), read-only.
    """

    name: str
    kind: str
    K_exact: Vec
    P_exact: Mat
    kappa_exact: Fraction
    objective: str = ""
    notes: tuple[str, ...] = ()
    params: Mapping[str, Any] = field(default_factory=dict)
    stage_cost: tuple[Mat, Fraction] | None = None
    K: np.ndarray = field(init=False, repr=False, compare=False)
    P: np.ndarray = field(init=False, repr=False, compare=False)
    kappa: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in GAIN_KINDS:
            raise InputError(f"gain '{self.name}': kind: expected one of {', '.join(GAIN_KINDS)}, "
                             f"found {self.kind!r}")
        P = exact_matrix(self.P_exact, f"gain '{self.name}': P")
        n = len(P)
        check_shape(f"gain '{self.name}': P", (n, len(P[0])), (n, n))
        K: Vec | Mat
        if is_nested(self.K_exact):
            Km = exact_matrix(self.K_exact, f"gain '{self.name}': K")
            if len(Km) == 1:
                K = Km[0]
            else:
                check_shape(f"gain '{self.name}': K", (len(Km), len(Km[0])), (len(Km), n))
                K = Km
        else:
            K = exact_vector(self.K_exact, f"gain '{self.name}': K")
        matrix = bool(K) and isinstance(K[0], tuple)
        if not matrix:
            check_shape(f"gain '{self.name}': K", (len(K),), (n,))
        m = len(K) if matrix else 1
        kappa = exact_value(self.kappa_exact, f"gain '{self.name}': kappa")
        object.__setattr__(self, "P_exact", P)
        object.__setattr__(self, "K_exact", K)
        object.__setattr__(self, "kappa_exact", kappa)
        object.__setattr__(self, "notes", tuple(self.notes))
        object.__setattr__(self, "params", dict(self.params))
        if self.stage_cost is not None:
            Q = exact_matrix(self.stage_cost[0], f"gain '{self.name}': stage_cost Q")
            check_shape(f"gain '{self.name}': stage_cost Q", (len(Q), len(Q[0])), (n, n))
            R = _stage_R(self.stage_cost[1], m, f"gain '{self.name}': stage_cost R")
            object.__setattr__(self, "stage_cost", (Q, R))
        object.__setattr__(self, "K", readonly(to_floats(K)))
        object.__setattr__(self, "P", readonly(to_floats(P)))
        object.__setattr__(self, "kappa", float(kappa))

    @property
    def n(self) -> int:
        """State dimension (the size of P)."""
        return len(self.P_exact)

    @property
    def m(self) -> int:
        """Number of inputs (rows of K; 1 when ``K_exact`` is a vector)."""
        return len(self.K_exact) if isinstance(self.K_exact[0], tuple) else 1

    @property
    def K_rows(self) -> Mat:
        """K exactly, always as a tuple of m rows (``(K_exact,)`` for a single input)."""
        return self.K_exact if isinstance(self.K_exact[0], tuple) else (self.K_exact,)  # type: ignore[return-value]

    @property
    def K_matrix(self) -> np.ndarray:
        """K as an ``(m, n)`` float array, read-only (``(1, n)`` for a single input)."""
        return self.K.reshape(self.m, self.n)  # a view of the read-only K: read-only too

    @classmethod
    def from_matrices(cls, K: Any, P: Any, kappa: Any, *, name: str = "custom", objective: str = "given matrices",
                      notes: Sequence[str] = ()) -> Gain:
        r"""A gain from explicit numbers (kind ``"preset"``), read exactly.

        Entries may be decimal or ``"p/q"`` strings, ints, :class:`~fractions.Fraction`,
        :class:`~decimal.Decimal` or floats (numpy arrays too); a float is read as the decimal its
        ``repr`` spells (``0.1`` is one tenth), the package's rule for numbers that arrive as
        doubles (:func:`verify.gains.exact_value`). The exact rationals are the gain: nothing is
        rounded.

        The decay condition :math:`(A+BK)^\top P + P(A+BK) \preceq -\kappa P`, :math:`P \succ 0` needs
        the model's (A, B): it is checked exactly by :func:`verify.gains.validate_gain`, which
        :func:`verify.certify` runs before any work (a gain that fails it is refused there).

        Parameters
        ----------
        K : sequence of numbers, or m sequences of n numbers
            The feedback ``v = K z`` (length n for one input; m x n for m > 1).
        P : n x n nested sequence of numbers
            The Lyapunov matrix (symmetric positive definite).
        kappa : number
            The decay rate (> 0).
        name : str
            The gain's name (recorded in certificates).
        objective : str
            How the numbers were chosen (free text).
        notes : sequence of str
            Provenance, one sentence each.

        Returns
        -------
        Gain

        Raises
        ------
        InputError, DimensionError
            A malformed number (a boolean, NaN, a bad string) or shapes that do not fit (P not
            square, K not of P's size).
        """
        def plain(x: Any) -> Any:
            return x.tolist() if isinstance(x, np.ndarray) else x

        if not isinstance(name, str) or not name:
            raise InputError(f"name: expected a non-empty string, found {name!r}")
        K_, P_ = plain(K), plain(P)
        K_exact: Any = exact_matrix(K_, f"gain '{name}': K") if is_nested(K_) else exact_vector(K_, f"gain '{name}': K")
        return cls(
            name=name,
            kind="preset",
            K_exact=K_exact,
            P_exact=exact_matrix(P_, f"gain '{name}': P"),
            kappa_exact=exact_value(plain(kappa), f"gain '{name}': kappa"),
            objective=objective,
            notes=tuple(str(s) for s in notes),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict; every number an exact decimal string (or ``"p/q"``). ``"K"`` is a list
        for a single input and a list of m lists for m > 1; likewise ``stage_cost.R`` is a string
        for m = 1 and an m x m list for m > 1."""
        R = None if self.stage_cost is None else self.stage_cost[1]
        return {
            "name": self.name,
            "kind": self.kind,
            "K": ([exact_string(k) for k in self.K_exact] if self.m == 1  # type: ignore[arg-type]
                  else [[exact_string(x) for x in r] for r in self.K_rows]),
            "P": [[exact_string(x) for x in r] for r in self.P_exact],
            "kappa": exact_string(self.kappa_exact),
            "objective": self.objective,
            "notes": list(self.notes),
            "params": dict(self.params),
            "stage_cost": None if self.stage_cost is None else {
                "Q": [[exact_string(x) for x in r] for r in self.stage_cost[0]],
                "R": (exact_string(R) if isinstance(R, Fraction)
                      else [[exact_string(x) for x in r] for r in R]),  # type: ignore[union-attr]
            },
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Gain:
        """Inverse of :meth:`to_dict` (numbers may also be JSON numbers, read as their decimals)."""
        allowed = {"name", "kind", "K", "P", "kappa", "objective", "notes", "params", "stage_cost"}
        if not isinstance(d, Mapping):
            raise InputError(f"gain: expected an object, found {type(d).__name__}")
        unknown = set(d) - allowed
        if unknown:
            raise InputError(f"gain: unknown keys {sorted(unknown)} (allowed: {sorted(allowed)})")
        missing = {"name", "kind", "K", "P", "kappa"} - set(d)
        if missing:
            raise InputError(f"gain: missing keys {sorted(missing)}")
        name = str(d["name"])
        sc = d.get("stage_cost")
        stage = None
        if sc is not None:
            if not isinstance(sc, Mapping) or set(sc) != {"Q", "R"}:
                raise InputError(f"gain '{name}': stage_cost: expected {{'Q': ..., 'R': ...}}")
            stage = (exact_matrix(sc["Q"], f"gain '{name}': stage_cost Q"),
                     exact_matrix(sc["R"], f"gain '{name}': stage_cost R") if is_nested(sc["R"])
                     else exact_value(sc["R"], f"gain '{name}': stage_cost R"))
        return cls(
            name=name,
            kind=str(d["kind"]),
            K_exact=(exact_matrix(d["K"], f"gain '{name}': K") if is_nested(d["K"])
                     else exact_vector(d["K"], f"gain '{name}': K")),
            P_exact=exact_matrix(d["P"], f"gain '{name}': P"),
            kappa_exact=exact_value(d["kappa"], f"gain '{name}': kappa"),
            objective=str(d.get("objective", "")),
            notes=tuple(str(s) for s in d.get("notes", ())),
            params=dict(d.get("params", {})),
            stage_cost=stage,
        )


def _stage_R(R: Any, m: int, name: str) -> Fraction | Mat:
    """The exact input weight of a stage cost: a scalar for m = 1 (a 1 x 1 matrix is read as its
    entry), an m x m matrix for m > 1 (a scalar r means r I)."""
    if is_nested(R):
        Rq = exact_matrix(R, name)
        check_shape(name, (len(Rq), len(Rq[0])), (m, m))
        return Rq[0][0] if m == 1 else Rq
    r = exact_value(R, name)
    return r if m == 1 else eye(m, r)


@dataclass(frozen=True)
class GainCheck:
    r"""Outcome of :func:`validate_gain` (which raises on any failure of a required condition).

    Attributes
    ----------
    name
        The gain's name.
    n
        State dimension.
    kappa
        The validated decay rate (exact).
    P_leading_minors
        Leading principal minors of P, exact (all > 0: P ≻ 0 by Sylvester's criterion).
    decay_strict
        ``True`` if :math:`S = -((A+BK)^\top P + P(A+BK) + \kappa P) \succ 0` (leading minors),
        ``False`` if only :math:`S \succeq 0` (exact symmetric elimination).
    lmi_holds
        Whether :math:`(A+BK)^\top P + P(A+BK) \preceq -2\kappa P` holds exactly: eq:LMIGainPara in
        P-form (equivalent to the Upsilon-form by congruence with P when ``K = -B'P``). Information.
    K_is_minus_BtP
        Whether ``K = -B'P`` exactly (eq:gainPara). Information.
    stage_cost_holds
        For a gain with a stage cost: the exact check of
        :math:`(A+BK)^\top P + P(A+BK) + Q + K^\top RK \preceq 0` (raised on failure); else ``None``.
    kappa_max
        Largest decay rate these P, K certify, in floating point (information only; nan if the
        float eigensolver fails on an exactly positive definite but ill-conditioned P).
    """

    name: str
    n: int
    kappa: Fraction
    P_leading_minors: tuple[Fraction, ...]
    decay_strict: bool
    lmi_holds: bool
    K_is_minus_BtP: bool
    stage_cost_holds: bool | None
    kappa_max: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict; the exact numbers as decimal strings (or ``"p/q"``)."""
        return {
            "name": self.name,
            "n": self.n,
            "kappa": exact_string(self.kappa),
            "P_leading_minors": [exact_string(m) for m in self.P_leading_minors],
            "decay_strict": self.decay_strict,
            "lmi_holds": self.lmi_holds,
            "K_is_minus_BtP": self.K_is_minus_BtP,
            "stage_cost_holds": self.stage_cost_holds,
            "kappa_max": self.kappa_max,
        }
