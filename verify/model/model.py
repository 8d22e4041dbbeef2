"""The flat-system model: :class:`FlatModel` and :func:`load_model`.

A model is a control-affine system x' = f(x) + g(x) u, |u| <= u_bar, with flat coordinates
z = phi_x_inv(x), x = phi_x(z) and linearizing input u = phi_u(z, v) that turn it into the chain of
integrators z' = Az + Bv (Brunovsky form, implied by n). One definition (a :class:`ModelSpec`
read from ``models/<name>/model.toml``) is evaluated with numpy, rigorous intervals and torch, and
differentiated symbolically.

Loading verifies, beyond the schema: that phi_u uses only network inputs among the flat
coordinates; that phi_u is defined on the whole configured workspace (interval branch and bound,
:func:`~verify.model.domain.check_defined_on`); that x_e = phi_x(0), u_e is an equilibrium with
phi_u(0, 0) = u_e (rigorous enclosures); and, on sample points, that the maps really linearize the
dynamics: J_{phi_x_inv}(x) (f(x) + g(x) phi_u(z, v)) = Az + Bv and the two maps are inverse
(:func:`flatness_residual`).
"""

from __future__ import annotations

import dataclasses
import logging
import types
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from flint import arb

from verify.errors import DimensionError, DomainError, IllPosedError, InputError, check_shape
from verify.model.domain import check_defined_on
from verify.model.evaluate import ExprDomainError, eval_interval, eval_numpy, eval_torch
from verify.model.expr import Expr, diff, div, num, parse, to_string
from verify.model.interval import Interval, Scalar
from verify.model.spec import FLAT_INPUT, InputSpec, ModelSpec, build_spec, read_toml
from verify.numeric.arrays import readonly

if TYPE_CHECKING:  # pragma: no cover
    import torch

logger = logging.getLogger(__name__)

#: Folder of the shipped models (``<repo>/models``), found relative to the package.
MODELS_DIR = Path(__file__).resolve().parent.parent.parent / "models"

#: Relative tolerance of the sampled flatness check at load. A wrong map gives residuals of order
#: one; round-off gives about 1e-15. Larger accepts more (a wrong model could slip through if its
#: error were below this), smaller risks rejecting a correct model whose terms cancel badly.
FLATNESS_RTOL = 1e-7
#: Number of sample points of the load-time flatness check (fixed seed: deterministic).
FLATNESS_SAMPLES = 64


def brunovsky(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The chain of integrators z_i' = z_{i+1}, z_n' = v: ``A`` (n x n) and ``B`` (n x 1)."""
    A = np.eye(n, k=1)
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    return readonly(A), readonly(B)


def block_brunovsky(relative_degrees: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """One chain of integrators per flat output: ``A`` (n x n, block diagonal) and ``B`` (n x m,
    a one at (last row of block j, column j)); ``[n]`` gives :func:`brunovsky`."""
    n, m = int(sum(relative_degrees)), len(relative_degrees)
    A = np.zeros((n, n))
    B = np.zeros((n, m))
    start = 0
    for j, r in enumerate(relative_degrees):
        for i in range(start, start + r - 1):
            A[i, i + 1] = 1.0
        B[start + r - 1, j] = 1.0
        start += r
    return readonly(A), readonly(B)


@dataclass(frozen=True, eq=False)
class FlatModel:
    """A validated flat system with its maps, evaluable with numpy, intervals and torch.

    Build it with :func:`load_model` or :meth:`from_dict`; constructing it directly from a
    :class:`ModelSpec` skips the load-time checks.

    Attributes
    ----------
    spec
        The validated definition (text as written and expanded expression trees).
    folder
        The model folder, or None for a model rebuilt from a dictionary.
    input_index
        For a model with m > 1 inputs: None for the whole model, or j for the single-input view
        :meth:`for_input` (input j's phi_u, bound, scale and network; A, B stay the whole
        model's). The single-input members (``phi_u``, ``u_bar``, ``target``...) need m = 1 or
        a view.
    """

    spec: ModelSpec
    folder: Path | None = None
    input_index: int | None = None
    A: np.ndarray = field(init=False, repr=False)
    B: np.ndarray = field(init=False, repr=False)
    target_expr: Expr = field(init=False, repr=False)
    target_gradient_exprs: tuple[Expr, ...] = field(init=False, repr=False)
    phi_x_inv_jacobian_exprs: tuple[tuple[Expr, ...], ...] = field(init=False, repr=False)
    _workspace: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        s = self.spec
        A, B = brunovsky(s.n) if s.m <= 1 else block_brunovsky(s.relative_degrees)
        set_ = object.__setattr__
        set_(self, "A", A)
        set_(self, "B", B)
        if self.input_index is not None and not 0 <= self.input_index < s.m:
            raise DimensionError(f"{s.source}: input {self.input_index}: the model has {s.m} input(s)")
        if s.m <= 1 or self.input_index is not None:
            sel = self._selected
            target = div(sel.phi_u, num(sel.u_scale))
            set_(self, "target_expr", target)
            set_(self, "target_gradient_exprs", tuple(diff(target, name) for name in s.network_inputs))
        else:  # the whole multi-input model: the target is per input (for_input(j))
            set_(self, "target_expr", None)
            set_(self, "target_gradient_exprs", ())
        set_(self, "phi_x_inv_jacobian_exprs", tuple(tuple(diff(e, x) for x in s.states) for e in s.phi_x_inv))
        set_(self, "_workspace", (readonly([float(x) for x in s.workspace_lower]), readonly([float(x) for x in s.workspace_upper])))

    # -- names and numbers -----------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def description(self) -> str:
        return self.spec.description

    @property
    def source(self) -> str:
        """Label of the definition file used in messages (e.g. ``models/quad1d/model.toml``)."""
        return self.spec.source

    @property
    def n(self) -> int:
        """Flat (and state) dimension."""
        return self.spec.n

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.spec.states

    @property
    def flat_names(self) -> tuple[str, ...]:
        return self.spec.flat

    @property
    def m(self) -> int:
        """Number of inputs (of the whole model; a view :meth:`for_input` has the same m)."""
        return max(self.spec.m, 1)

    @property
    def flat_inputs(self) -> tuple[str, ...]:
        """The flat inputs' names: ``("v",)`` or ``("v1", ..., "vm")``."""
        return self.spec.flat_inputs

    @property
    def relative_degrees(self) -> tuple[int, ...]:
        """The flat outputs' relative degrees (the blocks of A, B); ``(n,)`` for one input."""
        return self.spec.relative_degrees or (self.n,)

    @property
    def inputs(self) -> tuple[InputSpec, ...]:
        """The inputs' specifications, in order."""
        return self.spec.inputs

    @property
    def is_view(self) -> bool:
        """True for a single-input view of a multi-input model (:meth:`for_input`)."""
        return self.input_index is not None and self.spec.m > 1

    def for_input(self, j: int) -> FlatModel:
        """The single-input view of input ``j`` (the model itself when m = 1)."""
        if self.spec.m <= 1 and j == 0:
            return self
        return FlatModel(self.spec, self.folder, input_index=j)

    def views(self) -> tuple[FlatModel, ...]:
        """The single-input views of every input, in order (``(self,)`` when m = 1)."""
        return tuple(self.for_input(j) for j in range(self.m))

    @property
    def _selected(self) -> InputSpec:
        s = self.spec
        if self.input_index is not None:
            return s.inputs[self.input_index]
        if s.m <= 1:
            return s.inputs[0] if s.inputs else InputSpec(
                name=s.input_name, u_bar=s.u_bar, u_scale=s.u_scale, u_e=s.u_e, u_e_text=s.u_e_text,
                phi_u_text=s.phi_u_text, phi_u=s.phi_u, network=s.network)
        raise DimensionError(
            f"{s.source}: the model has {s.m} inputs ({', '.join(i.name for i in s.inputs)}): this needs one "
            f"input; use model.for_input(j)")

    @property
    def input_name(self) -> str:
        return self._selected.name

    @property
    def network_inputs(self) -> tuple[str, ...]:
        """Network input names in order (a subset of ``z1..zn`` in order, then ``v``)."""
        return self.spec.network_inputs

    @property
    def parameters(self) -> Mapping[str, Fraction]:
        return types.MappingProxyType(dict(self.spec.parameters))

    @property
    def u_bar_exact(self) -> Fraction:
        return self._selected.u_bar

    @property
    def u_scale_exact(self) -> Fraction:
        return self._selected.u_scale

    @property
    def u_e_exact(self) -> Fraction:
        return self._selected.u_e

    @property
    def u_bar(self) -> float:
        return float(self._selected.u_bar)

    @property
    def u_scale(self) -> float:
        return float(self._selected.u_scale)

    @property
    def u_e(self) -> float:
        return float(self._selected.u_e)

    @property
    def workspace(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) over the network inputs, as the nearest doubles (read-only arrays); the
        exact box is :attr:`workspace_exact`."""
        return self._workspace

    @property
    def workspace_exact(self) -> tuple[tuple[Fraction, ...], tuple[Fraction, ...]]:
        return self.spec.workspace_lower, self.spec.workspace_upper

    @property
    def network_path(self) -> Path:
        """The configured network file (it may not exist yet)."""
        p = Path(self._selected.network)
        return self.folder / p if self.folder is not None else p

    @property
    def network_paths(self) -> tuple[Path, ...]:
        """The configured network file of every input, in order."""
        return tuple(v.network_path for v in self.views())

    @property
    def config(self) -> str | None:
        return self.spec.config

    @property
    def config_names(self) -> tuple[str, ...]:
        return self.spec.config_names

    @property
    def gains_path(self) -> Path | None:
        """``gains.toml`` beside ``model.toml``, if the model folder has one."""
        if self.folder is None:
            return None
        p = self.folder / "gains.toml"
        return p if p.is_file() else None

    @property
    def gain_presets(self) -> Mapping[str, Mapping[str, Any]]:
        """``[gains.NAME]`` tables verbatim (numbers as ``int``/``Decimal``), read-only."""
        return types.MappingProxyType({k: types.MappingProxyType(dict(v)) for k, v in self.spec.gains.items()})

    # -- expressions -----------------------------------------------------------------------------
    @property
    def f_exprs(self) -> tuple[Expr, ...]:
        return self.spec.f

    @property
    def g_exprs(self) -> tuple[Expr, ...]:
        """The input vector field of a single-input model (m > 1: :attr:`g_rows`)."""
        if self.spec.m > 1:
            raise DimensionError(f"{self.source}: the model has {self.spec.m} inputs: g is a matrix (use g_rows)")
        return self.spec.g

    @property
    def g_rows(self) -> tuple[tuple[Expr, ...], ...]:
        """g(x) as n rows of m expressions."""
        return self.spec.g_rows or tuple((e,) for e in self.spec.g)

    @property
    def phi_x_exprs(self) -> tuple[Expr, ...]:
        return self.spec.phi_x

    @property
    def phi_x_inv_exprs(self) -> tuple[Expr, ...]:
        return self.spec.phi_x_inv

    @property
    def phi_u_expr(self) -> Expr:
        """phi_u with definitions inlined and parameters replaced by exact constants."""
        return self._selected.phi_u

    @property
    def phi_u_exprs(self) -> tuple[Expr, ...]:
        """Every input's phi_u_j, in order."""
        return tuple(i.phi_u for i in self.spec.inputs) or (self.spec.phi_u,)

    # -- numpy -----------------------------------------------------------------------------------
    def _rows(self, X: Any, d: int, what: str) -> tuple[np.ndarray, bool]:
        A = np.asarray(X, dtype=float)
        single = A.ndim == 1
        A = np.atleast_2d(A)
        check_shape(what, A.shape, (None, d))
        return A, single

    def _eval_columns(self, exprs: Sequence[Expr], env: Mapping[str, np.ndarray], N: int, what: str) -> np.ndarray:
        out = np.empty((N, len(exprs)))
        for k, e in enumerate(exprs):
            try:
                out[:, k] = np.broadcast_to(eval_numpy(e, env), (N,))
            except ExprDomainError as exc:
                raise ExprDomainError(f"{self.source}: {what}[{k}]: {exc}", subexpression=exc.subexpression, certain=exc.certain) from None
        return out

    def _eval_one(self, e: Expr, env: Mapping[str, np.ndarray], N: int, what: str) -> np.ndarray:
        try:
            return np.array(np.broadcast_to(eval_numpy(e, env), (N,)))
        except ExprDomainError as exc:
            raise ExprDomainError(f"{self.source}: {what}: {exc}", subexpression=exc.subexpression, certain=exc.certain) from None

    @staticmethod
    def _env(names: Sequence[str], X: np.ndarray) -> dict[str, np.ndarray]:
        """The columns of ``X`` by variable name."""
        return {name: X[:, k] for k, name in enumerate(names)}

    def _columns_at(self, X: Any, names: Sequence[str], d: int, what_in: str, exprs: Sequence[Expr],
                    what: str) -> np.ndarray:
        """``exprs`` at the rows of ``X`` (``d`` columns, the variables ``names``): (N x len(exprs)),
        or one row for a single point."""
        Xr, single = self._rows(X, d, what_in)
        out = self._eval_columns(exprs, self._env(names, Xr), Xr.shape[0], what)
        return out[0] if single else out

    def phi_u(self, Z: Any, V: Any) -> np.ndarray:
        """u = phi_u(z, v): Z (N x n), V (N,) -> (N,); a single point (n,), scalar -> 0-d array.
        With m > 1 inputs (a view): V (N x m) or (m,)."""
        Zr, single, env = self._zv_env(Z, V)
        out = self._eval_one(self.phi_u_expr, env, Zr.shape[0], "phi_u")
        return out[0] if single else out

    def phi_u_all(self, Z: Any, V: Any) -> np.ndarray:
        """Every input: Z (N x n), V (N x m) -> (N x m) (V may be (N,) when m = 1)."""
        Zr, single, env = self._zv_env(Z, V)
        names = [f"phi_u[{j}]" for j in range(self.m)]
        out = np.column_stack([self._eval_one(e, env, Zr.shape[0], w) for e, w in zip(self.phi_u_exprs, names)])
        return out[0] if single else out

    def _zv_env(self, Z: Any, V: Any) -> tuple[np.ndarray, bool, dict[str, np.ndarray]]:
        Zr, single = self._rows(Z, self.n, "Z")
        N = Zr.shape[0]
        env = self._env(self.flat_names, Zr)
        m = self.m
        if m == 1:
            env[FLAT_INPUT] = np.broadcast_to(np.asarray(V, dtype=float).reshape(-1), (N,))
        else:
            Vr = np.asarray(V, dtype=float)
            Vr = np.broadcast_to(Vr.reshape(-1, m) if Vr.ndim <= 1 else Vr, (N, m))
            for j, name in enumerate(self.flat_inputs):
                env[name] = Vr[:, j]
        return Zr, single, env

    def phi_x(self, Z: Any) -> np.ndarray:
        """x = phi_x(z): (N x n) -> (N x n)."""
        return self._columns_at(Z, self.flat_names, self.n, "Z", self.phi_x_exprs, "phi_x")

    def phi_x_inv(self, X: Any) -> np.ndarray:
        """z = phi_x_inv(x): (N x n) -> (N x n)."""
        return self._columns_at(X, self.state_names, self.n, "X", self.phi_x_inv_exprs, "phi_x_inv")

    def phi_x_inv_jacobian(self, X: Any) -> np.ndarray:
        """D(phi_x_inv)(x): (N x n) -> (N x n x n), entry [i, j] = d z_i / d x_j (symbolic)."""
        Xr, single = self._rows(X, self.n, "X")
        env = self._env(self.state_names, Xr)
        N = Xr.shape[0]
        out = np.stack(
            [self._eval_columns(row, env, N, f"D phi_x_inv[{i}]") for i, row in enumerate(self.phi_x_inv_jacobian_exprs)],
            axis=1,
        )
        return out[0] if single else out

    def f(self, X: Any) -> np.ndarray:
        """Drift f(x): (N x n) -> (N x n)."""
        return self._columns_at(X, self.state_names, self.n, "X", self.f_exprs, "dynamics.f")

    def g(self, X: Any) -> np.ndarray:
        """Input vector field g(x): (N x n) -> (N x n) (single input; m > 1: :meth:`g_matrix`)."""
        return self._columns_at(X, self.state_names, self.n, "X", self.g_exprs, "dynamics.g")

    def g_matrix(self, X: Any) -> np.ndarray:
        """g(x) for any m: (N x n) -> (N x n x m)."""
        Xr, single = self._rows(X, self.n, "X")
        env = self._env(self.state_names, Xr)
        N = Xr.shape[0]
        out = np.stack([self._eval_columns(row, env, N, f"dynamics.g[{i}]") for i, row in enumerate(self.g_rows)], axis=1)
        return out[0] if single else out

    def target(self, X: Any) -> np.ndarray:
        """phi_u / u_scale at rows X in network-input order (N x d) -> (N,): what the network
        approximates."""
        self._selected  # one input: the model itself (m = 1) or a view
        Xr, single = self._rows(X, len(self.network_inputs), "network input")
        out = self._eval_one(self.target_expr, self._env(self.network_inputs, Xr), Xr.shape[0], "phi_u/u_scale")
        return out[0] if single else out

    def target_gradient(self, X: Any) -> np.ndarray:
        """Gradient of phi_u / u_scale w.r.t. the network inputs: (N x d) -> (N x d)."""
        self._selected  # one input: the model itself (m = 1) or a view
        names = self.network_inputs
        return self._columns_at(X, names, len(names), "network input", self.target_gradient_exprs,
                                "grad(phi_u/u_scale)")

    # -- rigorous --------------------------------------------------------------------------------
    def input_box(self, lower: Sequence[Scalar], upper: Sequence[Scalar]) -> dict[str, Interval]:
        """Interval variables for a box over the network inputs (endpoints: floats are their exact
        binary value; ints, Fractions, decimal strings exact)."""
        d = len(self.network_inputs)
        if len(lower) != d or len(upper) != d:
            raise DimensionError(
                f"box: expected {d} lower and upper bounds ({', '.join(self.network_inputs)}), found {len(lower)}, {len(upper)}"
            )
        box = {}
        for name, lo, hi in zip(self.network_inputs, lower, upper):
            I = Interval.of(lo, hi)
            if I.lo > I.hi:
                raise InputError(f"box: lower bound of {name} exceeds its upper bound")
            box[name] = I
        return box

    def target_interval(self, lower: Sequence[Scalar], upper: Sequence[Scalar]) -> Interval:
        """Rigorous :class:`~verify.model.interval.Interval` enclosure of phi_u / u_scale over the box.

        Raises
        ------
        DomainError
            If phi_u may be undefined somewhere on the box (bisect and retry: enclosures of wide
            boxes overestimate).
        """
        self._selected  # one input: the model itself (m = 1) or a view
        return eval_interval(self.target_expr, self.input_box(lower, upper))

    def target_arb(self, lower: Sequence[Scalar], upper: Sequence[Scalar]) -> tuple[float, float]:
        """Outward-rounded float bounds (lo, hi) of phi_u / u_scale over the box."""
        return self.target_interval(lower, upper).bounds()

    def target_ball(self, lower: Sequence[Scalar], upper: Sequence[Scalar]) -> arb:
        """An ``arb`` ball containing phi_u / u_scale over the box."""
        return self.target_interval(lower, upper).ball()

    def target_gradient_interval(self, lower: Sequence[Scalar], upper: Sequence[Scalar]) -> tuple[Interval, ...]:
        """Rigorous enclosures of the partial derivatives of phi_u / u_scale over the box (for
        mean-value forms), one per network input."""
        self._selected  # one input: the model itself (m = 1) or a view
        box = self.input_box(lower, upper)
        return tuple(eval_interval(e, box) for e in self.target_gradient_exprs)

    # -- torch -----------------------------------------------------------------------------------
    def target_torch(self, X: torch.Tensor) -> torch.Tensor:
        """phi_u / u_scale for a torch tensor in network-input order (N x d) -> (N,)."""
        self._selected  # one input: the model itself (m = 1) or a view

        if X.ndim != 2 or X.shape[1] != len(self.network_inputs):
            raise DimensionError(f"network input: expected shape Nx{len(self.network_inputs)}, found {'x'.join(map(str, X.shape))}")
        env = {name: X[:, k] for k, name in enumerate(self.network_inputs)}
        out = eval_torch(self.target_expr, env)
        return out.expand(X.shape[0]) if out.ndim == 0 else out

    # -- serialisation ---------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A self-contained definition (for a certificate's ``system``): the schema of
        :mod:`verify.model.spec` with the selected configuration resolved, plus ``config`` and
        ``phi_u_expanded`` (phi_u with definitions inlined and parameters as exact decimals, an
        expression of the network inputs only)."""
        d = self.spec.to_dict()
        d["config"] = self.config
        if self.spec.multi_syntax:
            d["phi_u_expanded"] = [to_string(e) for e in self.phi_u_exprs]
        else:
            d["phi_u_expanded"] = to_string(self.phi_u_expr)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, source: str = "system", check: bool = True) -> FlatModel:
        """Rebuild a model from :meth:`to_dict` output (validated; ``check`` runs the load checks)."""
        if not isinstance(d, Mapping):
            raise InputError(f"{source}: expected an object, found {type(d).__name__}")
        raw = dict(d)
        config = raw.pop("config", None)
        expanded = raw.pop("phi_u_expanded", None)
        if config is not None and not isinstance(config, str):
            raise InputError(f"{source}: config: expected a string or null, found {config!r}")
        spec = build_spec(raw, source=source)
        spec = dataclasses.replace(spec, config=config)
        model = cls(spec, None)
        if expanded is not None:
            texts = expanded if spec.multi_syntax else [expanded]
            if not isinstance(texts, list) or len(texts) != model.m:
                raise InputError(f"{source}: phi_u_expanded: expected {model.m} expression(s)")
            for j, (text, want) in enumerate(zip(texts, model.phi_u_exprs)):
                field = f"phi_u_expanded[{j}]" if spec.multi_syntax else "phi_u_expanded"
                tree = parse(text, model.flat_names + model.flat_inputs, where=f"{source}: {field}")
                if tree != want:
                    raise InputError(
                        f"{source}: {field}: does not match {'inputs[%d].phi_u' % j if spec.multi_syntax else 'maps.phi_u'} "
                        f"with the given parameters (expected {to_string(want)!r})"
                    )
        if check:
            validate_model(model)
        return model

    @classmethod
    def define(cls, name: str, *, check: bool = True, **fields: Any) -> FlatModel:
        """A model built in Python: :func:`define_model` (the same keyword arguments).

        Parameters
        ----------
        name : str
            The system name.
        check : bool
            Run the load-time checks (default True).
        **fields
            The tables of ``model.toml`` as keyword arguments (:func:`verify.model.define.model_table`).

        Returns
        -------
        FlatModel
        """
        return define_model(name, check=check, **fields)

    def __repr__(self) -> str:
        cfg = f", config={self.config!r}" if self.config else ""
        if self.spec.m > 1:
            sel = f", input={self.inputs[self.input_index].name!r}" if self.input_index is not None else ""
            return f"FlatModel({self.name!r}, n={self.n}, m={self.m}, inputs={list(self.network_inputs)}{sel}{cfg})"
        return f"FlatModel({self.name!r}, n={self.n}, inputs={list(self.network_inputs)}{cfg})"


# ------------------------------------------------------------------------------------------------
# Checks
# ------------------------------------------------------------------------------------------------
def flatness_residual(model: FlatModel, Z: Any, V: Any) -> np.ndarray:
    """Relative defect of the flat maps at sample points, one value per point (0 = exact).

    For each z, v with x = phi_x(z), u = phi_u(z, v), the maximum of

    * ``|phi_x_inv(x) - z|_inf / max(|z|_inf, |x|_inf)`` and ``|phi_x(phi_x_inv(x)) - x|_inf / ...``;
    * ``|J(x) (f(x) + g(x) u) - (A z + B v)|_inf / s`` with J the symbolic Jacobian of phi_x_inv and
      s the largest of ``sum_j |J_ij| (|f_j| + |g_j u|) + |(Az + Bv)_i|`` (the size of the terms).
    """
    Zr = np.atleast_2d(np.asarray(Z, dtype=float))
    check_shape("Z", Zr.shape, (None, model.n))
    # one input is the case m = 1 of the same formulas: V is N x 1, g(x) n x 1
    N, m = Zr.shape[0], model.m
    Vr = np.broadcast_to(np.asarray(V, dtype=float).reshape(-1, m), (N, m))
    X = model.phi_x(Zr)
    Z2 = model.phi_x_inv(X)
    X2 = model.phi_x(Z2)
    tiny = np.finfo(float).tiny
    size = np.maximum(np.max(np.abs(Zr), axis=1), np.max(np.abs(X), axis=1)) + tiny
    r_maps = np.maximum(np.max(np.abs(Z2 - Zr), axis=1), np.max(np.abs(X2 - X), axis=1)) / size
    U = model.phi_u_all(Zr, Vr)
    J = model.phi_x_inv_jacobian(X)
    F, G = model.f(X), model.g_matrix(X)
    GU = np.einsum("nij,nj->ni", G, U)
    lhs = np.einsum("nij,nj->ni", J, F + GU)
    rhs = Zr @ model.A.T + Vr @ model.B.T
    GUabs = np.einsum("nij,nj->ni", np.abs(G), np.abs(U))
    terms = np.einsum("nij,nj->ni", np.abs(J), np.abs(F) + GUabs) + np.abs(rhs)
    r_dyn = np.max(np.abs(lhs - rhs), axis=1) / (np.max(terms, axis=1) + tiny)
    return np.maximum(r_maps, r_dyn)


def _sample_points(model: FlatModel, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Points in the workspace (flat coordinates outside the network inputs drawn from [-1, 1]);
    V is (count,) for one input, (count x m) for m > 1."""
    rng = np.random.default_rng(seed)
    lo, hi = model.workspace
    box = dict(zip(model.network_inputs, zip(lo, hi)))
    cols = []
    for name in model.flat_names + model.flat_inputs:
        a, b = box.get(name, (-1.0, 1.0))
        cols.append(rng.uniform(a, b, size=count))
    P = np.column_stack(cols)
    if model.m > 1:
        return P[:, : model.n], P[:, model.n:]
    return P[:, : model.n], P[:, model.n]


def _check_equilibrium(model: FlatModel) -> None:
    S = model.source
    zero = Interval.point(0)
    zenv = {name: zero for name in model.flat_names}
    try:
        xe = [eval_interval(e, zenv) for e in model.phi_x_exprs]
        xenv = dict(zip(model.state_names, xe))
        ues = [Interval.point(i.u_e) for i in model.inputs] or [Interval.point(model.u_e_exact)]
        from verify.model import interval as iv

        multi = model.spec.multi_syntax
        field = "u_e" if not multi else "inputs[*].u_e"
        for k, (fe, grow) in enumerate(zip(model.f_exprs, model.g_rows)):
            r = eval_interval(fe, xenv)
            for ge, ue in zip(grow, ues):
                r = iv.add(r, iv.mul(eval_interval(ge, xenv), ue))
            if not r.contains_zero():
                shown = ", ".join(f"{float(u.lo):.9g}" for u in ues)
                raise IllPosedError(
                    f"{S}: {field}: x_e = phi_x(0), u_e = {shown} is not an equilibrium: "
                    f"component {k} of f(x_e) + g(x_e) u_e lies in {r!r}"
                )
        env0 = {**zenv, **{name: zero for name in model.flat_inputs}}
        pus = [eval_interval(e, env0) for e in model.phi_u_exprs]
    except ExprDomainError as exc:
        raise DomainError(f"{S}: {field}: the maps are undefined at the origin: {exc}") from None
    for j, (pu, ue) in enumerate(zip(pus, ues)):
        if not (pu.lo <= ue.hi and ue.lo <= pu.hi):
            name = "phi_u" if not multi else f"inputs[{j}].phi_u"
            where = "u_e" if not multi else f"inputs[{j}].u_e"
            raise IllPosedError(f"{S}: {where}: {name}(0, 0) lies in {pu!r}, not equal to u_e = {float(ue.lo):.9g}")


def validate_model(model: FlatModel, *, flatness_samples: int = FLATNESS_SAMPLES, rtol: float = FLATNESS_RTOL) -> None:
    """The load-time checks (see the module docstring); raise a one-line error naming the file."""
    S = model.source
    lower, upper = model.workspace_exact
    for j, view in enumerate(model.views()):
        try:
            check_defined_on(view, lower, upper)
        except DomainError as exc:
            which = f" (inputs[{j}].phi_u)" if model.spec.multi_syntax else ""
            raise DomainError(f"{S}: {model.spec.workspace_field}{which}: {exc}") from None
    _check_equilibrium(model)
    if flatness_samples > 0:
        Z, V = _sample_points(model, flatness_samples)
        try:
            res = flatness_residual(model, Z, V)
        except DomainError as exc:
            raise DomainError(f"{S}: maps: undefined at a sample point of the workspace: {exc}") from None
        k = int(np.argmax(res))
        if not res[k] <= rtol:
            vk = list(np.atleast_1d(V[k]))
            pt = ", ".join(f"{n}={x:.6g}" for n, x in zip(model.flat_names + model.flat_inputs, list(Z[k]) + vk))
            raise IllPosedError(
                f"{S}: maps: phi_x, phi_x_inv, phi_u do not linearize the dynamics to z' = Az + Bv "
                f"(relative residual {res[k]:.3g} > {rtol:g} at {pt})"
            )


def define_model(name: str, *, check: bool = True, **fields: Any) -> FlatModel:
    """Build and validate a model given in Python, exactly as a model folder would be loaded.

    The keyword arguments mirror ``model.toml`` (:mod:`verify.model.spec`): ``states``, ``flat``
    (default z1..zn), ``u_bar``, ``u_scale``, ``u_e``, ``input``, ``network_inputs``,
    ``parameters``, ``definitions``, ``dynamics`` (``{"f": [...], "g": [...]}``), ``maps``
    (``{"phi_x": [...], "phi_x_inv": [...], "phi_u": ...}``), ``workspace`` (``{name: [lo, hi]}``),
    ``description``, ``network``, ``relative_degrees``, ``inputs`` (the ``[[inputs]]`` tables) and
    ``gains`` (``[gains.NAME]`` tables). Expressions are strings of the grammar or sympy
    expressions (printed by :func:`verify.model.define.sympy_to_grammar`); numbers are exact
    (strings, ints, Fractions, sympy rationals; floats are refused). See
    :mod:`verify.model.define` (also for why there is no ``from_control``).

    Parameters
    ----------
    name : str
        The system name.
    check : bool
        Run the load-time checks (phi_u defined on the workspace, equilibrium, flatness); default True.
    **fields
        The tables, as above (:func:`verify.model.define.model_table`).

    Returns
    -------
    FlatModel
        With no folder (``folder`` None): its gains come from :meth:`verify.Gain.from_matrices`,
        :func:`verify.lqr_gain`, :func:`verify.lmi_gain` or its ``gains`` tables.

    Raises
    ------
    InputError, DimensionError
        A malformed field (one line naming ``define_model('NAME')`` and the field), an unknown
        keyword, a float, an unsupported sympy object.
    IllPosedError, DomainError
        As for :func:`load_model`: a workspace that misses the origin, phi_u undefined on the
        workspace, maps that do not linearize the dynamics.
    """
    import inspect

    from verify.model.define import model_table

    allowed = [p for p in inspect.signature(model_table).parameters if p not in ("name", "source")]
    unknown = sorted(set(fields) - set(allowed))
    if unknown:
        raise InputError(f"define_model({name!r}): unknown keyword(s) {', '.join(unknown)} (expected: {', '.join(allowed)})")
    missing = [k for k in ("states", "network_inputs", "dynamics", "maps", "workspace") if k not in fields]
    if missing:
        raise InputError(f"define_model({name!r}): missing keyword(s) {', '.join(missing)}")
    if not isinstance(name, str):
        raise InputError(f"name: expected a string, found {type(name).__name__}")
    source = f"define_model({name!r})"
    raw = model_table(name, source=source, **fields)
    spec = build_spec(raw, source=source)
    model = FlatModel(spec, None)
    if check:
        validate_model(model)
    logger.debug("defined %r in Python", model)
    return model


# ------------------------------------------------------------------------------------------------
# Loading
# ------------------------------------------------------------------------------------------------
def shipped_models() -> tuple[str, ...]:
    """Names of the model folders shipped in ``<repo>/models``."""
    if not MODELS_DIR.is_dir():
        return ()
    return tuple(sorted(p.name for p in MODELS_DIR.iterdir() if (p / "model.toml").is_file()))


def _label(path: Path) -> str:
    root = MODELS_DIR.parent
    try:
        return path.resolve().relative_to(root).as_posix()
    except ValueError:
        return str(path)


def resolve_model_folder(name_or_path: str | Path) -> Path:
    """The folder of a shipped model name, or of a path to a folder (or its ``model.toml``)."""
    p = Path(name_or_path)
    plain = isinstance(name_or_path, str) and "/" not in name_or_path and "\\" not in name_or_path
    if plain and (MODELS_DIR / name_or_path / "model.toml").is_file():
        return MODELS_DIR / name_or_path
    if plain and not p.exists():
        known = ", ".join(shipped_models()) or "none"
        raise InputError(f"model: unknown model '{name_or_path}' (shipped: {known}; or give a path to a model folder)")
    if p.is_file() and p.name == "model.toml":
        return p.parent
    if not p.is_dir():
        raise InputError(f"model: {p}: no such model folder")
    if not (p / "model.toml").is_file():
        raise InputError(f"model: {p}: the folder has no model.toml")
    return p


def load_model(name_or_path: str | Path, *, config: str | None = None, check: bool = True) -> FlatModel:
    """Load and validate a model.

    Parameters
    ----------
    name_or_path
        A shipped model name (``"quad1d"``, ``"aircraft"``) or a path to a model folder.
    config
        A named configuration (``[configs.NAME]``: workspace and network file), or None for the
        defaults.
    check
        Run the load-time checks (definedness of phi_u on the workspace, equilibrium, flatness).

    Raises
    ------
    InputError, DimensionError
        Malformed model file (one line naming the file and field).
    IllPosedError, DomainError
        A workspace that misses the origin, phi_u undefined on the workspace, maps that do not
        linearize the dynamics.
    """
    folder = resolve_model_folder(name_or_path)
    path = folder / "model.toml"
    source = _label(path)
    raw = read_toml(path, source)
    extra: Mapping[str, Any] = {}
    gpath = folder / "gains.toml"
    if gpath.is_file():
        # gains.toml belongs to the gains module (verify.gains), which validates its other keys
        # (e.g. a default preset name); only its [gains.NAME] tables are exposed here.
        graw = read_toml(gpath, _label(gpath))
        g = graw.get("gains", {})
        if not isinstance(g, Mapping):
            raise InputError(f"{_label(gpath)}: gains: expected a table")
        extra = g
    spec = build_spec(raw, source=source, config=config, extra_gains=extra)
    model = FlatModel(spec, folder)
    if check:
        validate_model(model)
    logger.debug("loaded %r from %s", model, source)
    return model
