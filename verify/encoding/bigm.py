r"""The big-M MILP encoding of a ReLU network as a Pyomo block (in the manner of OMLT).

For a hidden neuron :math:`j` of layer :math:`k` with pre-activation

.. math::
    \hat z_j = w_j^\top h_{k-1} + b_j, \qquad h_0 = x,

and valid bounds :math:`l_j \le \hat z_j \le u_j` over the input box (from :mod:`verify.bounds`),
the post-activation :math:`z_j = \max(0, \hat z_j)` is encoded, for an *unstable* neuron
(:math:`l_j < 0 < u_j`), by

.. math::
    z_j \ge \hat z_j, \quad z_j \ge 0, \quad
    z_j \le \hat z_j - l_j (1 - \delta_j), \quad
    z_j \le u_j \delta_j, \quad \delta_j \in \{0, 1\},

(:math:`\delta_j = 1` iff the neuron is active), and, for a *stable* neuron, without a binary by

.. math::
    z_j = \hat z_j \ \text{(proven active, } l_j \ge 0\text{)}, \qquad
    z_j = 0 \ \text{(proven inactive, } u_j \le 0\text{)}.

The output is :math:`y = w_L^\top h_{L-1} + b_L`, with the inputs bounded by the box and
:math:`y` by the output bounds. The big-M constants :math:`l_j, u_j` are the computed finite bounds,
never placeholders; a bound that is too tight cuts feasible points off (the test suite seeds that
fault on purpose).

Objective-aware reduction (``objective_sense``). If the output is only ever *maximised*, a neuron
:math:`j` of the last hidden layer with output weight :math:`c_j < 0` needs no binary: relaxing
:math:`z_j = \max(0, \hat z_j)` to its epigraph :math:`z_j \ge \max(0, \hat z_j)`,
:math:`z_j \le \max(u_j, 0)` can only lower :math:`c_j z_j`, and every relaxed point is dominated
by the exact point with :math:`z_j = \max(0, \hat z_j)` (the same :math:`x`, since nothing else
depends on :math:`z_j`), so the maximum is unchanged. Likewise :math:`c_j > 0` for minimisation,
and :math:`c_j = 0` (no constraint at all) for either. The block's output then satisfies only
:math:`y \le f(x)` (resp. :math:`y \ge f(x)`), which is exact at the optimum and for nothing else.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
import pyomo.environ as pyo

from verify.bounds.types import NeuronBounds
from verify.errors import DimensionError, InputError
from verify.network.core import ReluNetwork

logger = logging.getLogger(__name__)

__all__ = [
    "FORMULATIONS",
    "EncodedNetwork",
    "add_cuts",
    "add_network_block",
    "encode_network",
    "add_partial_block",
    "ellipsoid_model",
    "epigraph_model",
    "neuron_model",
    "output_model",
]

Neuron = tuple[int, int]


@dataclass(frozen=True)
class EncodedNetwork:
    """Handles to the components of one encoded network (all live in ``block``).

    Attributes
    ----------
    block
        The Pyomo block (components ``inputs``, ``zhat``, ``z``, ``delta``, ``output`` and the
        constraints ``bigm_lower``, ``bigm_upper_active``, ``bigm_upper_inactive``, ``stable_active``,
        ``output_def``, ``link_inputs``, ``link_output``).
    inputs
        Input variables, in the order of ``net.inputs``, bounded by the box.
    output
        The output variable.
    pre_activations
        ``(layer, neuron) ->`` the Pyomo expression :math:`\\hat z_j` (hidden layers).
    activations
        ``(layer, neuron) ->`` the post-activation variable :math:`z_j` (fixed to 0 when proven
        inactive).
    binaries
        ``(layer, neuron) ->`` the binary :math:`\\delta_j`, only for neurons that have one: a
        branch-and-bound may fix them (``delta.fix(0/1)``) to select activation patterns.
    relaxed
        Neurons encoded by their epigraph only (``objective_sense`` reduction).
    """

    block: Any
    inputs: tuple[Any, ...]
    output: Any
    pre_activations: Mapping[Neuron, Any]
    activations: Mapping[Neuron, Any]
    binaries: Mapping[Neuron, Any]
    relaxed: frozenset[Neuron] = field(default_factory=frozenset)

    @property
    def n_binaries(self) -> int:
        """The number of binaries :math:`\\delta_j` in the block."""
        return len(self.binaries)


def _linear(coefs: np.ndarray, terms: Sequence[Any], const: float) -> Any:
    nz = [i for i in range(len(terms)) if coefs[i] != 0.0 and terms[i] is not None]
    if not nz:
        return float(const)
    return pyo.quicksum(float(coefs[i]) * terms[i] for i in nz) + float(const)


def _link_terms(name: str, given: Any, n: int) -> list[Any]:
    if given is None:
        return []
    if hasattr(given, "is_indexed") and given.is_indexed():
        items = [given[i] for i in given.index_set()]
    elif isinstance(given, (list, tuple)):
        items = list(given)
    else:  # one Pyomo variable/expression (or a number)
        items = [given]
    if len(items) != n:
        raise DimensionError(f"{name}: expected {n} Pyomo variables or expressions, found {len(items)}")
    return items


def _encode_hidden(
    blk: Any,
    net: ReluNetwork,
    bounds: NeuronBounds,
    n_layers: int,
    relaxed: frozenset[Neuron],
) -> tuple[list[Any], dict[Neuron, Any], dict[Neuron, Any], dict[Neuron, Any]]:
    """Encode hidden layers ``0..n_layers-1`` on ``blk``; return the last layer's activations."""
    lo_box, hi_box = bounds.input_lower, bounds.input_upper
    d = net.n_inputs
    blk.inputs = pyo.Var(range(d), bounds=lambda b, i: (float(lo_box[i]), float(hi_box[i])))
    neurons = [(k, j) for k in range(n_layers) for j in range(net.hidden_sizes[k])]
    unstable = [n for n in neurons if bounds.unstable[n[0]][n[1]] and n not in relaxed]
    blk.neurons = pyo.Set(initialize=neurons, dimen=2, ordered=True)
    blk.unstable = pyo.Set(initialize=unstable, dimen=2, ordered=True)

    def z_bounds(b: Any, k: int, j: int) -> tuple[float, float]:
        lk, uk = float(bounds.lower[k][j]), float(bounds.upper[k][j])
        if bounds.stable_active[k][j]:
            return lk, uk
        return 0.0, max(uk, 0.0)

    blk.z = pyo.Var(blk.neurons, bounds=z_bounds)
    blk.delta = pyo.Var(blk.unstable, within=pyo.Binary)
    blk.zhat = pyo.Expression(blk.neurons)
    blk.stable_active = pyo.ConstraintList()
    blk.bigm_lower = pyo.ConstraintList()
    blk.bigm_upper_active = pyo.ConstraintList()
    blk.bigm_upper_inactive = pyo.ConstraintList()
    pre: dict[Neuron, Any] = {}
    act: dict[Neuron, Any] = {}
    bins: dict[Neuron, Any] = {}
    h: list[Any] = [blk.inputs[i] for i in range(d)]
    for k in range(n_layers):
        W, bias = net.weights[k], net.biases[k]
        on, off = bounds.stable_active[k], bounds.stable_inactive[k]
        new_h: list[Any] = []
        for j in range(W.shape[0]):
            blk.zhat[k, j] = _linear(W[j], h, float(bias[j]))
            zhat, z = blk.zhat[k, j], blk.z[k, j]
            pre[(k, j)], act[(k, j)] = zhat, z
            lj, uj = float(bounds.lower[k][j]), float(bounds.upper[k][j])
            if off[j]:
                z.fix(0.0)
                new_h.append(None)
                continue
            new_h.append(z)
            if on[j]:
                blk.stable_active.add(z == zhat)
                continue
            blk.bigm_lower.add(z >= zhat)
            if (k, j) in relaxed:
                continue
            delta = blk.delta[k, j]
            bins[(k, j)] = delta
            blk.bigm_upper_active.add(z <= zhat - lj * (1 - delta))
            blk.bigm_upper_inactive.add(z <= uj * delta)
        h = new_h
    return h, pre, act, bins


def _handles(blk: Any, net: ReluNetwork, output: Any, pre: dict[Neuron, Any], act: dict[Neuron, Any],
             bins: dict[Neuron, Any], relaxed: frozenset[Neuron] = frozenset()) -> EncodedNetwork:
    """The :class:`EncodedNetwork` of an encoded block (read-only views of the neuron maps)."""
    return EncodedNetwork(
        block=blk,
        inputs=tuple(blk.inputs[i] for i in range(net.n_inputs)),
        output=output,
        pre_activations=MappingProxyType(pre),
        activations=MappingProxyType(act),
        binaries=MappingProxyType(bins),
        relaxed=relaxed,
    )


def _relaxable(net: ReluNetwork, bounds: NeuronBounds, sense: str | None) -> frozenset[Neuron]:
    if sense is None or not net.hidden_sizes:
        return frozenset()
    k = len(net.hidden_sizes) - 1
    c = net.weights[-1][0]
    out = set()
    for j in range(c.size):
        if not bounds.unstable[k][j]:
            continue
        if c[j] == 0.0 or (sense == "max" and c[j] < 0) or (sense == "min" and c[j] > 0):
            out.add((k, j))
    return frozenset(out)


def add_network_block(
    model_or_block: Any,
    name: str,
    net: ReluNetwork,
    bounds: NeuronBounds,
    *,
    inputs: Any = None,
    output: Any = None,
    objective_sense: Literal["max", "min"] | None = None,
) -> EncodedNetwork:
    r"""Add ``net`` to a Pyomo model as the block ``model_or_block.<name>`` (big-M formulation).

    The formulation is written out in the module docstring: for an unstable neuron
    :math:`z_j \ge \hat z_j`, :math:`z_j \ge 0`, :math:`z_j \le \hat z_j - l_j(1-\delta_j)`,
    :math:`z_j \le u_j \delta_j`, :math:`\delta_j \in \{0,1\}`; for a stable one
    :math:`z_j = \hat z_j` or :math:`z_j = 0`, no binary.

    Parameters
    ----------
    model_or_block
        A Pyomo ``ConcreteModel`` or block.
    name
        Name of the new block (must not exist yet).
    net
        The network.
    bounds
        Valid neuron bounds over the input box, for this network (:func:`verify.bounds.interval_bounds`
        or :func:`verify.bounds.lp_tightened_bounds`). The inputs are bounded by its box.
    inputs
        Optional Pyomo variables or expressions (a sequence or an indexed var, in the order of
        ``net.inputs``) linked to the block's inputs by equality constraints.
    output
        Optional Pyomo variable or expression linked to the block's output.
    objective_sense
        ``None`` (default): the exact graph of the network. ``'max'``/``'min'``: the block is only
        used to maximise/minimise its output, and neurons of the last hidden layer whose output
        weight makes the output monotone the right way get no binary (see the module docstring).

    Returns
    -------
    EncodedNetwork
    """
    if not isinstance(name, str) or not name.isidentifier():
        raise InputError(f"name: expected a Python identifier, found {name!r}")
    if model_or_block.component(name) is not None:
        raise InputError(f"name: the model already has a component '{name}'")
    _check_encoding_args(net, bounds, objective_sense)
    in_terms = _link_terms("inputs", inputs, net.n_inputs)
    out_terms = _link_terms("output", output, 1) if output is not None else []
    blk = pyo.Block(concrete=True)
    model_or_block.add_component(name, blk)
    return _encode(blk, name, net, bounds, in_terms, out_terms, objective_sense)


def _check_encoding_args(net: ReluNetwork, bounds: NeuronBounds, objective_sense: str | None) -> None:
    if not isinstance(net, ReluNetwork):
        raise InputError(f"net: expected a ReluNetwork, found {type(net).__name__}")
    if not isinstance(bounds, NeuronBounds):
        raise InputError(f"bounds: expected NeuronBounds, found {type(bounds).__name__}")
    bounds.check_network(net)
    if objective_sense not in (None, "max", "min"):
        raise InputError(f"objective_sense: expected None, 'max' or 'min', found {objective_sense!r}")


def _encode(blk: Any, name: str, net: ReluNetwork, bounds: NeuronBounds, in_terms: list[Any], out_terms: list[Any],
            objective_sense: str | None) -> EncodedNetwork:
    relaxed = _relaxable(net, bounds, objective_sense)
    L = len(net.hidden_sizes)
    h, pre, act, bins = _encode_hidden(blk, net, bounds, L, relaxed)
    blk.output = pyo.Var(bounds=(bounds.output_lower, bounds.output_upper))
    blk.output_def = pyo.Constraint(expr=blk.output == _linear(net.weights[-1][0], h, float(net.biases[-1][0])))
    if in_terms:
        blk.link_inputs = pyo.Constraint(range(net.n_inputs), rule=lambda b, i: b.inputs[i] == in_terms[i])
    if out_terms:
        blk.link_output = pyo.Constraint(expr=blk.output == out_terms[0])
    logger.debug(
        "encoded %s: %d neurons, %d binaries, %d relaxed", name, len(act), len(bins), len(relaxed)
    )
    return _handles(blk, net, blk.output, pre, act, bins, relaxed)


def encode_network(
    block: Any,
    net: ReluNetwork,
    bounds: NeuronBounds,
    *,
    objective_sense: Literal["max", "min"] | None = None,
) -> EncodedNetwork:
    """Encode ``net`` on an existing, empty Pyomo block (big-M formulation; the components are those
    of :func:`add_network_block`). Used by :class:`verify.encoding.block.NetworkBlock`, whose rule
    builds the block in place.

    Parameters
    ----------
    block : pyomo BlockData
        An empty block (no components named ``inputs``, ``z``, ``delta``, ``output``...).
    net : ReluNetwork
        The network.
    bounds : NeuronBounds
        Valid neuron bounds over the input box (the big-M constants).
    objective_sense : {None, "max", "min"}
        As for :func:`add_network_block` (default None: the exact graph).

    Returns
    -------
    EncodedNetwork
    """
    _check_encoding_args(net, bounds, objective_sense)
    return _encode(block, block.name, net, bounds, [], [], objective_sense)


def add_partial_block(
    model_or_block: Any,
    name: str,
    net: ReluNetwork,
    bounds: NeuronBounds,
    layer: int,
) -> tuple[EncodedNetwork, list[Any]]:
    """Encode hidden layers ``0..layer-1`` only and return the pre-activation expressions of
    layer ``layer`` (the output if ``layer`` is the last layer). Used for per-neuron MILP bounds.

    Parameters
    ----------
    model_or_block, name
        As for :func:`add_network_block`.
    net, bounds
        The network and valid neuron bounds for it.
    layer
        The layer whose pre-activations are returned (``0..len(net.weights) - 1``).

    Returns
    -------
    (EncodedNetwork, list)
        The block (``output`` is ``None``) and one Pyomo expression per neuron of ``layer``.
    """
    L = len(net.weights)
    if isinstance(layer, bool) or not isinstance(layer, int) or not 0 <= layer < L:
        raise InputError(f"layer: expected an integer in 0..{L - 1}, found {layer!r}")
    if model_or_block.component(name) is not None:
        raise InputError(f"name: the model already has a component '{name}'")
    bounds.check_network(net)
    blk = pyo.Block(concrete=True)
    model_or_block.add_component(name, blk)
    h, pre, act, bins = _encode_hidden(blk, net, bounds, layer, frozenset())
    W, bias = net.weights[layer], net.biases[layer]
    blk.target = pyo.Expression(range(W.shape[0]))
    for j in range(W.shape[0]):
        blk.target[j] = _linear(W[j], h, float(bias[j]))
    return _handles(blk, net, None, pre, act, bins), [blk.target[j] for j in range(W.shape[0])]


# ------------------------------------------------------------------------------------------------
# Whole models built on the block: the formulations the stages solve (solved by verify.solvers)
# ------------------------------------------------------------------------------------------------
def output_model(
    net: ReluNetwork,
    bounds: NeuronBounds,
    *,
    sense: Literal["min", "max"],
    objective_reduction: bool = True,
    cut: float | None = None,
) -> tuple[Any, EncodedNetwork]:
    r"""The MILP :math:`\min / \max\ y` over the big-M block of ``net`` on the box of ``bounds``.

    With ``cut`` the valid constraint :math:`y \ge \text{cut}` (max; :math:`y \le \text{cut}` for
    min) is added: a value known to be attained, minus a margin, so the optimum satisfies it.

    Parameters
    ----------
    net, bounds
        The network and valid neuron bounds over the box.
    sense
        ``'min'`` or ``'max'``.
    objective_reduction
        Build the block with ``objective_sense=sense`` (see the module docstring).
    cut
        The incumbent cut's right-hand side, or ``None`` for none.

    Returns
    -------
    (model, EncodedNetwork)
        The Pyomo model (block ``net``, objective ``obj``, optional ``incumbent_cut``) and its block.
    """
    m = pyo.ConcreteModel()
    nb = add_network_block(m, "net", net, bounds, objective_sense=sense if objective_reduction else None)
    m.obj = pyo.Objective(expr=nb.output, sense=pyo.maximize if sense == "max" else pyo.minimize)
    if cut is not None:
        if sense == "max":
            m.incumbent_cut = pyo.Constraint(expr=nb.output >= cut)
        else:
            m.incumbent_cut = pyo.Constraint(expr=nb.output <= cut)
    return m, nb


def neuron_model(
    net: ReluNetwork,
    bounds: NeuronBounds,
    layer: int,
    neuron: int,
    *,
    sense: Literal["min", "max"],
) -> tuple[Any, EncodedNetwork, float | None]:
    r"""The MILP :math:`\min / \max\ \hat z_j` of neuron ``(layer, neuron)`` over the big-M
    encoding of the layers before it (:func:`add_partial_block`).

    Parameters
    ----------
    net, bounds
        The network and valid neuron bounds over the box.
    layer, neuron
        The neuron (``layer`` = the last layer for the output).
    sense
        ``'min'`` or ``'max'``.

    Returns
    -------
    (model, EncodedNetwork, constant)
        ``constant`` is the value of the pre-activation when no active input reaches the neuron
        (then the model has no objective and need not be solved), else ``None``.

    Raises
    ------
    InputError
        ``neuron`` is not an index of the layer.
    """
    m = pyo.ConcreteModel()
    nb, targets = add_partial_block(m, "net", net, bounds, layer)
    if isinstance(neuron, bool) or not isinstance(neuron, (int, np.integer)) or not 0 <= neuron < len(targets):
        raise InputError(f"neuron: expected an integer in 0..{len(targets) - 1}, found {neuron!r}")
    target = targets[int(neuron)]
    if not isinstance(target, float) and target.polynomial_degree() == 0:
        target = float(pyo.value(target))
    if isinstance(target, float):  # no active input reaches this neuron: a constant
        return m, nb, target
    m.obj = pyo.Objective(expr=target, sense=pyo.maximize if sense == "max" else pyo.minimize)
    return m, nb, None


def ellipsoid_model(
    net: ReluNetwork,
    bounds: NeuronBounds,
    T: np.ndarray,
    box: np.ndarray,
    *,
    sign: int,
) -> tuple[Any, EncodedNetwork, list[Any]]:
    r"""The MILP :math:`\max\ s\,N(x)` s.t. :math:`x = T z`, :math:`|z_i| \le \text{box}_i`, over
    the big-M block (``objective_sense`` reduction) and a constraint list ``cuts`` to which
    :func:`add_cuts` adds :math:`a^\top z \le r` (the polyhedral outer approximation of an
    ellipsoid in :mod:`verify.level.inclusion`).

    Parameters
    ----------
    net, bounds
        The network and valid neuron bounds (valid where the encoding has to be exact).
    T
        The map ``x = T z`` (``net.n_inputs x n``).
    box
        Half-widths of the box of ``z`` (length ``n``).
    sign
        ``+1`` (maximise the output) or ``-1`` (minimise it).

    Returns
    -------
    (model, EncodedNetwork, z)
        The model, its block, and the variables ``z``.
    """
    n = T.shape[1]
    m = pyo.ConcreteModel()
    m.z = pyo.Var(range(n), bounds=lambda _m, i: (-float(box[i]), float(box[i])))
    x_exprs = []
    for row in T:
        nz = [i for i in range(n) if row[i] != 0.0]
        x_exprs.append(pyo.quicksum(float(row[i]) * m.z[i] for i in nz) if nz else 0.0)
    nb = add_network_block(m, "net", net, bounds, inputs=x_exprs, objective_sense="max" if sign > 0 else "min")
    m.cuts = pyo.ConstraintList()
    m.obj = pyo.Objective(expr=nb.output, sense=pyo.maximize if sign > 0 else pyo.minimize)
    return m, nb, [m.z[i] for i in range(n)]


def add_cuts(model: Any, z: Sequence[Any], cuts: Sequence[tuple[np.ndarray, float]]) -> None:
    r"""Add the cuts :math:`a^\top z \le r` to the constraint list ``model.cuts``.

    Parameters
    ----------
    model
        A model of :func:`ellipsoid_model`.
    z
        Its variables ``z``.
    cuts
        Pairs ``(a, r)``.
    """
    for a, rhs in cuts:
        nz = [i for i in range(len(z)) if a[i] != 0.0]
        model.cuts.add(pyo.quicksum(float(a[i]) * z[i] for i in nz) <= float(rhs))


def epigraph_model(
    net: ReluNetwork,
    bounds: NeuronBounds,
    T: np.ndarray,
    P: np.ndarray,
    half: np.ndarray | None,
    *,
    sign: float,
    beta: float,
) -> tuple[Any, list[Any]]:
    r"""The MIQP of eq:InvarianceMIQP in epigraph form, for one sign :math:`s`:

    .. math::
        \min_{z, t}\ t \quad\text{s.t.}\quad t \ge z^\top P z,\quad x = T z,\quad
        y = N(x)\ \text{(big-M)},\quad s\,y \ge \beta,\quad |z_i| \le \text{half}_i.

    Parameters
    ----------
    net, bounds
        The network and valid neuron bounds over the workspace box.
    T, P
        The input map and the (scaled) quadratic form.
    half
        Half-widths of the box of ``z``, or ``None`` for free ``z``.
    sign
        ``+1.0`` or ``-1.0``.
    beta
        The tightened bound.

    Returns
    -------
    (model, z)
        The model (quadratic constraint ``epigraph``: for a MIQP solver such as SCIP) and ``z``.
    """
    n = T.shape[1]
    m = pyo.ConcreteModel()
    zb = (lambda _m, i: (-float(half[i]), float(half[i]))) if half is not None else (lambda _m, i: (None, None))
    m.z = pyo.Var(range(n), bounds=zb)
    m.t = pyo.Var(bounds=(0.0, None))
    inputs = [sum(float(T[r, j]) * m.z[j] for j in range(n) if T[r, j] != 0.0) for r in range(T.shape[0])]
    blk = add_network_block(m, "net", net, bounds, inputs=inputs)
    m.epigraph = pyo.Constraint(expr=m.t >= sum(float(P[i, j]) * m.z[i] * m.z[j] for i in range(n) for j in range(n)))
    m.violation = pyo.Constraint(expr=sign * blk.output >= beta)
    m.obj = pyo.Objective(expr=m.t, sense=pyo.minimize)
    return m, [m.z[i] for i in range(n)]


#: Formulations by name (one for now; the dict is where alternatives go, as in OMLT).
FORMULATIONS = {"bigm": add_network_block}
