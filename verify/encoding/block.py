r"""The network as a Pyomo block for users' own optimisation models: :class:`NetworkBlock`.

In the manner of OMLT's ``OmltBlock``, a custom Pyomo block (declared with
:func:`pyomo.core.base.block.declare_custom_block`) that holds the big-M encoding of
:mod:`verify.encoding.bigm` over an input box::

    import pyomo.environ as pyo
    import verify

    m = pyo.ConcreteModel()
    m.net = verify.NetworkBlock(net, lower=[-3.2, -2.3, -1.6], upper=[3.2, 2.3, 1.6])
    m.obj = pyo.Objective(expr=m.net.output, sense=pyo.maximize)
    pyo.SolverFactory("appsi_highs").solve(m)

For every unstable hidden neuron (valid bounds :math:`l_j < 0 < u_j` of its pre-activation
:math:`\hat z_j` over the box) the block holds

.. math::
    z_j \ge \hat z_j, \quad z_j \ge 0, \quad z_j \le \hat z_j - l_j (1 - \delta_j), \quad
    z_j \le u_j \delta_j, \quad \delta_j \in \{0, 1\},

and for a stable neuron :math:`z_j = \hat z_j` (:math:`l_j \ge 0`) or :math:`z_j = 0`
(:math:`u_j \le 0`), no binary; the output is :math:`y = w_L^\top h_{L-1} + b_L`. The big-M
constants :math:`l_j, u_j` are computed, finite and valid (never placeholders such as
:math:`\pm 10^6`): by interval arithmetic with outward rounding (``bounds="interval"``) or
tightened by LPs over the triangle relaxation (``bounds="lp"``; smaller constants, a tighter
relaxation, the same feasible set). The encoding is exact: every feasible point has
``output == net(inputs)`` up to the solver's feasibility tolerance, so a user's constraints and
objective on ``inputs`` and ``output`` mean what they say. What a solver reports is the solver's
answer, not a certificate (certificates come from :func:`verify.certify`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from pyomo.core.base.block import BlockData, CustomBlock, declare_custom_block

from verify.bounds import NeuronBounds, interval_bounds, lp_tightened_bounds
from verify.encoding.bigm import EncodedNetwork, encode_network
from verify.errors import DimensionError, InputError
from verify.network.core import ReluNetwork

logger = logging.getLogger(__name__)

__all__ = ["BLOCK_FORMULATIONS", "NEURON_BOUNDS", "NetworkBlock", "NetworkBlockData"]

#: Formulations of :class:`NetworkBlock` by name (OMLT keeps a dict of them too). Only the big-M
#: formulation exists; the objective-aware reduction of :mod:`verify.encoding.bigm` is not offered
#: here because it is exact only at the optimum of one objective, which a user's model does not promise.
BLOCK_FORMULATIONS: dict[str, Callable[..., EncodedNetwork]] = {"bigm": encode_network}

#: How the big-M constants are computed, by name: ``net, lower, upper -> NeuronBounds``.
NEURON_BOUNDS: dict[str, Callable[[ReluNetwork, np.ndarray, np.ndarray], NeuronBounds]] = {
    "interval": lambda net, lo, hi: interval_bounds(net, lo, hi),
    "lp": lambda net, lo, hi: lp_tightened_bounds(net, lo, hi),
}


def _box(name: str, values: Any, d: int) -> np.ndarray:
    # Not verify.bounds.check_box, on purpose: the checks are the same (float vector of shape (d,),
    # finite; lower <= upper is checked by NetworkBlock after both corners), but the messages are
    # not, and tests pin both sets. This API addresses the user's arguments by position as they
    # wrote them ("lower: expected 3 numbers (one per network input)", "lower[1] = 3.0 exceeds
    # upper[1]": tests/api/test_block.py), check_box names the network's inputs ("lower: expected 2
    # entries (z1, v), found shape 3", "lower: exceeds upper at v (2.0 > 1.0)": tests/bounds,
    # tests/encoding). The block checks first, so its messages are the ones its users see; the
    # bounds stage then re-checks the same box with check_box (redundant, never looser).
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected {d} numbers, found {values!r}") from None
    if arr.shape != (d,):
        raise DimensionError(f"{name}: expected {d} numbers (one per network input), found shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: expected finite numbers, found {values!r}")
    return arr


@declare_custom_block(name="NetworkBlock")
class NetworkBlockData(BlockData):
    """The data of a :class:`NetworkBlock` (the block itself, for the scalar block users create).

    Attributes
    ----------
    inputs : pyomo Var
        Indexed by ``0..d-1`` in the order of ``network.inputs``, bounded by the box.
    output : pyomo Var
        The network's output, bounded by the computed output bounds.
    network : ReluNetwork
        The encoded network.
    neuron_bounds : NeuronBounds
        The valid pre-activation bounds used as big-M constants (``input_lower``/``input_upper``:
        the box; ``output_lower``/``output_upper``: the output's bounds).
    binaries : Mapping[tuple[int, int], pyomo Var]
        ``(layer, neuron) ->`` the binary :math:`\\delta_j` (1 iff active) of each unstable neuron.
    formulation : str
        The formulation's name (``"bigm"``).
    bounds_method : str
        How the neuron bounds were computed (``"interval"`` or ``"lp"``).
    encoded : EncodedNetwork
        Handles to every component (pre-activations, activations, binaries).
    """

    def _build(self, net: ReluNetwork, lower: np.ndarray, upper: np.ndarray, formulation: str, bounds: str) -> None:
        nb = NEURON_BOUNDS[bounds](net, lower, upper)
        enc = BLOCK_FORMULATIONS[formulation](self, net, nb)
        # plain attributes (none is a Pyomo component)
        self.network = net
        self.neuron_bounds = nb
        self.binaries = enc.binaries
        self.formulation = formulation
        self.bounds_method = bounds
        self.encoded = enc
        logger.debug("NetworkBlock %s: %s with %s bounds, %d binaries", self.name, formulation, bounds, enc.n_binaries)

    @property
    def input_lower(self) -> np.ndarray:
        """The box's lower corner (read-only), in the order of ``network.inputs``."""
        return self.neuron_bounds.input_lower

    @property
    def input_upper(self) -> np.ndarray:
        """The box's upper corner (read-only)."""
        return self.neuron_bounds.input_upper

    @property
    def output_bounds(self) -> tuple[float, float]:
        """Valid bounds ``(lower, upper)`` of the output over the box (those of :attr:`output`)."""
        return float(self.neuron_bounds.output_lower), float(self.neuron_bounds.output_upper)


_Generated: Any = globals()["NetworkBlock"]  # the component class declare_custom_block made
_Scalar: Any = globals()["ScalarNetworkBlock"]


def _network_block_new(cls: type, *args: Any, **kwargs: Any) -> Any:
    # every NetworkBlock is a scalar block: its positional argument is the network, not an index set
    return CustomBlock.__new__(_Scalar if cls is _Generated else cls)


def _network_block_init(
    self: Any,
    net: ReluNetwork,
    *,
    lower: Sequence[float] | np.ndarray | None = None,
    upper: Sequence[float] | np.ndarray | None = None,
    formulation: str = "bigm",
    bounds: str = "interval",
    name: str | None = None,
    doc: str | None = None,
) -> None:
    if not isinstance(net, ReluNetwork):
        raise InputError(f"net: expected a ReluNetwork (verify.load_network), found {type(net).__name__}")
    if formulation not in BLOCK_FORMULATIONS:
        raise InputError(f"formulation: unknown formulation {formulation!r} (choices: {', '.join(BLOCK_FORMULATIONS)})")
    if bounds not in NEURON_BOUNDS:
        raise InputError(f"bounds: unknown neuron bounds {bounds!r} (choices: {', '.join(NEURON_BOUNDS)})")
    if lower is None or upper is None:
        box = net.input_box
        if box is None:
            raise InputError("lower, upper: expected the input box (the network records no input_lower/input_upper)")
        lower = box[0] if lower is None else lower
        upper = box[1] if upper is None else upper
    lo, hi = _box("lower", lower, net.n_inputs), _box("upper", upper, net.n_inputs)
    if np.any(lo > hi):
        k = int(np.argmax(lo > hi))
        raise InputError(f"lower, upper: lower[{k}] = {lo[k]} exceeds upper[{k}] = {hi[k]}")
    # the rule runs when the block is constructed (at once on a ConcreteModel)
    kwargs: dict[str, Any] = {"rule": lambda b: b._build(net, lo, hi, formulation, bounds)}
    if name is not None:
        kwargs["name"] = name
    if doc is not None:
        kwargs["doc"] = doc
    CustomBlock.__init__(self, **kwargs)


_Generated.__new__ = staticmethod(_network_block_new)
_Generated.__init__ = _network_block_init
_Generated.__doc__ = r"""A ReLU network as a Pyomo block (big-M MILP encoding) over an input box.

    Parameters
    ----------
    net : ReluNetwork
        The network (:func:`verify.load_network`).
    lower, upper : sequence of float, optional
        The input box, one number per network input in the order of ``net.inputs``; default: the
        network's recorded ``input_lower``/``input_upper``.
    formulation : str
        ``"bigm"`` (the only one; :data:`BLOCK_FORMULATIONS`).
    bounds : str
        How the big-M constants are computed: ``"interval"`` (interval arithmetic, outward
        rounding; default) or ``"lp"`` (LP-tightened, smaller constants).
    name, doc : str, optional
        Passed to Pyomo's block.

    Attributes
    ----------
    inputs : pyomo Var
        Indexed by ``0..d-1`` (``net.inputs`` order), bounded by the box.
    output : pyomo Var
        The output, bounded by the computed output bounds.
    neuron_bounds : NeuronBounds
        The bounds used as big-M constants.
    binaries : Mapping[tuple[int, int], pyomo Var]
        ``(layer, neuron) ->`` binary of each unstable neuron.
    formulation : str
        The formulation's name.
    bounds_method : str
        ``"interval"`` or ``"lp"``.
    network : ReluNetwork
        The encoded network.

    Raises
    ------
    InputError
        Not a network, an unknown formulation or bound method (the message names the choices), a
        box of the wrong size, not finite or with lower > upper.

    Notes
    -----
    Every instance is a scalar block (the positional argument is the network, not an index set):
    ``NetworkBlock(net, ...)`` returns a ``ScalarNetworkBlock``. The formulation is written out in
    :mod:`verify.encoding.block`'s docstring.
    """

NetworkBlock: Any = _Generated
ScalarNetworkBlock: Any = _Scalar
IndexedNetworkBlock: Any = globals()["IndexedNetworkBlock"]
