"""The certificate's ReLU network with exact rational weights, its exact forward pass, its
``arb`` forward pass and the enclosure of its Clarke generalised gradient over a box."""

from __future__ import annotations

from fractions import Fraction as Q
from typing import Any

from flint import arb, arb_mat, fmpq

from .numbers import MAX_LAYERS, MAX_NEURONS, CheckFailure, ball, exact, mat, vec


class Net:
    """The certificate's network with exact rational weights."""

    def __init__(self, d: Any) -> None:
        if not isinstance(d, dict) or not isinstance(d.get("inputs"), list) or not isinstance(d.get("layers"), list):
            raise CheckFailure("structure", "network: expected 'inputs' and 'layers'")
        if not all(isinstance(s, str) for s in d["inputs"]):
            raise CheckFailure("structure", "network.inputs: expected a list of names")
        self.inputs = list(d["inputs"])
        self.W: list[list[list[Q]]] = []
        self.b: list[list[Q]] = []
        fan = len(self.inputs)
        layers = d["layers"]
        if not 1 <= len(layers) <= MAX_LAYERS:
            raise CheckFailure("structure", f"network.layers: expected 1 to {MAX_LAYERS} layers")
        widths = [len(w) if isinstance(layer, dict) and isinstance(w := layer.get("weight"), list) else 0 for layer in layers]
        if sum(widths[:-1]) > MAX_NEURONS or fan > MAX_NEURONS:
            raise CheckFailure("structure", f"network: more than {MAX_NEURONS} hidden neurons or inputs")
        for k, layer in enumerate(layers):
            if not isinstance(layer, dict) or set(layer) != {"weight", "bias"}:
                raise CheckFailure("structure", f"network.layers[{k}]: expected an object with 'weight' and 'bias' only")
            w = layer.get("weight")
            if not isinstance(w, list) or not w:
                raise CheckFailure("structure", f"network.layers[{k}].weight: expected a matrix")
            self.W.append(mat(w, len(w), fan, f"network.layers[{k}].weight"))
            self.b.append(vec(layer.get("bias"), len(w), f"network.layers[{k}].bias"))
            fan = len(w)
        if fan != 1 or not self.W:
            raise CheckFailure("structure", "network: the last layer must have one output")
        self.Wa = [[[exact(x) for x in row] for row in W] for W in self.W]
        self.ba = [[exact(x) for x in b] for b in self.b]
        self._Wm: list[arb_mat] | None = None

    def __getstate__(self) -> dict[str, Any]:
        # pickled for a worker process (``--jobs``): the exact weights; the balls are rebuilt
        return {"inputs": self.inputs, "W": self.W, "b": self.b}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.inputs, self.W, self.b = state["inputs"], state["W"], state["b"]
        self.Wa = [[[exact(x) for x in row] for row in W] for W in self.W]
        self.ba = [[exact(x) for x in b] for b in self.b]
        self._Wm = None

    @property
    def hidden(self) -> list[int]:
        return [len(b) for b in self.b[:-1]]

    def forward(self, x: list[Q]) -> Q:
        """The exact output N(x) at a rational point."""
        h = x
        for k, (W, b) in enumerate(zip(self.W, self.b)):
            h = [sum((w * v for w, v in zip(row, h)), bj) for row, bj in zip(W, b)]
            if k < len(self.W) - 1:
                h = [max(v, Q(0)) for v in h]
        return h[0]

    def forward_arb(self, x: list[Q]) -> arb:
        """Enclosure of N(x) in ball arithmetic (a ReLU of a ball that may straddle 0 is
        enclosed by the union of the ball's non-negative part and 0)."""
        h = arb_mat([[exact(v)] for v in x])
        Wm = self._mats()
        last = len(Wm) - 1
        for k, W in enumerate(Wm):
            pre = W * h
            if k == last:
                return pre[0, 0] + self.ba[k][0]
            h = arb_mat([[_relu(pre[r, 0] + bj)] for r, bj in enumerate(self.ba[k])])
        raise AssertionError("unreachable")

    def clarke(self, lo: list[Q], hi: list[Q]) -> list[arb]:
        """Enclosure of the Clarke generalized gradient of N over the box [lo, hi]: each neuron's
        derivative factor is 1 where its pre-activation ball is certainly positive, 0 where it is
        certainly non-positive, and the interval [0, 1] otherwise (always a valid enclosure).
        Matrix products in ``arb_mat`` (ball arithmetic, outward rounded)."""
        Wm = self._mats()
        J: arb_mat | None = None  # Jacobian of the current layer w.r.t. the inputs
        for W, pre in zip(Wm, self.pre_intervals(lo, hi)):
            Jk = W if J is None else W * J
            D = arb_mat(len(pre), len(pre))
            for r, p in enumerate(pre):
                D[r, r] = _ONE if p > 0 else _ZERO if p <= 0 else _UNIT
            J = D * Jk
        Jo = Wm[-1] if J is None else Wm[-1] * J
        return [Jo[0, c] for c in range(len(lo))]

    def pre_intervals(self, lo: list[Q], hi: list[Q]) -> list[list[arb]]:
        """Enclosures of every hidden neuron's pre-activation over the box [lo, hi] (interval
        propagation, layer by layer; valid on every activation piece of the box)."""
        Wm = self._mats()
        h = arb_mat([[ball(a, b)] for a, b in zip(lo, hi)])
        out: list[list[arb]] = []
        for k, W in enumerate(Wm[:-1]):
            pre = W * h
            ps = [pre[r, 0] + bj for r, bj in enumerate(self.ba[k])]
            out.append(ps)
            h = arb_mat([[_relu(p)] for p in ps])
        return out

    def _mats(self) -> list[arb_mat]:
        if self._Wm is None:
            self._Wm = [arb_mat(W) for W in self.Wa]
        return self._Wm

    def pre_forms(self, k: int, post: arb_mat | None, mid: list[arb]) -> arb_mat:
        """Affine forms of the pre-activations of layer ``k`` around the point ``mid``: row ``r``
        is ``(c, a_1, ..., a_d)`` with ``pre_r(x) = c + sum_i a_i (x_i - mid_i)``, valid where the
        post-activation forms of layer ``k - 1`` are ``post`` (rows of the same shape; ``None`` for
        ``k = 0``: the inputs themselves)."""
        Wm = self._mats()
        d = len(mid)
        if post is None:
            post = arb_mat([[mid[i]] + [_ONE if j == i else _ZERO for j in range(d)] for i in range(d)])
        F = Wm[k] * post
        for r, bj in enumerate(self.ba[k]):
            F[r, 0] = F[r, 0] + bj
        return F


def forms_range(F: arb_mat, r: int, rad: list[arb]) -> tuple[arb, arb]:
    """Balls containing the least and the largest value over the box ``mid +- rad`` of the affine
    form in row ``r`` of ``F`` (see :meth:`Net.pre_forms`)."""
    s = _ZERO
    for i, ri in enumerate(rad):
        s += abs(F[r, i + 1]) * ri
    return F[r, 0] - s, F[r, 0] + s


_ONE, _ZERO = arb(1), arb(0)
_UNIT = arb(fmpq(1, 2), fmpq(1, 2))  # a ball containing [0, 1]


def _relu(v: arb) -> arb:
    if v >= 0:
        return v
    if v <= 0:
        return _ZERO
    return _ZERO.union(v.upper())  # [0, sup v] contains max(v, 0) for every v in the ball
