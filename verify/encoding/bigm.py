r"""The big-M MILP encoding of a ReLU network as a Pyomo block (in the manner of OMLT).

For a hidden neuron :math:`j` of layer :math:`k` with pre-activation

.. math::
    \hat z_j = w_j^\top h_{k-1} + b_j, \qquad h_0 = x,

and valid bounds :math:`l_j \le \hat z_j \le u_j` over the input box (from :mod:`verify.bounds.core`),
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

from verify.bounds.core import NeuronBounds
from verify.errors import DimensionError, InputError
from verify.network.core import ReluNetwork

logger = logging.getLogger(__name__)

__all__ = ["FORMULATIONS", "NetworkBlock", "add_network_block"]

Neuron = tuple[int, int]


@dataclass(frozen=True)
class NetworkBlock:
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
        ``(layer, neuron) -> `` the Pyomo expression :math:`\\hat z_j` (hidden layers).
    activations
        ``(layer, neuron) -> `` the post-activation variable :math:`z_j` (fixed to 0 when proven
        inactive).
    binaries
        ``(layer, neuron) -> `` the binary :math:`\\delta_j`, only for neurons that have one: a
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
) -> NetworkBlock:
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
        Valid neuron bounds over the input box, for this network (:func:`verify.bounds.core.interval_bounds`
        or :func:`verify.bounds.core.lp_tightened_bounds`). The inputs are bounded by its box.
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
    NetworkBlock
    """
    if not isinstance(name, str) or not name.isidentifier():
        raise InputError(f"name: expected a Python identifier, found {name!r}")
    if model_or_block.component(name) is not None:
        raise InputError(f"name: the model already has a component '{name}'")
    if not isinstance(net, ReluNetwork):
        raise InputError(f"net: expected a ReluNetwork, found {type(net).__name__}")
    if not isinstance(bounds, NeuronBounds):
        raise InputError(f"bounds: expected NeuronBounds, found {type(bounds).__name__}")
    bounds.check_network(net)
    if objective_sense not in (None, "max", "min"):
        raise InputError(f"objective_sense: expected None, 'max' or 'min', found {objective_sense!r}")
    in_terms = _link_terms("inputs", inputs, net.n_inputs)
    out_terms = _link_terms("output", output, 1) if output is not None else []

    blk = pyo.Block(concrete=True)
    model_or_block.add_component(name, blk)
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
    return NetworkBlock(
        block=blk,
        inputs=tuple(blk.inputs[i] for i in range(net.n_inputs)),
        output=blk.output,
        pre_activations=MappingProxyType(pre),
        activations=MappingProxyType(act),
        binaries=MappingProxyType(bins),
        relaxed=relaxed,
    )


def add_partial_block(
    model_or_block: Any,
    name: str,
    net: ReluNetwork,
    bounds: NeuronBounds,
    layer: int,
) -> tuple[NetworkBlock, list[Any]]:
    """Encode hidden layers ``0..layer-1`` only and return the pre-activation expressions of
    layer ``layer`` (the output if ``layer`` is the last layer). Used for per-neuron MILP bounds."""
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
    nb = NetworkBlock(
        block=blk,
        inputs=tuple(blk.inputs[i] for i in range(net.n_inputs)),
        output=None,
        pre_activations=MappingProxyType(pre),
        activations=MappingProxyType(act),
        binaries=MappingProxyType(bins),
    )
    return nb, [blk.target[j] for j in range(W.shape[0])]


#: Formulations by name (one for now; the dict is where alternatives go, as in OMLT).
FORMULATIONS = {"bigm": add_network_block}
