"""The trusted kernel: re-validates a certificate from its own data, exactly.

Imports only the standard library and python-flint (``arb`` balls with outward rounding). It
shares no code with the modules that produced the certificate: it re-parses the expressions of the
system, re-builds every constraint from the network weights, and accepts a claim only if every
link below holds. Numbers mean exactly what they spell (a JSON number or decimal string is that
decimal, ``"p/q"`` is that ratio). Modules: :mod:`.numbers` (strict reader, limits, exact linear
algebra), :mod:`.expr` (expressions in ``arb``), :mod:`.network`, :mod:`.system` (the embedded model
and the linearisation test), :mod:`.schema` (the fields each format may carry).

What a ``"verified"`` network certificate claims
-------------------------------------------------
With T the map from z to the network inputs (rows of the identity and K), Z_w the workspace box,
N the network and beta = u_bar/u_scale - epsilon, for the exact numbers written:

(a) P = P' is positive definite, kappa > 0, and (A+BK)'P + P(A+BK) + kappa P <= 0, so
    V(z) = z'Pz satisfies dV/dt <= -kappa V along z' = (A+BK) z and every E(P, c) is invariant;
(b) phi_u is defined on Z_w and sup over Z_w of |phi_u/u_scale - N| <= epsilon;
(c) level > 0 and E(P, level) = {z : z'Pz <= level} lies in {z : Tz in Z_w, |N(Tz)| <= beta};
hence every z of E(P, level) satisfies |phi_u(z, Kz)| <= u_bar, and E(P, level) is invariant.
(d) ``epsilon_lower`` and ``level_upper``, when given, are attained at their points.
Tested, not proven: f, g, phi_x, phi_x_inv linearise the system (link ``system``), which carries
the claim to x = phi_x(z).

Why level > 0 is required: the inclusion leaves prove z'Pz >= level on every closed violation
piece, so the open set {z'Pz < level} misses the violation set. For level > 0, E(P, level) is the
closure of that open set; a point of E(P, level) with |N(Tz)| > beta would, by continuity of N,
have points t z (t < 1, t z'Pz < level) with |N| > beta nearby: impossible. For level = 0 the open
set is empty and nothing is proven about the origin, so a level of 0 is rejected (and the origin
is checked exactly in any case: 0 in Z_w and |N(0)| <= beta).

Links, in the order they are checked (the first that fails is reported):

1. ``structure``   the fields of the format (nothing unknown outside ``summary``), shapes, names,
                   limits; failures here mean "not a certificate" (exit 2), all others exit 1.
2. ``system``      duplicated values agree exactly (u_bar, u_scale, workspace, network inputs,
                   model name); A, B are the Brunovsky chain.
3. ``gain``        P symmetric positive definite; kappa > 0; decay condition (exact).
4. ``bound``       beta > 0; epsilon >= 0; level > 0; the origin in Z_w and |N(0)| <= beta.
5. ``faces``       ``level * a'P^-1 a <= b^2`` for every workspace face ``a'z = b`` (exact).
6. ``system``      the linearisation test (see :mod:`.system`).
7. ``epsilon``     the box tree tiles the workspace (pre-order bisection, complete by construction);
                   on each leaf box ``B`` the mean-value enclosure
                   ``|g(m)| + sum_i |dg_i(B)| r_i <= epsilon`` of ``g = phi_u/u_scale - N``, with
                   ``dg(B)`` from forward-mode ``arb`` differentiation of phi_u and the Clarke
                   gradient enclosure of ``N`` (Lebourg's mean-value theorem). Each evaluation
                   checks the domain of every function (phi_u must be defined on the whole box).
   7b. A leaf may instead be ``{"taylor": [phase tree]}``, the second-order rule. With
                   ``m`` the box's midpoint, ``r`` its half-widths and ``t = phi_u/u_scale``:
                   ``t(x) = t(m) + grad t(m) (x - m) + R(x)``, ``|R| <= rho = 1/2 sum_ij
                   |H_ij(B)| r_i r_j`` (Taylor, ``H(B)`` the forward-mode ``arb`` Hessian over the
                   box). The phase tree splits neurons, layer by layer, into activation pieces of
                   the box: a node ``{"split": [k, j]}`` has the children ``pre <= 0`` (first in
                   pre-order) and ``pre >= 0`` of neuron ``j`` of layer ``k``, whose affine form
                   on the piece gives the split row. Before it the layers below ``k`` are closed
                   (layers are split in order, a neuron at most once on a path): each of their
                   neurons not split on the path must have a sign proven over the box, by interval
                   propagation through the network or by the range over the box of its affine
                   form on the piece (``arb``). A leaf closes every layer, so ``N`` is affine on
                   its piece, ``N(x) = n0 + n (x - m)``. A leaf
                   ``{"y+": y, "y-": y'}`` carries one multiplier ``>= 0`` per split row
                   ``a_k (x - m) <= b_k`` on its path (in path order), and for each sign ``s``
                   (``y`` for +1, ``y'`` for -1) ``s (t(m) - n0) + sum_k y_k b_k + sum_i |s (grad
                   t(m)_i - n_i) - sum_k y_k a_ki| r_i + rho <= epsilon`` (weak duality with the
                   box kept as the domain: valid for any ``y >= 0``; evaluated in ``arb``).
                   The bound converges quadratically in the box size, kinks included.
8. ``inclusion``   the activation tree covers every sign pattern (each node splits one neuron into
                   ``pre <= 0`` / ``pre >= 0``; a layer may be split only once the layers before it
                   are fixed); each leaf carries multipliers ``y >= 0`` for its rows ``M z <= m``
                   and ``-m'y - 1/4 (M'y)' P^-1 (M'y) >= level`` (weak duality: a lower bound of
                   ``z'Pz`` on the leaf, exact in rationals, valid for any ``y >= 0``).
9. ``witnesses``   ``epsilon_lower`` and ``level_upper`` re-evaluate as claimed.

Format 3: m inputs, one network per input (docs/multi_input.md)
-----------------------------------------------------------------
A ``flatcert-certificate/3`` certificate (:class:`MultiCertificate`) has one object per input in
``constraints`` (input j's ``input`` name, ``network`` N_j, ``u_bar``, ``u_scale``, ``epsilon``,
``epsilon_lower`` and ``proof`` with its two trees) and no top-level ``network``, ``u_bar``,
``u_scale``, ``epsilon``, ``epsilon_lower``, ``proof`` or ``method``. With B (n x m), K (m x n)
and T (identity rows for the z's, row j of K for v_j; the flat inputs are ``v`` for m = 1 and
``v1..vm`` otherwise), it claims (a) as above for A + BK, and for every j (b_j) phi_u_j is defined
on Z_w and sup over Z_w of |phi_u_j/u_scale_j - N_j| <= epsilon_j, and (c) level > 0 and
E(P, level) lies in {z : Tz in Z_w} and in every {z : |N_j(Tz)| <= beta_j}; hence every z of
E(P, level) satisfies |phi_u_j(z, Kz)| <= u_bar_j for all j. The links run as above, each
per-constraint one over the constraints in order, its failures naming the constraint
(``constraints[1].proof.epsilon_tree[17]: ...``, ``constraints[0]: leaf box ...``):

* ``structure``: the fields of :mod:`.schema` (format 3); shapes A n x n, B n x m, K m x n,
  P n x n; exactly m constraints (m = ``len(system.inputs)``; with ``system`` null, the number of
  constraints, 1 <= m <= n); every network's inputs distinct names in the order z1..zn, flat inputs.
* ``system``: every ``constraints[j].network.inputs`` equals ``system.network_inputs``;
  ``constraints[j].input``, ``u_bar``, ``u_scale`` equal ``system.inputs[j]``'s (exactly);
  ``system.workspace`` equals ``workspace``, ``system.name`` equals ``model``; A, B are the block
  Brunovsky form of ``system.relative_degrees`` (a chain per block, B's one at (last row of block
  j, column j)). With ``system`` null (an abstract problem, as in format 2: only a refutation or
  "inconclusive" can be checked) the blocks are read from B (one 1 per column, on increasing rows
  ending on row n) and A must be their chains; the networks' inputs must agree with each other
  and the inputs' names be distinct.
* ``bound``: epsilon_j >= 0 and beta_j > 0 for every j, level > 0, 0 in Z_w, |N_j(0)| <= beta_j.
* ``faces``: once, for the shared workspace and T.
* ``system`` (test): the linearisation test with m inputs (``dynamics.g`` has n rows of m
  expressions; free-v points draw each flat input that is a network input from its range).
* ``epsilon``, ``inclusion``: items 7 and 8 for each constraint (target phi_u_j/u_scale_j,
  network N_j, beta_j; the common level).
* ``witnesses``: each ``constraints[j].epsilon_lower`` for input j; ``level_upper.point`` on or
  outside the workspace or with |N_j(Tz)| >= beta_j for some j.

A refuted format-3 certificate's counterexample also names its constraint, ``"input": j``
(0-based): ``epsilon``, the error of input j at the point exceeds epsilon_j; ``inclusion``, the
point is in E(P, level) and outside the workspace or |N_j(Tz)| > beta_j. The summary of a verified
one lists ``inputs`` (the names) and per-constraint ``epsilon_leaves`` and ``inclusion_leaves``
(with ``epsilon_leaves_total``, ``inclusion_leaves_total``).

A certificate with ``"method": "direct"`` has no network, workspace or epsilon (see
:class:`DirectCertificate`): its links are ``gain``, ``bound``, ``direct`` (a box tree on phi_u
itself covering E(P, level)), ``system`` and ``witnesses``.

Row order of a leaf (the multipliers follow it): the path's split constraints in path order, then
for each network input ``i`` the rows ``(Tz)_i <= upper_i`` and ``-(Tz)_i <= -lower_i``, then for a
fully fixed leaf the output row ``-s (c'z) <= s c_0 - beta`` (one multiplier list per sign
``s = +1`` in ``"y+"`` and ``s = -1`` in ``"y-"``). A partially fixed leaf has one list ``"y"``
bounding ``z'Pz`` on the whole leaf.

Formats: ``flatcert-certificate/2`` (current for one input), ``flatcert-certificate/3`` (m
inputs, above) and ``flatcert-certificate/1`` (still checked; its few descriptive fields outside
``summary`` are declared informational in :mod:`.schema`). :class:`Certificate` (formats 1 and 2)
is itself its one :class:`Constraint`; :class:`MultiCertificate` holds one
:class:`InputConstraint` per input, and both share the gain and face links (``_ClosedLoop``).

Deliberate copies: the kernel keeps its own expression parser and ``arb`` evaluator
(:mod:`.expr`, beside :mod:`verify.model.expr` and :mod:`verify.epsilon.program`), its own strict
JSON reader and limits (:mod:`.numbers`, beside :mod:`verify.files.jsonio` and
:mod:`verify.numeric.limits`, whose values a test keeps equal), its own exact linear algebra and
network forward pass. Sharing them with the producing code would make the checker trust the code
it checks. The sharing goes one way only: the box search (:mod:`verify.epsilon.taylor`) has the
kernel's own rule evaluate the second-order leaves it proposes (:class:`LeafRules`), so that the
bound it publishes is the one checked; the finished certificate is checked in full all the same.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext
from fractions import Fraction as Q
from typing import Any

from flint import arb, ctx

from . import pool as _pool
from .expr import DomainFailure, constant, evaluate, evaluate2, parse_expr, value
from .network import _ZERO, Net, forms_range
from .numbers import (
    MAX_BISECTIONS,
    MAX_STATES,
    CheckFailure,
    ball,
    exact,
    inverse,
    load_exact,
    mat,
    num,
    psd_pivots,
    quad,
    vec,
)
from .schema import (
    CONSTRAINT_KEYS,
    COUNTEREXAMPLE3_KEYS,
    FORMAT_2,
    FORMAT_3,
    FORMATS,
    NETWORK_KEYS,
    TOP3_OPTIONAL,
    TOP3_REQUIRED,
    TOP_OPTIONAL,
    TOP_REQUIRED,
    keys,
    legacy,
)
from .system import MultiSystem, System, brunovsky, degrees_of, flat_input_names

__all__ = [
    "PREC", "CheckFailure", "Certificate", "DirectCertificate", "MultiCertificate", "LeafRules", "check_certificate", "check_error_bound",
    "load_exact", "parse_expr", "value", "evaluate", "ball", "exact",
]

#: Working precision (bits) of arb inside the kernel; set on entry and restored on exit.
PREC = 64


def _int(x: Any, where: str) -> int:
    if not (isinstance(x, Q) and x.denominator == 1):
        raise CheckFailure("structure", f"{where}: expected an integer")
    return int(x)


def _split_node(node: dict[str, Any], where: str) -> tuple[int, int]:
    """(layer, neuron) of a phase-tree node ``{"split": [layer, neuron]}`` (inclusion and
    second-order epsilon leaves); ranges are the caller's to check."""
    keys(node, where, required={"split"})
    sp = node["split"]
    if not isinstance(sp, list) or len(sp) != 2:
        raise CheckFailure("structure", f"{where}.split: expected [layer, neuron]")
    return _int(sp[0], f"{where}.split[0]"), _int(sp[1], f"{where}.split[1]")


def _flat_index(name: str, n: int) -> int | None:
    if name.startswith("z") and name[1:].isdigit() and not name[1:].startswith("0") and 1 <= int(name[1:]) <= n:
        return int(name[1:]) - 1
    return None


def _dimension(data: dict[str, Any]) -> int:
    """n, the number of rows of ``A``, within the kernel's limit."""
    n = len(data["A"]) if isinstance(data["A"], list) else 0
    if not 1 <= n <= MAX_STATES:
        raise CheckFailure("structure", f"A: expected an n x n matrix, 1 <= n <= {MAX_STATES}")
    return n


def _relabel(exc: CheckFailure, link: str, prefix: str) -> CheckFailure:
    return CheckFailure(link, f"{prefix}{str(exc).split(': ', 1)[1]}")


def _load_net(d: Any, n: int, flat_inputs: list[str], fmt: str) -> Net:
    """The network of ``d``, its inputs distinct names in the order z1..zn, then the flat inputs."""
    net = Net(keys(d, "network", required=NETWORK_KEYS, optional=legacy(fmt, "network")))
    inputs = net.inputs
    tail = flat_inputs[0] if len(flat_inputs) == 1 else f"{flat_inputs[0]}..{flat_inputs[-1]}"
    for name in inputs:
        if name not in flat_inputs and _flat_index(name, n) is None:
            raise CheckFailure("structure", f"network.inputs: '{name}' is not one of z1..z{n}, {tail}")
    canonical = [f"z{i + 1}" for i in range(n)] + flat_inputs
    if len(set(inputs)) != len(inputs) or [c for c in canonical if c in inputs] != inputs:
        raise CheckFailure("structure", f"network.inputs: expected distinct names in the order z1..zn, {tail}")
    return net


# ---------------------------------------------------------------- the error-bound claim ------
class ErrorBound:
    """sup over the workspace of |phi_u/u_scale - N| <= epsilon, with phi_u defined there: the part
    of a certificate (and the whole of an audit's claim) that involves phi_u and the network.

    ``self.flat_n`` is the number of flat coordinates that the network's ``z`` inputs may name."""

    def _load_error_bound(self, d: dict[str, Any], *, n: int, fmt: str) -> None:
        self.net = _load_net(d["network"], n, ["v"], fmt)
        inputs = self.net.inputs
        self._load_numbers(d)
        self.system: System | None = None
        if d["system"] is not None:
            self.system = System(d["system"], n=n, fmt=fmt, inputs=inputs)
            self.phi = self.system.phi_u
            s = self.system
            if s.u_bar != self.u_bar or s.u_scale != self.u_scale:
                raise CheckFailure("system", "system.u_bar / system.u_scale differ from u_bar / u_scale")
            if s.workspace_box() != (self.lo, self.hi):
                raise CheckFailure("system", "system.workspace differs from workspace")

    def _load_numbers(self, d: dict[str, Any]) -> None:
        """``workspace`` (over the network's inputs), ``u_bar``, ``u_scale``, ``epsilon``."""
        inputs = self.net.inputs
        ws = keys(d["workspace"], "workspace", required={"lower", "upper"})
        self.lo = vec(ws["lower"], len(inputs), "workspace.lower")
        self.hi = vec(ws["upper"], len(inputs), "workspace.upper")
        self.u_bar = num(d["u_bar"], "u_bar")
        self.u_scale = num(d["u_scale"], "u_scale")
        self.eps = num(d["epsilon"], "epsilon")
        if self.u_scale <= 0 or self.u_bar <= 0:
            raise CheckFailure("structure", "u_bar and u_scale must be positive")
        if any(l >= h for l, h in zip(self.lo, self.hi)):
            raise CheckFailure("structure", "workspace: every lower bound must be below its upper bound")

    def target(self, box: list[tuple[Q, Q]], grad: bool) -> tuple[arb, tuple[arb, ...]]:
        """Enclosure of phi_u/u_scale over the box (and, if ``grad``, of its gradient), in arb."""
        nd = len(box)
        if not grad:
            us = constant(self.u_scale)
            return value(self.phi, {n: ball(l, h) for n, (l, h) in zip(self.net.inputs, box)}) / us, ()
        env = {}
        for i, (name, (l, h)) in enumerate(zip(self.net.inputs, box)):
            env[name] = (ball(l, h), tuple(arb(int(i == j)) for j in range(nd)))
        v, g = evaluate(self.phi, env, nd)
        us = exact(self.u_scale)
        return v / us, tuple(x / us for x in g)

    def _epsilon_start(self, tree: Any) -> tuple[list[Any], arb]:
        """The epsilon tree (``proof.epsilon_tree`` when ``tree`` is None) and epsilon as a ball,
        once the link can be checked at all."""
        if self.system is None:
            raise CheckFailure("epsilon", "no system definition: epsilon cannot be checked (abstract problem)")
        if tree is None:
            tree = self.d["proof"].get("epsilon_tree")
        if not isinstance(tree, list):
            raise CheckFailure("epsilon", "proof.epsilon_tree: expected a pre-order list")
        if self.eps < 0:
            raise CheckFailure("epsilon", "epsilon must be non-negative")
        return tree, exact(self.eps)

    def check_epsilon(self, tree: Any = None, tick: Callable[[int], None] | None = None) -> int:
        """Link ``epsilon``: the box tree tiles the workspace and every leaf's mean-value enclosure
        of |phi_u/u_scale - N| is <= epsilon. Returns the number of leaves; ``tick(1)`` is called
        after each leaf that holds (progress only)."""
        tree, eps_a = self._epsilon_start(tree)
        leaves = 0
        for pos, lo, hi, t in self._epsilon_walk(tree):
            leaves += 1
            self.epsilon_leaf(pos, lo, hi, t, eps_a)
            if tick is not None:
                tick(1)
        return leaves

    def _epsilon_walk(self, tree: list[Any]) -> Iterator[tuple[int, list[Q], list[Q], Any]]:
        """The leaves ``(position, lower, upper, entry)`` of the box tree in pre-order; raises
        where the tree does not tile the workspace (each failure once the leaves before it hold)."""
        stack = [(list(self.lo), list(self.hi), 0)]
        pos = 0
        while stack:
            if pos >= len(tree):
                raise CheckFailure("epsilon", "proof.epsilon_tree ends before the box is tiled")
            lo, hi, depth = stack.pop()
            t = tree[pos]
            pos += 1
            if isinstance(t, dict) or (isinstance(t, Q) and t == -1):
                yield pos - 1, lo, hi, t
                continue
            if not isinstance(t, Q) or t.denominator != 1 or not 0 <= t < len(lo):
                raise CheckFailure("epsilon", f"proof.epsilon_tree[{pos - 1}]: expected -1 or a split dimension")
            if depth >= MAX_BISECTIONS:
                raise CheckFailure("structure", f"proof.epsilon_tree[{pos - 1}]: deeper than {MAX_BISECTIONS} bisections")
            i = int(t)
            m = (lo[i] + hi[i]) / 2
            lo2, hi2 = lo[:], hi[:]
            lo2[i] = m
            hi2[i] = m
            stack.append((lo2, hi, depth + 1))
            stack.append((lo, hi2, depth + 1))  # left child next (pre-order)
        if pos != len(tree):
            raise CheckFailure("epsilon", "proof.epsilon_tree has entries after the box is tiled")

    def epsilon_leaf(self, pos: int, lo: list[Q], hi: list[Q], t: Any, eps_a: arb) -> None:
        """The leaf at ``proof.epsilon_tree[pos]`` on the box ``[lo, hi]``: a second-order leaf
        (``{"taylor": ...}``) or ``-1``, the first-order rule; raises unless it proves the bound."""
        if isinstance(t, dict):
            self.taylor_leaf(lo, hi, t, eps_a, f"proof.epsilon_tree[{pos}]")
            return
        try:
            mid = [(a + b) / 2 for a, b in zip(lo, hi)]
            vm, _ = self.target([(m, m) for m in mid], False)
            gm = vm - self.net.forward_arb(mid)
            _, gphi = self.target(list(zip(lo, hi)), True)
        except DomainFailure as exc:
            raise _relabel(exc, "epsilon", f"leaf box {_box(lo, hi)}: phi_u may be undefined: ") from None
        gn = self.net.clarke(lo, hi)
        ub = abs(gm)
        for i in range(len(lo)):
            ub += abs(gphi[i] - gn[i]) * exact((hi[i] - lo[i]) / 2)
        if not ub <= eps_a:
            raise CheckFailure("epsilon", f"leaf box {_box(lo, hi)}: error enclosure {ub.upper()} exceeds epsilon")

    def taylor_leaf(self, lo: list[Q], hi: list[Q], node: Any, eps_a: arb | None, where: str) -> list[arb]:
        """A second-order leaf ``{"taylor": [phase tree]}`` of the epsilon tree (rule in the module
        docstring, link ``epsilon`` item 7b); raises :class:`CheckFailure` unless it proves
        ``|phi_u/u_scale - N| <= epsilon`` on the box (``eps_a``; with ``None`` nothing is compared).
        Returns the bounds, one per phase leaf and sign."""
        keys(node, where, required={"taylor"})
        phases = node["taylor"]
        if not isinstance(phases, list):
            raise CheckFailure("structure", f"{where}.taylor: expected a pre-order list")
        d = len(lo)
        midq = [(a + b) / 2 for a, b in zip(lo, hi)]
        mid = [exact(m) for m in midq]
        rad = [exact((b - a) / 2) for a, b in zip(lo, hi)]
        try:
            t0, g0 = self.target([(m, m) for m in midq], True)
            env = {n: ball(a, b) for n, a, b in zip(self.net.inputs, lo, hi)}
            _, _, H = evaluate2(self.phi, env, self.net.inputs)
        except DomainFailure as exc:
            raise _relabel(exc, "epsilon", f"leaf box {_box(lo, hi)}: phi_u may be undefined: ") from None
        us = exact(self.u_scale)
        rho = arb(0)
        for i in range(d):
            for j in range(d):
                rho += abs(H[i][j]) * rad[i] * rad[j]
        rho = rho / (2 * us)
        if not rho.is_finite():
            raise CheckFailure("epsilon", f"leaf box {_box(lo, hi)}: Hessian enclosure not finite")
        net = self.net
        widths = net.hidden
        last = len(widths)
        # a node's state: split rows (coef, rhs) meaning coef . (x - mid) <= rhs, the layer k being
        # fixed, the phases of its split neurons, and its pre-activation forms on the piece
        State = tuple[list[tuple[list[arb], arb]], int, dict[int, bool], Any]

        signs: dict[int, tuple[Any, list[bool | None]]] = {}  # id(F) -> (F, proven sign of each row)
        # signs proven over the whole box by interval propagation hold on every piece
        box_signs = [[True if p >= 0 else False if p <= 0 else None for p in layer] for layer in net.pre_intervals(lo, hi)]

        def proven(F: Any, k: int) -> list[bool | None]:
            """Sign of each neuron of layer k proven over the box: by interval propagation, else
            by the range of its affine form F on the piece."""
            hit = signs.get(id(F))
            if hit is None:
                out: list[bool | None] = []
                for r in range(F.nrows()):
                    sg = box_signs[k][r]
                    if sg is None:
                        low, high = forms_range(F, r, rad)
                        sg = True if low >= 0 else False if high <= 0 else None
                    out.append(sg)
                hit = signs[id(F)] = (F, out)  # F kept alive: its id stays unique
            return hit[1]

        w_out = net.Wa[-1][0]
        bases: dict[int, list[arb]] = {}  # id(F) of the last hidden layer -> the output form of its proven-active rows

        def output_form(F: Any, split: dict[int, bool], pw: str) -> list[arb]:
            """The output's affine form on the piece when F holds the last hidden layer: the
            proven-active rows' part (once per F) plus the active split rows'."""
            sg = proven(F, last - 1)
            base = bases.get(id(F))
            if base is None:  # independent of the piece: F and its proven signs only
                base = [net.ba[-1][0]] + [_ZERO] * d
                for r in range(widths[-1]):
                    if sg[r] is True:
                        base = [v + w_out[r] * F[r, c] for c, v in enumerate(base)]
                bases[id(F)] = base
            for r in range(widths[-1]):
                if r not in split and sg[r] is None:
                    raise CheckFailure("epsilon", f"{pw}: neuron {(last - 1, r)} is neither split nor of a sign proven on the box")
            out = list(base)
            for r, on in split.items():  # the piece's phase of a split neuron, not its proven sign
                if on and sg[r] is not True:
                    out = [v + w_out[r] * F[r, c] for c, v in enumerate(out)]
                elif not on and sg[r] is True:
                    out = [v - w_out[r] * F[r, c] for c, v in enumerate(out)]
            return out

        def complete(state: State, upto: int, pw: str) -> State:
            """Close the layers before ``upto``: each neuron not split must have a sign proven
            over the box by its affine form on the piece."""
            rows, k, split, F = state
            while k < upto:
                if k == last - 1 and upto == last:
                    return rows, last, {}, output_form(F, split, pw)
                mask = F.__class__(F.nrows(), F.nrows())  # diagonal: 1 for an active neuron
                sg = proven(F, k)
                for r in range(widths[k]):
                    on = split.get(r)
                    if on is None:
                        on = sg[r]
                        if on is None:
                            raise CheckFailure("epsilon", f"{pw}: neuron {(k, r)} is neither split nor of a sign proven on the box")
                    if on:
                        mask[r, r] = 1
                post = mask * F
                k += 1
                split = {}
                F = net.pre_forms(k, post, mid)
            return rows, k, split, F

        stack: list[State] = [([], 0, {}, net.pre_forms(0, None, mid))]
        bounds: list[arb] = []
        pos = 0
        while stack:
            state = stack.pop()
            if pos >= len(phases) or not isinstance(phases[pos], dict):
                raise CheckFailure("epsilon", f"{where}.taylor[{pos}]: missing or malformed node")
            pn = phases[pos]
            pw = f"{where}.taylor[{pos}]"
            pos += 1
            if "split" in pn:
                kk, j = _split_node(pn, pw)
                if not (state[1] <= kk < last and 0 <= j < widths[kk]):
                    raise CheckFailure("epsilon", f"{pw}: bad split neuron {(kk, j)} (layers below {state[1]} are closed)")
                rows, k, split, F = complete(state, kk, pw)
                if j in split:
                    raise CheckFailure("epsilon", f"{pw}: neuron {(kk, j)} split twice")
                a = [F[j, c + 1] for c in range(d)]
                stack.append((rows + [([-v for v in a], F[j, 0])], k, {**split, j: True}, F))
                stack.append((rows + [(a, -F[j, 0])], k, {**split, j: False}, F))  # inactive child first
                continue
            rows, k, split, F = complete(state, last, pw)
            keys(pn, pw, required={"y+", "y-"})
            nf = F if isinstance(F, list) else [F[0, c] for c in range(d + 1)]
            # on this piece N(x) = nf[0] + sum_i nf[i+1] (x_i - mid_i)
            for s, key in ((1, "y+"), (-1, "y-")):
                ys = vec(pn[key], len(rows), f"{pw}.{key}")
                if any(v.numerator < 0 for v in ys):
                    raise CheckFailure("epsilon", f"{pw}.{key}: multipliers must be non-negative")
                used = [(exact(v), row) for v, row in zip(ys, rows) if v.numerator]  # y_k = 0 adds nothing
                ub = s * (t0 - nf[0]) + rho
                for y, (_, rhs) in used:
                    ub += y * rhs
                for i in range(d):
                    c = s * (g0[i] - nf[i + 1])
                    for y, (coef, _) in used:
                        c -= y * coef[i]
                    ub += abs(c) * rad[i]
                if eps_a is not None and not ub <= eps_a:
                    raise CheckFailure("epsilon", f"{pw}: leaf box {_box(lo, hi)}: second-order bound (sign {s:+d}) {ub.upper()} exceeds epsilon")
                bounds.append(ub)
        if pos != len(phases):
            raise CheckFailure("epsilon", f"{where}.taylor has entries after every phase is covered")
        return bounds


def _box(lo: list[Q], hi: list[Q]) -> str:
    return str([(float(a), float(b)) for a, b in zip(lo, hi)])


class _ErrorBoundClaim(ErrorBound):
    """A stand-alone error-bound claim (what ``verify audit`` proves about a network). With an
    ``"input": j`` field the claim is about input j of a multi-input system: ``system`` is then a
    format-3 system (:class:`MultiSystem`), the target phi_u_j/u_scale_j, and ``u_bar``,
    ``u_scale``, ``workspace`` and ``network.inputs`` must equal the system's (input j's)."""

    REQUIRED = frozenset({"network", "workspace", "system", "u_bar", "u_scale", "epsilon", "epsilon_tree"})

    def __init__(self, d: Any) -> None:
        keys(d, "", required=self.REQUIRED, optional={"input"})
        if d["system"] is None:
            raise CheckFailure("structure", "system: an error-bound claim needs the system definition")
        self.d = d
        n = len(d["system"].get("flat") or []) if isinstance(d["system"], dict) else 0
        if n < 1:
            raise CheckFailure("structure", "system.flat: expected the flat coordinates")
        if "input" in d:
            self._load_input_bound(d, n=n)
        else:
            self._load_error_bound(d, n=n, fmt=FORMAT_2)

    def _load_input_bound(self, d: dict[str, Any], *, n: int) -> None:
        s = MultiSystem(d["system"], n=n)
        j = _int(d["input"], "input")
        if not 0 <= j < len(s.input_names):
            raise CheckFailure("structure", f"input: expected an input index 0..{len(s.input_names) - 1}")
        self.net = _load_net(d["network"], n, s.flat_inputs, FORMAT_3)
        if self.net.inputs != s.network_inputs:
            raise CheckFailure("system", "system.network_inputs differ from network.inputs")
        self._load_numbers(d)
        if s.u_bars[j] != self.u_bar or s.u_scales[j] != self.u_scale:
            raise CheckFailure("system", f"system.inputs[{j}].u_bar / u_scale differ from u_bar / u_scale")
        if s.workspace_box() != (self.lo, self.hi):
            raise CheckFailure("system", "system.workspace differs from workspace")
        self.system, self.phi = s, s.phis[j]


def check_error_bound(data: Any, progress: Callable[[int, int], None] | None = None) -> int:
    """Check the claim ``sup_{Z_w} |phi_u/u_scale - N| <= epsilon`` (phi_u defined on Z_w) of a
    document ``{"network", "workspace", "system", "u_bar", "u_scale", "epsilon", "epsilon_tree"}``
    (fields as in a certificate, format 2; or, with ``"input": j``, input j of a format-3
    ``system``: phi_u_j/u_scale_j). Returns the number of leaves of the box tree; raises
    :class:`CheckFailure` (link ``structure`` for malformed data, ``epsilon`` if the bound fails).
    ``progress(done, total)`` counts the leaves that hold, as for :func:`check_certificate`."""
    ticker = None if progress is None else _Ticker(progress)

    def run() -> int:
        claim = _ErrorBoundClaim(data)
        tree = data["epsilon_tree"]
        if ticker is not None:
            ticker.expect(_leaf_count("epsilon", tree))
        return claim.check_epsilon(tree, tick=None if ticker is None else ticker.add)

    out = _guarded(run)
    if ticker is not None:  # every link holds (a failure propagates unchanged, without a warning)
        ticker.finish()
        ticker.warn()
    return out


class LeafRules:
    """The kernel's leaf rules on single boxes, for the code that builds box trees: it proposes a
    leaf, the kernel's own rule evaluates it (so the bound published is the one checked).

    ``doc`` is an error-bound claim document as for :func:`check_error_bound` (its ``epsilon`` and
    ``epsilon_tree`` are not used)."""

    def __init__(self, doc: Any) -> None:
        self._claim: _ErrorBoundClaim = _guarded(lambda: _ErrorBoundClaim(doc))

    def taylor_bound(self, lo: list[Q], hi: list[Q], node: Any) -> Q:
        """The exact upper end of the largest second-order bound of the leaf ``node`` (a
        ``{"taylor": [...]}`` object with exact numbers, as :func:`load_exact` reads them) over
        the box ``[lo, hi]``. Raises :class:`CheckFailure` (link ``epsilon``) where the rule cannot
        apply: phi_u may be undefined, a neuron is neither split nor proven, a malformed tree."""

        def run() -> Q:
            bounds = self._claim.taylor_leaf(list(lo), list(hi), node, None, "leaf")
            top = None
            for b in bounds:
                if not b.is_finite():
                    raise CheckFailure("epsilon", "leaf: bound not finite")
                m, e = b.upper().man_exp()
                q = Q(int(m)) * Q(2) ** int(e)
                top = q if top is None or q > top else top
            if top is None:
                raise CheckFailure("epsilon", "leaf: no phase leaf")
            return top

        return _guarded(run)


# ---------------------------------------------------------------- one tightened constraint ---
class Constraint(ErrorBound):
    """One tightened constraint ``|N(Tz)| <= beta`` (beta = u_bar/u_scale - epsilon) and the
    links that involve its network: a format-1/2 certificate is one (:class:`Certificate`), a
    format-3 certificate has one per input (:class:`InputConstraint`).

    Besides :class:`ErrorBound`'s fields it reads ``d`` (its object: ``proof``, ``epsilon_lower``),
    ``n``, ``T`` (network inputs = T z), ``beta``, ``level`` and, once the gain is checked, ``Pinv``."""

    def check_beta(self) -> None:
        """Link ``bound``, this constraint's part: epsilon >= 0 and beta > 0."""
        if self.eps < 0:
            raise CheckFailure("bound", "epsilon must be non-negative")
        if self.beta <= 0:
            raise CheckFailure("bound", "epsilon >= u_bar/u_scale: the tightened set is empty")

    def check_origin(self) -> None:
        """Link ``bound``, at the origin: |N(0)| <= beta (exact)."""
        if abs(self.net.forward([Q(0)] * len(self.lo))) > self.beta:
            raise CheckFailure("bound", "the origin violates the tightened constraint |N(0)| <= u_bar/u_scale - epsilon")

    # -- the leaves of the trees in worker processes (``jobs`` > 1, :mod:`.pool`) --------------
    def tree_work(self, kind: str) -> _pool.Tree:
        """The tree ``kind`` (``"epsilon"``, ``"inclusion"`` or ``"direct"``) walked in pre-order:
        its leaves (the arguments of :meth:`leaf_rule`), their estimated costs, and the failure the
        walk ended with, if any (it is raised once every leaf before it holds)."""
        leaves: list[Any] = []
        error: Exception | None = None
        try:
            if kind == "epsilon":
                tree, _ = self._epsilon_start(None)
                leaves.extend(self._epsilon_walk(tree))
            elif kind == "inclusion":
                tree, _, _ = self._inclusion_start()
                leaves.extend((pos, node, fixed) for pos, node, _, fixed in self._inclusion_walk(tree, None))
            else:
                tree, lo0, hi0 = self._direct_start()  # type: ignore[attr-defined]
                leaves.extend(self._direct_walk(tree, lo0, hi0))  # type: ignore[attr-defined]
        except Exception as exc:  # noqa: BLE001 - raised in pre-order by the pool
            error = exc
        at = 1 if kind == "inclusion" else 3
        costs = [_leaf_cost(kind, leaf[at]) for leaf in leaves]
        slim = object.__new__(type(self))  # what the rule reads, and nothing of the certificate else
        slim.__dict__.update({k: self.__dict__[k] for k in _LEAF_FIELDS[kind] if k in self.__dict__})
        return _pool.Tree(slim, kind, leaves, costs, error)

    def leaf_rule(self, kind: str) -> Callable[[Any], None]:
        """The check of one leaf of the tree ``kind`` (see :meth:`tree_work`), raising as the
        sequential check does at that leaf: :meth:`epsilon_leaf`, :meth:`inclusion_leaf` (its split
        rows rebuilt from its path) or :meth:`direct_leaf`."""
        if kind == "epsilon":
            eps_a = exact(self.eps)
            return lambda leaf: self.epsilon_leaf(*leaf, eps_a)
        if kind == "inclusion":
            box_rows, pre1 = self._inclusion_rows()
            memo: list[Any] = [[], []]

            def rule(leaf: tuple[int, dict[str, Any], dict[tuple[int, int], bool]]) -> None:
                pos, node, fixed = leaf
                self.inclusion_leaf(pos, node, self.path_rows(fixed, pre1, memo) + box_rows, fixed, pre1)

            return rule
        ub = exact(self.u_bar)
        return lambda leaf: self.direct_leaf(*leaf, ub)  # type: ignore[attr-defined]

    def leaf_bound(self, rows: list[tuple[list[Q], Q]], y: Any, where: str) -> Q:
        """Weak-duality lower bound of z'Pz on {z : M z <= m} from multipliers ``y >= 0`` (exact)."""
        ys = vec(y, len(rows), where)
        if any(v < 0 for v in ys):
            raise CheckFailure("inclusion", f"{where}: multipliers must be non-negative")
        n = self.n
        g = [sum((yv * r[0][j] for yv, r in zip(ys, rows) if yv), Q(0)) for j in range(n)]
        return -sum((yv * r[1] for yv, r in zip(ys, rows) if yv), Q(0)) - quad(g, self.Pinv) / 4

    def _inclusion_start(self) -> tuple[list[Any], list[tuple[list[Q], Q]], list[tuple[list[Q], Q]]]:
        """The activation tree, the box rows of every leaf and the layer-1 forms (see
        :meth:`check_inclusion`); resets the cache of layer forms."""
        tree = self.d["proof"].get("inclusion_tree")
        if not isinstance(tree, list):
            raise CheckFailure("inclusion", "proof.inclusion_tree: expected a pre-order list")
        box_rows, pre1 = self._inclusion_rows()
        return tree, box_rows, pre1

    def _inclusion_rows(self) -> tuple[list[tuple[list[Q], Q]], list[tuple[list[Q], Q]]]:
        """The box rows (Tz within the workspace) and the layer-1 forms in z; a fresh form cache."""
        n, net = self.n, self.net
        box_rows = []
        for i in range(len(net.inputs)):
            box_rows.append((self.T[i], self.hi[i]))
            box_rows.append(([-v for v in self.T[i]], -self.lo[i]))
        self._forms_cache: dict[tuple[Any, ...], list[tuple[list[Q], Q]]] = {}
        # layer-1 pre-activations are affine in z: pre_j(z) = (W1_j T) z + b1_j
        pre1 = [([sum((w * self.T[i][c] for i, w in enumerate(row)), Q(0)) for c in range(n)], bj) for row, bj in zip(net.W[0], net.b[0])]
        return box_rows, pre1

    def check_inclusion(self, tick: Callable[[int], None] | None = None) -> int:
        """Link ``inclusion``: the activation tree covers every sign pattern and every leaf's bound
        is >= level. Returns the number of leaves; ``tick(1)`` is called after each leaf that holds
        (progress only)."""
        tree, box_rows, pre1 = self._inclusion_start()
        leaves = 0
        for pos, node, rows, fixed in self._inclusion_walk(tree, pre1):
            leaves += 1
            self.inclusion_leaf(pos, node, rows + box_rows, fixed, pre1)
            if tick is not None:
                tick(1)
        return leaves

    def _inclusion_walk(self, tree: list[Any], pre1: list[tuple[list[Q], Q]] | None
                        ) -> Iterator[tuple[int, dict[str, Any], list[tuple[list[Q], Q]], dict[tuple[int, int], bool]]]:
        """The leaves ``(position, node, split rows, fixed)`` of the activation tree in pre-order
        (``fixed`` maps each neuron split on the path, in path order, to its phase); raises where
        the tree is malformed. With ``pre1`` None the split rows are not built (left empty)."""
        widths = self.net.hidden
        stack: list[tuple[list[tuple[list[Q], Q]], dict[tuple[int, int], bool]]] = [([], {})]
        pos = 0
        while stack:
            rows, fixed = stack.pop()
            if pos >= len(tree) or not isinstance(tree[pos], dict):
                raise CheckFailure("inclusion", f"proof.inclusion_tree[{pos}]: missing or malformed node")
            node = tree[pos]
            pos += 1
            where = f"proof.inclusion_tree[{pos - 1}]"
            if "split" in node:
                k, j = _split_node(node, where)
                if not (0 <= k < len(widths) and 0 <= j < widths[k]) or (k, j) in fixed:
                    raise CheckFailure("inclusion", f"{where}: bad split neuron {(k, j)}")
                if any((kk, jj) not in fixed for kk in range(k) for jj in range(widths[kk])):
                    raise CheckFailure("inclusion", f"{where}: layer {k} split before layers < {k} are fixed")
                act_rows, ina_rows = rows, rows
                if pre1 is not None:
                    a, alpha = self.preact(pre1, fixed, k, j)
                    act_rows, ina_rows = rows + [([-v for v in a], alpha)], rows + [(a, -alpha)]
                stack.append((act_rows, {**fixed, (k, j): True}))
                stack.append((ina_rows, {**fixed, (k, j): False}))  # inactive child first in pre-order
                continue
            yield pos - 1, node, rows, fixed
        if pos != len(tree):
            raise CheckFailure("inclusion", "proof.inclusion_tree has entries after every pattern is covered")

    def path_rows(self, fixed: dict[tuple[int, int], bool], pre1: list[tuple[list[Q], Q]], memo: list[Any]) -> list[tuple[list[Q], Q]]:
        """The split rows of a leaf whose path fixes ``fixed`` (in path order), as
        :meth:`_inclusion_walk` builds them; ``memo`` (``[path, rows]`` of the previous leaf, at
        first ``[[], []]``) lets consecutive leaves share the rows of their common prefix."""
        items = list(fixed.items())
        prev, prev_rows = memo
        c = 0
        while c < len(items) and c < len(prev) and items[c] == prev[c]:
            c += 1
        rows = prev_rows[:c]
        part = dict(items[:c])
        for (k, j), on in items[c:]:
            a, alpha = self.preact(pre1, part, k, j)
            rows.append(([-v for v in a], alpha) if on else (a, -alpha))
            part[(k, j)] = on
        memo[:] = [items, rows]
        return rows

    def inclusion_leaf(self, pos: int, node: dict[str, Any], allrows: list[tuple[list[Q], Q]],
                       fixed: dict[tuple[int, int], bool], pre1: list[tuple[list[Q], Q]]) -> None:
        """The leaf at ``proof.inclusion_tree[pos]`` with its rows (split rows, then box rows):
        raises unless its multipliers bound z'Pz below by the level."""
        where = f"proof.inclusion_tree[{pos}]"
        widths = self.net.hidden
        if "y" in node:
            keys(node, where, required={"y"})
            if self.leaf_bound(allrows, node["y"], f"{where}.y") < self.level:
                raise CheckFailure("inclusion", f"{where}: leaf bound below the level")
            return
        keys(node, where, required={"y+", "y-"})
        if len(fixed) != sum(widths):
            raise CheckFailure("inclusion", f"{where}: a leaf with output rows needs every neuron fixed")
        c, c0 = self.preact(pre1, fixed, len(widths), 0)
        for s, key in ((1, "y+"), (-1, "y-")):
            out = ([-s * v for v in c], s * c0 - self.beta)
            if self.leaf_bound(allrows + [out], node[key], f"{where}.{key}") < self.level:
                raise CheckFailure("inclusion", f"{where}: violation piece (sign {s:+d}) bound below the level")

    def preact(self, pre1: list[tuple[list[Q], Q]], fixed: dict[tuple[int, int], bool], k: int, j: int) -> tuple[list[Q], Q]:
        """Affine form (in z) of the pre-activation of neuron j of layer k (k = number of hidden
        layers: the output), valid where the neurons of layers < k have the signs in ``fixed``.
        The forms of a layer are computed once per sign pattern of the layers below it (the
        leaves of an activation tree share their prefixes), exactly in rationals."""
        return self._layer_forms(pre1, fixed, k)[j]

    def _layer_forms(self, pre1: list[tuple[list[Q], Q]], fixed: dict[tuple[int, int], bool], k: int) -> list[tuple[list[Q], Q]]:
        if k == 0:
            return pre1
        widths = self.net.hidden
        key = (k, tuple(fixed[(layer, i)] for layer in range(k) for i in range(widths[layer])))
        cache = self._forms_cache
        hit = cache.get(key)
        if hit is not None:
            return hit
        cur = self._layer_forms(pre1, fixed, k - 1)
        n = self.n
        post = [(a, b) for i, (a, b) in enumerate(cur) if fixed[(k - 1, i)]]
        active = [i for i in range(len(cur)) if fixed[(k - 1, i)]]
        W, b = self.net.W[k], self.net.b[k]
        out = []
        for r in range(len(W)):
            row = W[r]
            coef = [sum((row[i] * pa[0][c] for i, pa in zip(active, post)), Q(0)) for c in range(n)]
            out.append((coef, b[r] + sum((row[i] * pa[1] for i, pa in zip(active, post)), Q(0))))
        cache[key] = out
        return out

    def error_at(self, point: Any, link: str, where: str, outside: str) -> arb:
        """Enclosure of |phi_u/u_scale - N| at a rational point of the workspace (``outside`` is
        the message when the point lies outside it); failures carry ``link``."""
        x = vec(point, len(self.lo), where)
        if any(not (l <= v <= h) for v, l, h in zip(x, self.lo, self.hi)):
            raise CheckFailure(link, outside)
        try:
            v, _ = self.target([(t, t) for t in x], False)
        except DomainFailure as exc:
            raise _relabel(exc, link, f"{where}: phi_u undefined: ") from None
        return abs(v - exact(self.net.forward(x)))

    def inputs_of(self, z: list[Q]) -> list[Q]:
        """The network inputs T z of a point z (exact)."""
        return [sum((t * v for t, v in zip(row, z)), Q(0)) for row in self.T]

    def check_epsilon_lower(self) -> None:
        """Link ``witnesses``, this constraint's part: ``epsilon_lower`` is attained at its point."""
        el = self.d["epsilon_lower"]
        if el is not None:
            err = self.error_at(el["point"], "witnesses", "epsilon_lower.point", "epsilon_lower.point lies outside the workspace")
            if not err >= exact(num(el["value"], "epsilon_lower.value")):
                raise CheckFailure("witnesses", "epsilon_lower.value is not attained at its point")

    def _epsilon_lower_shape(self) -> None:
        if self.d["epsilon_lower"] is not None:
            keys(self.d["epsilon_lower"], "epsilon_lower", required={"value", "point"})


# ---------------------------------------------------------------- shared by formats 2 and 3 --
def _status_fields(data: dict[str, Any]) -> None:
    """``status``, ``counterexample``, ``reason`` and ``summary`` well-formed (every format)."""
    status = data["status"]
    if status not in ("verified", "refuted", "inconclusive"):
        raise CheckFailure("structure", f"status: expected verified, refuted or inconclusive, found {str(status)[:60]!r}")
    if ("counterexample" in data) != (status == "refuted"):
        raise CheckFailure("structure", "counterexample: present exactly when the status is 'refuted'")
    if "reason" in data and (status == "verified" or not isinstance(data["reason"], str)):
        raise CheckFailure("structure", "reason: a string, only for a status other than 'verified'")
    if "summary" in data and not isinstance(data["summary"], dict):
        raise CheckFailure("structure", "summary: expected a JSON object")


def _model_field(data: dict[str, Any]) -> None:
    model = data["model"]
    if (model is None) != (data["system"] is None) or not (model is None or isinstance(model, str)):
        raise CheckFailure("structure", "model: the system's name, or null exactly when system is null")


class _ClosedLoop:
    """The links on the gain and the ellipsoid, shared by every format: ``gain`` (A n x n, B n x m,
    ``K_rows`` the m rows of K, P, kappa), ``faces`` (``net_inputs``, ``T``, ``lo``, ``hi``,
    ``level``) and the ``level_upper`` witness (``violates``)."""

    n: int
    A: list[list[Q]]
    B: list[list[Q]]
    K_rows: list[list[Q]]
    P: list[list[Q]]
    kappa: Q
    level: Q
    T: list[list[Q]]
    lo: list[Q]
    hi: list[Q]
    d: dict[str, Any]

    #: What a ``level_upper`` point must violate (for the message).
    VIOLATION = "the tightened constraint or leave the workspace"

    def check_gain(self) -> None:
        """Link ``gain``: P symmetric positive definite, kappa > 0, the decay condition (exact)."""
        n, P = self.n, self.P
        if any(P[i][j] != P[j][i] for i in range(n) for j in range(n)):
            raise CheckFailure("gain", "P is not symmetric")
        if not psd_pivots(P)[0]:
            raise CheckFailure("gain", "P is not positive definite")
        if self.kappa <= 0:
            raise CheckFailure("gain", "kappa must be positive")
        K = self.K_rows
        Acl = [[self.A[i][j] + sum((self.B[i][k] * K[k][j] for k in range(len(K))), Q(0)) for j in range(n)] for i in range(n)]
        PA = [[sum((P[i][m] * Acl[m][j] for m in range(n)), Q(0)) for j in range(n)] for i in range(n)]
        S = [[-(PA[j][i] + PA[i][j] + self.kappa * P[i][j]) for j in range(n)] for i in range(n)]
        if not psd_pivots(S)[1]:
            raise CheckFailure("gain", f"decay condition fails: (A+BK)'P + P(A+BK) + {self.kappa} P is not negative semidefinite")
        self.Pinv = inverse(P)

    @property
    def net_inputs(self) -> list[str]:
        """The names of the network inputs (the rows of T)."""
        raise NotImplementedError

    def check_faces(self) -> None:
        """Link ``faces``: E(P, level) inside every workspace face (exact)."""
        for i, name in enumerate(self.net_inputs):
            q = quad(self.T[i], self.Pinv)
            for b, side in ((self.hi[i], "upper"), (self.lo[i], "lower")):
                if q > 0 and self.level * q > b * b:
                    raise CheckFailure("faces", f"E(P, level) leaves the workspace through {name} = {b} ({side})")

    def violates(self, z: list[Q]) -> bool:
        """z in the closure of the complement of the claimed set (see the subclasses)."""
        raise NotImplementedError

    def check_level_upper(self) -> None:
        """Link ``witnesses``: ``level_upper.point`` has z'Pz <= ``level_upper.value`` and violates."""
        lu = self.d["level_upper"]
        if lu is not None:
            z = vec(lu["point"], self.n, "level_upper.point")
            if quad(z, self.P) > num(lu["value"], "level_upper.value"):
                raise CheckFailure("witnesses", "level_upper.point has z'Pz above level_upper.value")
            if not self.violates(z):
                raise CheckFailure("witnesses", f"level_upper.point does not violate {self.VIOLATION}")

    def _outside(self, x: list[Q], strict: bool) -> bool:
        """Network inputs outside the workspace box (``strict``) or on or outside it."""
        if strict:
            return any(v > h or v < l for v, l, h in zip(x, self.lo, self.hi))
        return any(v >= h or v <= l for v, l, h in zip(x, self.lo, self.hi))


# ---------------------------------------------------------------- the certificate ------------
class Certificate(Constraint, _ClosedLoop):
    """A network certificate of format 1 or 2 (one input; the paper's route); see the module
    docstring for its claim."""

    def __init__(self, data: Any) -> None:
        fmt = self._top(data)
        self.d = data
        self.fmt = fmt
        self.n = n = _dimension(data)
        self._load_gain(data, n)
        self._load_error_bound(data, n=n, fmt=fmt)
        self.level = num(data["level"], "level")
        self.T: list[list[Q]] = []
        for name in self.net.inputs:
            i = _flat_index(name, n)
            self.T.append(list(self.K) if i is None else [Q(int(j == i)) for j in range(n)])
        self.beta = self.u_bar / self.u_scale - self.eps
        self._check_common()

    # -- structure ---------------------------------------------------------------------------------
    @staticmethod
    def _top(data: Any) -> str:
        if not isinstance(data, dict):
            raise CheckFailure("structure", "certificate: expected a JSON object")
        fmt = data.get("format")
        if fmt not in FORMATS:
            raise CheckFailure("structure", f"format: expected one of {list(FORMATS)}, found {str(fmt)[:60]!r}")
        keys(data, "", required=TOP_REQUIRED, optional=TOP_OPTIONAL | legacy(fmt, ""))
        _status_fields(data)
        if not isinstance(data["proof"], dict):
            raise CheckFailure("structure", "proof: expected a JSON object")
        _model_field(data)
        return fmt

    def _load_gain(self, data: dict[str, Any], n: int) -> None:
        self.A = mat(data["A"], n, n, "A")
        self.B = mat(data["B"], n, 1, "B")
        self.K = vec(data["K"], n, "K")
        self.K_rows = [self.K]
        self.P = mat(data["P"], n, n, "P")
        self.kappa = num(data["kappa"], "kappa")

    def _check_common(self) -> None:
        """Agreement of the fields written twice, and the Brunovsky form when a system is given."""
        d, n = self.d, self.n
        if self.system is not None:
            if self.system.name != d["model"]:
                raise CheckFailure("system", "system.name differs from model")
            for i in range(n):
                for j in range(n):
                    if self.A[i][j] != (1 if j == i + 1 else 0):
                        raise CheckFailure("system", "A: not the Brunovsky chain of integrators")
                if self.B[i][0] != (1 if i == n - 1 else 0):
                    raise CheckFailure("system", "B: not the Brunovsky input column")
        self._witness_shapes()

    def _witness_shapes(self) -> None:
        for key in ("epsilon_lower", "level_upper"):
            w = self.d[key]
            if w is not None:
                keys(w, key, required={"value", "point"})
        if self.d["epsilon_lower"] is not None and self.system is None:
            raise CheckFailure("structure", "epsilon_lower: needs the system definition (null for an abstract problem)")

    def proof_keys(self, required: set[str]) -> dict[str, Any]:
        """``proof`` with exactly the ``required`` keys (a ``structure`` failure otherwise)."""
        return keys(self.d["proof"], "proof", required=required)

    # -- links -----------------------------------------------------------------------------------
    @property
    def net_inputs(self) -> list[str]:
        """The names of the network inputs."""
        return self.net.inputs

    def check_bound(self) -> None:
        """Link ``bound``: the claim is not empty (beta > 0, level > 0) and holds at the origin."""
        self.check_beta()
        if self.level <= 0:
            raise CheckFailure("bound", "level must be positive (E(P, 0) = {0} has no interior; see the claim)")
        if any(l > 0 or h < 0 for l, h in zip(self.lo, self.hi)):
            raise CheckFailure("bound", "the workspace does not contain the origin")
        self.check_origin()

    def check_system(self) -> int:
        """Link ``system``: the linearisation test (:mod:`.system`); returns the points tested."""
        if self.system is None:
            return 0
        v_range = None
        if "v" in self.net.inputs:
            i = self.net.inputs.index("v")
            v_range = (self.lo[i], self.hi[i])
        return self.system.test_linearisation(P=self.P, K=self.K, level=self.level, v_range=v_range)

    def check_witnesses(self) -> None:
        """Link ``witnesses``: ``epsilon_lower`` / ``level_upper`` re-evaluate as claimed."""
        self.check_epsilon_lower()
        self.check_level_upper()

    def violates(self, z: list[Q]) -> bool:
        """z in the closure of the complement: Tz on or outside the box, or |N(Tz)| >= beta."""
        x = self.inputs_of(z)
        if self._outside(x, strict=False):
            return True
        return abs(self.net.forward(x)) >= self.beta

    def check_refutation(self) -> dict[str, Any]:
        """A ``refuted`` certificate: its counterexample re-evaluates as one (exactly / in arb)."""
        cx = keys(self.d["counterexample"], "counterexample", required={"kind", "point"},
                  optional=legacy(self.fmt, "counterexample"))
        if cx["kind"] not in ("epsilon", "inclusion"):
            raise CheckFailure("structure", "counterexample.kind: expected 'epsilon' or 'inclusion'")
        if cx["kind"] == "epsilon":
            if self.system is None:
                raise CheckFailure("counterexample", "an epsilon counterexample needs the system definition")
            if not self.error_at(cx["point"], "counterexample", "counterexample.point", "point outside the workspace") > exact(self.eps):
                raise CheckFailure("counterexample", "the error at the point does not exceed epsilon")
        else:
            self.check_gain()
            z = vec(cx["point"], self.n, "counterexample.point")
            x = self.inputs_of(z)
            outside = self._outside(x, strict=True)
            if quad(z, self.P) > self.level or not (outside or abs(self.net.forward(x)) > self.beta):
                raise CheckFailure("counterexample", "the point is not in E(P, level) or satisfies the constraint")
        return {"status": "refuted", "checked": True}

    def check(self, jobs: int = 1, ticker: _Ticker | None = None) -> dict[str, Any]:
        """Every link in order; returns the kernel's summary (raises :class:`CheckFailure`). With
        ``jobs`` > 1 worker processes check the leaves of large trees (same verdict); ``ticker``
        counts the leaves checked (progress only)."""
        status = self.d["status"]
        if status == "inconclusive":
            return {"status": "inconclusive", "checked": False, "format": self.fmt}
        if status == "refuted":
            out = self.check_refutation()
            out["format"] = self.fmt
            return out
        self.proof_keys({"epsilon_tree", "inclusion_tree"})
        tick = _expect(ticker, [(self, "epsilon"), (self, "inclusion")])
        self.check_gain()
        self.check_bound()
        self.check_faces()
        points = self.check_system()
        counts = _check_trees([(self, "epsilon", None), (self, "inclusion", None)], jobs, tick)
        if counts is None:
            box_leaves = self.check_epsilon(tick=tick)
            tree_leaves = self.check_inclusion(tick=tick)
        else:
            box_leaves, tree_leaves = counts
        self.check_witnesses()
        return {"status": "verified", "checked": True, "format": self.fmt, "epsilon_leaves": box_leaves,
                "inclusion_leaves": tree_leaves, "system_test_points": points}


# ---------------------------------------------------------------- the direct method ----------
class DirectCertificate(Certificate):
    """``"method": "direct"``: E(P, level) ⊆ {z : |phi_u(z, Kz)| <= u_bar}, phi_u defined on it, on
    phi_u alone. Link ``direct``: ``proof.direct_root`` contains E(P, level) (``lower_i <= 0 <= upper_i``,
    both squared ``>= level (P^-1)_ii``); ``proof.direct_tree`` tiles it (pre-order bisection as in
    ``epsilon_tree``, leaves are objects); an ``outside`` leaf's ``z0`` gives the tangent bound
    ``z'Pz >= 2 z0'Pz - z0'Pz0``, whose exact minimum over the box exceeds the level; on an ``inside``
    leaf the natural extension of phi_u(z, Kz) intersected with its mean-value form (forward-mode
    gradient in z, domains checked) lies in [-u_bar, u_bar]. ``network``, ``workspace`` and
    ``epsilon_lower`` are null and ``epsilon`` is 0; ``system.workspace`` and
    ``system.network_inputs`` belong to the model definition and take no part in the claim."""

    def __init__(self, data: Any) -> None:
        fmt = self._top(data)
        self.d, self.fmt = data, fmt
        self.n = n = _dimension(data)
        if data["network"] is not None or data["workspace"] is not None or data["epsilon_lower"] is not None:
            raise CheckFailure("structure", "a direct certificate has null network, workspace and epsilon_lower")
        self._load_gain(data, n)
        self.u_bar, self.u_scale = num(data["u_bar"], "u_bar"), num(data["u_scale"], "u_scale")
        self.eps, self.level = num(data["epsilon"], "epsilon"), num(data["level"], "level")
        if self.eps != 0 or self.u_scale <= 0 or self.u_bar <= 0:
            raise CheckFailure("structure", "a direct certificate has epsilon 0, u_bar and u_scale > 0")
        if data["system"] is None:
            raise CheckFailure("structure", "a direct certificate needs the system definition")
        self.system = System(data["system"], n=n, fmt=fmt, inputs=None)
        self.system.workspace_box()  # well-formed (not part of the claim)
        if self.system.u_bar != self.u_bar or self.system.u_scale != self.u_scale:
            raise CheckFailure("system", "system.u_bar / system.u_scale differ from u_bar / u_scale")
        self.phi = self.system.phi_u
        self.lo, self.hi = [], []
        self.beta = self.u_bar / self.u_scale
        self._check_common()

    def enclose(self, box: list[tuple[Q, Q]], grad: bool, where: str) -> tuple[arb, tuple[arb, ...]]:
        """phi_u(z, Kz) over the box (v = Kz: exact range, gradient K) and, if ``grad``, its
        z-gradient; a possible domain violation fails the ``direct`` link."""
        n, zero = self.n, (arb(0),) * self.n
        env = {f"z{i + 1}": (ball(l, h), tuple(arb(int(i == j)) for j in range(n)) if grad else zero)
               for i, (l, h) in enumerate(box)}
        v = [sorted((k * l, k * h)) for k, (l, h) in zip(self.K, box)]
        env["v"] = (ball(sum((a for a, _ in v), Q(0)), sum((b for _, b in v), Q(0))), tuple(map(exact, self.K)) if grad else zero)
        try:
            return evaluate(self.phi, env, n)
        except DomainFailure as exc:
            raise _relabel(exc, "direct", f"{where}: phi_u may be undefined: ") from None

    def check_bound(self) -> None:
        """Link ``bound``: the claim is not empty (beta > 0, level > 0) and holds at the origin."""
        if self.level <= 0:
            raise CheckFailure("bound", "level must be positive (E(P, 0) = {0} has no interior)")

    def _direct_start(self) -> tuple[list[Any], list[Q], list[Q]]:
        """The direct tree and its root box, once the root is shown to contain E(P, level)."""
        proof = self.proof_keys({"direct_root", "direct_tree"})
        root = keys(proof["direct_root"], "proof.direct_root", required={"lower", "upper"})
        tree, n = proof["direct_tree"], self.n
        lo0, hi0 = vec(root["lower"], n, "proof.direct_root.lower"), vec(root["upper"], n, "proof.direct_root.upper")
        for i in range(n):
            if not (lo0[i] <= 0 <= hi0[i] and min(lo0[i] ** 2, hi0[i] ** 2) >= self.level * self.Pinv[i][i]):
                raise CheckFailure("direct", f"proof.direct_root does not contain E(P, level) along z{i + 1}")
        if not isinstance(tree, list):
            raise CheckFailure("direct", "proof.direct_tree: expected a pre-order list")
        return tree, lo0, hi0

    def check_direct(self, tick: Callable[[int], None] | None = None) -> int:
        """Link ``direct``: the box tree on phi_u covers E(P, level) with inside/outside leaves;
        ``tick(1)`` is called after each leaf that holds (progress only)."""
        tree, lo0, hi0 = self._direct_start()
        ub = exact(self.u_bar)
        for pos, lo, hi, t in self._direct_walk(tree, lo0, hi0):
            self.direct_leaf(pos, lo, hi, t, ub)
            if tick is not None:
                tick(1)
        return sum(1 for t in tree if isinstance(t, dict))

    def _direct_walk(self, tree: list[Any], lo0: list[Q], hi0: list[Q]) -> Iterator[tuple[int, list[Q], list[Q], dict[str, Any]]]:
        """The leaves ``(position, lower, upper, node)`` of the direct tree in pre-order (inside
        and outside leaves); raises where the tree does not tile the root box."""
        n = self.n
        stack, pos = [(lo0, hi0, 0)], 0
        while stack:
            if pos >= len(tree):
                raise CheckFailure("direct", "proof.direct_tree ends before the root box is tiled")
            (lo, hi, depth), t, where = stack.pop(), tree[pos], f"proof.direct_tree[{pos}]"
            pos += 1
            if isinstance(t, Q) and t.denominator == 1 and 0 <= t < n:
                if depth >= MAX_BISECTIONS:
                    raise CheckFailure("structure", f"{where}: deeper than {MAX_BISECTIONS} bisections")
                i = int(t)
                left, right = hi[:], lo[:]
                left[i] = right[i] = (lo[i] + hi[i]) / 2
                stack += [(right, hi, depth + 1), (lo, left, depth + 1)]  # left child next (pre-order)
            elif isinstance(t, dict) and t.get("kind") in ("outside", "inside"):
                yield pos - 1, lo, hi, t
            else:
                raise CheckFailure("direct", f"{where}: expected a split dimension or an inside/outside leaf")
        if pos != len(tree):
            raise CheckFailure("direct", "proof.direct_tree has entries after the root box is tiled")

    def direct_leaf(self, pos: int, lo: list[Q], hi: list[Q], t: dict[str, Any], ub: arb) -> None:
        """The leaf at ``proof.direct_tree[pos]`` on the box ``[lo, hi]`` (``ub`` the ball of
        u_bar): an outside leaf's tangent bound exceeds the level, an inside leaf keeps
        |phi_u| <= u_bar; raises otherwise."""
        n, where, box = self.n, f"proof.direct_tree[{pos}]", list(zip(lo, hi))
        if t.get("kind") == "outside":
            keys(t, where, required={"kind", "z0"})
            z0 = vec(t["z0"], n, f"{where}.z0")
            g = [2 * sum((self.P[i][j] * z0[j] for j in range(n)), Q(0)) for i in range(n)]
            low = sum((min(gi * l, gi * h) for gi, (l, h) in zip(g, box)), Q(0)) - quad(z0, self.P)
            if not low > self.level:
                raise CheckFailure("direct", f"{where}: outside leaf: the tangent bound does not exceed the level")
            return
        keys(t, where, required={"kind"})
        nat, d = self.enclose(box, True, where)
        if not (nat >= -ub and nat <= ub):  # natural extension too wide: the mean-value form
            mv, _ = self.enclose([((l + h) / 2,) * 2 for l, h in box], False, where)
            for di, (l, h) in zip(d, box):
                mv += di * ball((l - h) / 2, (h - l) / 2)
            if not ((nat >= -ub or mv >= -ub) and (nat <= ub or mv <= ub)):
                raise CheckFailure("direct", f"{where} (box {_box(lo, hi)}): inside leaf: |phi_u| may exceed u_bar")

    def check_system(self) -> int:
        """Link ``system``: the linearisation test (:mod:`.system`); returns the points tested."""
        assert self.system is not None
        return self.system.test_linearisation(P=self.P, K=self.K, level=self.level, v_range=None)

    VIOLATION = "|phi_u| <= u_bar"

    def violates(self, z: list[Q]) -> bool:
        """|phi_u(z, Kz)| >= u_bar certainly (a point where phi_u may be undefined does not count)."""
        try:
            u, _ = self.enclose([(v, v) for v in z], False, "level_upper.point")
        except CheckFailure:
            return False
        return bool(u >= exact(self.u_bar) or u <= -exact(self.u_bar))

    def check(self, jobs: int = 1, ticker: _Ticker | None = None) -> dict[str, Any]:
        """Every link in order; returns the kernel's summary (raises :class:`CheckFailure`). With
        ``jobs`` > 1 worker processes check the leaves of a large direct tree (same verdict);
        ``ticker`` counts the leaves checked (progress only)."""
        status = self.d["status"]
        if status == "inconclusive":
            return {"status": "inconclusive", "checked": False, "format": self.fmt}
        if status != "verified":
            raise CheckFailure("structure", f"status: a direct certificate is verified or inconclusive, found {status!r}")
        self.check_gain()
        self.check_bound()
        tick = _expect(ticker, [(self, "direct")])
        counts = _check_trees([(self, "direct", None)], jobs, tick)
        leaves = self.check_direct(tick=tick) if counts is None else counts[0]
        points = self.check_system()
        self.check_witnesses()
        return {"status": "verified", "checked": True, "format": self.fmt, "method": "direct",
                "direct_leaves": leaves, "system_test_points": points}


# ---------------------------------------------------------------- format 3: m inputs --------
@contextmanager
def _scope(j: int) -> Iterator[None]:
    """Failures inside constraint j name it: ``constraints[j].proof.epsilon_tree[17]: ...`` for a
    message about one of its fields, ``constraints[j]: ...`` otherwise (the link is kept)."""
    try:
        yield
    except CheckFailure as exc:
        msg = str(exc).split(": ", 1)[1]
        head = msg.split(" ", 1)[0]
        field = head.rstrip(":").split(".", 1)[0].split("[", 1)[0]
        sep = "." if head.endswith(":") or field in CONSTRAINT_KEYS else ": "
        raise CheckFailure(exc.link, f"constraints[{j}]{sep}{msg}") from None


class InputConstraint(Constraint):
    """``constraints[j]`` of a format-3 certificate: input j's network N_j, u_bar_j, u_scale_j,
    epsilon_j (beta_j = u_bar_j/u_scale_j - epsilon_j), ``epsilon_lower`` and ``proof``; the target
    is ``system.inputs[j].phi_u / u_scale_j``. The workspace, T and the level are the certificate's
    (:class:`MultiCertificate` sets them). Raise inside :func:`_scope` so failures name it."""

    def __init__(self, d: Any, j: int, owner: MultiCertificate) -> None:
        if not isinstance(d, dict):
            raise CheckFailure("structure", "expected a JSON object, one per input")
        self.d = keys(d, "", required=CONSTRAINT_KEYS)
        self.j, self.n = j, owner.n
        if not (isinstance(d["input"], str) and d["input"].isidentifier() and d["input"].isascii()):
            raise CheckFailure("structure", "input: expected the input's name")
        self.name: str = d["input"]
        self.net = _load_net(d["network"], owner.n, owner.flat_inputs, FORMAT_3)
        self.u_bar = num(d["u_bar"], "u_bar")
        self.u_scale = num(d["u_scale"], "u_scale")
        self.eps = num(d["epsilon"], "epsilon")
        if self.u_scale <= 0 or self.u_bar <= 0:
            raise CheckFailure("structure", "u_bar and u_scale must be positive")
        if not isinstance(d["proof"], dict):
            raise CheckFailure("structure", "proof: expected a JSON object")
        self._epsilon_lower_shape()
        if d["epsilon_lower"] is not None and owner.system is None:
            raise CheckFailure("structure", "epsilon_lower: needs the system definition (null for an abstract problem)")
        self.system = owner.system
        if owner.system is not None:
            self.phi = owner.system.phis[j]
        self.beta = self.u_bar / self.u_scale - self.eps


class MultiCertificate(_ClosedLoop):
    """A ``flatcert-certificate/3`` certificate: m >= 1 inputs, one network per input
    (docs/multi_input.md; the claim and links are in the module docstring). With ``system`` null
    (an abstract problem: nothing but a refutation or "inconclusive" can be checked, as in format
    2) m is the number of constraints and the block structure is read from B's columns."""

    VIOLATION = "any tightened constraint or leave the workspace"

    def __init__(self, data: Any) -> None:
        self._top(data)
        self.d, self.fmt = data, FORMAT_3
        self.n = n = _dimension(data)
        self.system: MultiSystem | None = None
        cons = data["constraints"]
        if data["system"] is not None:
            self.system = MultiSystem(data["system"], n=n)
            m = len(self.system.input_names)
            if len(cons) != m:
                raise CheckFailure("structure", f"constraints: expected {m} objects, one per system.inputs entry, found {len(cons)}")
        else:
            m = len(cons)
            if not 1 <= m <= n:
                raise CheckFailure("structure", f"constraints: expected 1 to n = {n} objects, one per input")
        self.m, self.flat_inputs = m, flat_input_names(m)
        self.A = mat(data["A"], n, n, "A")
        self.B = mat(data["B"], n, m, "B")
        self.K_rows = mat(data["K"], m, n, "K")
        self.P = mat(data["P"], n, n, "P")
        self.kappa = num(data["kappa"], "kappa")
        self.cons: list[InputConstraint] = []
        for j, d in enumerate(cons):
            with _scope(j):
                self.cons.append(InputConstraint(d, j, self))
        self._load_shared()
        self.level = num(data["level"], "level")
        if data["level_upper"] is not None:
            keys(data["level_upper"], "level_upper", required={"value", "point"})
        self.T: list[list[Q]] = []
        for name in self._names:
            i = _flat_index(name, n)
            self.T.append(self.K_rows[self.flat_inputs.index(name)] if i is None else [Q(int(k == i)) for k in range(n)])
        for c in self.cons:
            c.lo, c.hi, c.T, c.level = self.lo, self.hi, self.T, self.level

    @staticmethod
    def _top(data: dict[str, Any]) -> None:
        if "method" in data:
            raise CheckFailure("structure", "method: not available in format 3")
        keys(data, "", required=TOP3_REQUIRED, optional=TOP3_OPTIONAL)
        _status_fields(data)
        _model_field(data)
        if not isinstance(data["constraints"], list) or not data["constraints"]:
            raise CheckFailure("structure", "constraints: expected a list of objects, one per input")

    def _load_shared(self) -> None:
        """The network inputs (the same for every network), the workspace, and the agreement of
        every value written twice: names, u_bar, u_scale, workspace, model; A, B block Brunovsky."""
        s, first = self.system, self.cons[0].net.inputs
        self._names = s.network_inputs if s is not None else first
        for j, c in enumerate(self.cons):
            if c.net.inputs != self._names:
                if s is not None:
                    raise CheckFailure("system", f"constraints[{j}].network.inputs differ from system.network_inputs")
                raise CheckFailure("structure", f"constraints[{j}].network.inputs differ from constraints[0].network.inputs")
        ws = keys(self.d["workspace"], "workspace", required={"lower", "upper"})
        self.lo = vec(ws["lower"], len(self._names), "workspace.lower")
        self.hi = vec(ws["upper"], len(self._names), "workspace.upper")
        if any(l >= h for l, h in zip(self.lo, self.hi)):
            raise CheckFailure("structure", "workspace: every lower bound must be below its upper bound")
        if s is None:
            names = [c.name for c in self.cons]
            if len(set(names)) != len(names):
                raise CheckFailure("structure", "constraints: the inputs' names must be distinct")
            degrees = degrees_of(self.B)
            if degrees is None:
                raise CheckFailure("system", "B: not a block Brunovsky input matrix (one 1 per column, on the last rows of consecutive blocks)")
            what = f"the blocks {degrees} of B"
        else:
            for j, c in enumerate(self.cons):
                if c.name != s.input_names[j]:
                    raise CheckFailure("system", f"constraints[{j}].input is {c.name!r}, system.inputs[{j}].name is {s.input_names[j]!r}")
                if c.u_bar != s.u_bars[j] or c.u_scale != s.u_scales[j]:
                    raise CheckFailure("system", f"constraints[{j}].u_bar / u_scale differ from system.inputs[{j}]")
            if s.workspace_box() != (self.lo, self.hi):
                raise CheckFailure("system", "system.workspace differs from workspace")
            if s.name != self.d["model"]:
                raise CheckFailure("system", "system.name differs from model")
            degrees, what = s.relative_degrees, f"system.relative_degrees {s.relative_degrees}"
        A, B = brunovsky(degrees)
        if self.A != A:
            raise CheckFailure("system", f"A: not the block Brunovsky form of {what}")
        if self.B != B:
            raise CheckFailure("system", f"B: not the block Brunovsky input matrix of {what}")

    @property
    def net_inputs(self) -> list[str]:
        """The names of the network inputs (every network's)."""
        return self._names

    # -- links -----------------------------------------------------------------------------------
    def check_gain(self) -> None:
        """Link ``gain`` (B n x m, K m x n); every constraint gets P^-1."""
        super().check_gain()
        for c in self.cons:
            c.Pinv = self.Pinv

    def check_bound(self) -> None:
        """Link ``bound``: every beta_j > 0, level > 0, the origin in Z_w and |N_j(0)| <= beta_j."""
        for c in self.cons:
            with _scope(c.j):
                c.check_beta()
        if self.level <= 0:
            raise CheckFailure("bound", "level must be positive (E(P, 0) = {0} has no interior; see the claim)")
        if any(l > 0 or h < 0 for l, h in zip(self.lo, self.hi)):
            raise CheckFailure("bound", "the workspace does not contain the origin")
        for c in self.cons:
            with _scope(c.j):
                c.check_origin()

    def check_system(self) -> int:
        """Link ``system``: the linearisation test with m inputs; returns the points tested."""
        if self.system is None:
            return 0
        ranges = [(self.lo[self._names.index(v)], self.hi[self._names.index(v)]) if v in self._names else None
                  for v in self.flat_inputs]
        return self.system.linearisation_test(P=self.P, K_rows=self.K_rows, level=self.level, v_ranges=ranges)

    def inputs_of(self, z: list[Q]) -> list[Q]:
        """The network inputs T z of a point z (exact)."""
        return self.cons[0].inputs_of(z)

    def violates(self, z: list[Q]) -> bool:
        """Tz on or outside the box, or |N_j(Tz)| >= beta_j for some j."""
        x = self.inputs_of(z)
        return self._outside(x, strict=False) or any(abs(c.net.forward(x)) >= c.beta for c in self.cons)

    def check_witnesses(self) -> None:
        """Link ``witnesses``: each ``constraints[j].epsilon_lower`` and ``level_upper``."""
        for c in self.cons:
            with _scope(c.j):
                c.check_epsilon_lower()
        self.check_level_upper()

    def check_refutation(self) -> dict[str, Any]:
        """A ``refuted`` certificate: the counterexample refutes constraint ``input``."""
        cx = keys(self.d["counterexample"], "counterexample", required=COUNTEREXAMPLE3_KEYS)
        if cx["kind"] not in ("epsilon", "inclusion"):
            raise CheckFailure("structure", "counterexample.kind: expected 'epsilon' or 'inclusion'")
        j = _int(cx["input"], "counterexample.input")
        if not 0 <= j < self.m:
            raise CheckFailure("structure", f"counterexample.input: expected a constraint index 0..{self.m - 1}")
        c = self.cons[j]
        if cx["kind"] == "epsilon":
            if self.system is None:
                raise CheckFailure("counterexample", "an epsilon counterexample needs the system definition")
            if not c.error_at(cx["point"], "counterexample", "counterexample.point", "point outside the workspace") > exact(c.eps):
                raise CheckFailure("counterexample", f"the error of constraints[{j}] at the point does not exceed its epsilon")
        else:
            self.check_gain()
            z = vec(cx["point"], self.n, "counterexample.point")
            x = self.inputs_of(z)
            if quad(z, self.P) > self.level or not (self._outside(x, strict=True) or abs(c.net.forward(x)) > c.beta):
                raise CheckFailure("counterexample", f"the point is not in E(P, level) or satisfies constraints[{j}]")
        return {"status": "refuted", "checked": True, "format": self.fmt, "input": j}

    def check(self, jobs: int = 1, ticker: _Ticker | None = None) -> dict[str, Any]:
        """Every link in order; returns the kernel's summary (raises :class:`CheckFailure`). With
        ``jobs`` > 1 worker processes check the leaves of large trees (same verdict); ``ticker``
        counts the leaves checked (progress only)."""
        status = self.d["status"]
        if status == "inconclusive":
            return {"status": "inconclusive", "checked": False, "format": self.fmt}
        if status == "refuted":
            return self.check_refutation()
        for c in self.cons:
            with _scope(c.j):
                keys(c.d["proof"], "proof", required={"epsilon_tree", "inclusion_tree"})
        tick = _expect(ticker, [(c, "epsilon") for c in self.cons] + [(c, "inclusion") for c in self.cons])
        self.check_gain()
        self.check_bound()
        self.check_faces()
        points = self.check_system()
        box_leaves, tree_leaves = [], []
        counts = _check_trees([(c, "epsilon", c.j) for c in self.cons] + [(c, "inclusion", c.j) for c in self.cons], jobs, tick)
        if counts is not None:
            box_leaves, tree_leaves = counts[:self.m], counts[self.m:]
        else:
            for c in self.cons:
                with _scope(c.j):
                    box_leaves.append(c.check_epsilon(tick=tick))
            for c in self.cons:
                with _scope(c.j):
                    tree_leaves.append(c.check_inclusion(tick=tick))
        self.check_witnesses()
        return {"status": "verified", "checked": True, "format": self.fmt, "inputs": [c.name for c in self.cons],
                "epsilon_leaves": box_leaves, "inclusion_leaves": tree_leaves,
                "epsilon_leaves_total": sum(box_leaves), "inclusion_leaves_total": sum(tree_leaves),
                "system_test_points": points}


# ---------------------------------------------------------------- progress -------------------
#: About how many times a progress callback is called during one check (plus the last call).
TICKS = 1000


class _Ticker:
    """Counts the leaves found to hold and reports them to a caller's ``progress(done, total)``.

    A side channel of the check: it is told about leaves only after they hold, never reads the
    certificate, and an exception from the callback is kept (and warned about by :meth:`warn`)
    instead of reaching the check, so the verdict cannot depend on it."""

    def __init__(self, progress: Callable[[int, int], None]) -> None:
        self.progress = progress
        self.total = self.done = 0
        self.step = self.next = 1
        self.expected = False
        self.last = -1
        self.error: Exception | None = None

    def expect(self, total: int) -> None:
        """The number of leaves the check will visit (counted from the trees' entries)."""
        self.expected = True
        self.total = max(0, total)
        self.step = self.next = max(1, self.total // TICKS)

    def add(self, k: int) -> None:
        """``k`` more leaves hold."""
        self.done += k
        if self.done >= self.next:
            self.next = self.done + self.step
            self._emit(min(self.done, self.total))

    def finish(self) -> None:
        """Every link holds: the last call, ``progress(total, total)`` (none without trees)."""
        if self.expected:
            self.done = self.total
            self._emit(self.total)

    def _emit(self, done: int) -> None:
        if self.error is None and done != self.last:
            self.last = done
            saved = ctx.prec  # flint's precision is global: a callback that sets it must not reach the leaves
            try:
                self.progress(done, self.total)
            except Exception as exc:  # noqa: BLE001 - the caller's callback must not decide a verdict
                self.error = exc
            finally:
                ctx.prec = saved

    def warn(self) -> None:
        """Warn (:class:`RuntimeWarning`) if the callback raised."""
        if self.error is not None:
            exc, self.error = self.error, None
            warnings.warn(f"check_certificate: the progress callback raised {type(exc).__name__}: {exc}; "
                          f"progress was no longer reported (the check itself ran to its end)", RuntimeWarning, stacklevel=3)


def _leaf_count(kind: str, tree: Any) -> int:
    """The leaves of a tree ``kind`` counted from its entries (exact for a well-formed tree)."""
    if not isinstance(tree, list):
        return 0
    return sum(1 for t in tree if _leaf_cost(kind, t) > 0)


def _expect(ticker: _Ticker | None, parts: list[tuple[Any, str]]) -> Callable[[int], None] | None:
    """Tell ``ticker`` the leaves of the trees ``parts`` (owner, kind) and return its ``add``."""
    if ticker is None:
        return None
    total = 0
    for owner, kind in parts:
        proof = owner.d.get("proof")
        key = f"{kind}_tree"
        total += _leaf_count(kind, proof.get(key) if isinstance(proof, dict) else None)
    ticker.expect(total)
    return ticker.add


# ---------------------------------------------------------------- worker processes -----------
#: The fields of its owner that the leaf rule of each tree reads (the copy shipped to workers).
_LEAF_FIELDS = {
    "epsilon": ("net", "phi", "u_scale", "eps"),
    "inclusion": ("n", "net", "T", "lo", "hi", "Pinv", "level", "beta"),
    "direct": ("n", "P", "level", "K", "phi", "u_bar"),
}


def _leaf_cost(kind: str, node: Any) -> float:
    """Estimated seconds to check the leaf ``node`` of a tree ``kind`` (0 for an inner node)."""
    if kind == "epsilon":
        if isinstance(node, dict):
            phases = node.get("taylor")
            return 2e-4 + 2e-5 * (len(phases) if isinstance(phases, list) else 0)
        return 2.5e-4 if isinstance(node, Q) and node == -1 else 0.0
    if kind == "inclusion":
        return 2e-4 if isinstance(node, dict) and "split" not in node else 0.0
    return 1e-4 if isinstance(node, dict) else 0.0


def _check_trees(parts: list[tuple[Constraint, str, int | None]], jobs: int,
                 tick: Callable[[int], None] | None = None) -> list[int] | None:
    """The trees ``parts`` (owner, kind, the constraint whose :func:`_scope` names failures)
    checked in order by ``jobs`` worker processes; returns their numbers of leaves, or None (having
    checked nothing) for ``jobs`` = 1 or trees too small to be worth a pool: the caller then runs
    the sequential checks. Raises the failure the sequential checks would raise first. ``tick(k)``
    is called as each slice of ``k`` leaves is found to hold, in pre-order (progress only)."""
    if jobs <= 1:
        return None
    raw: list[float] = []  # an estimate from the entries of the trees, before walking them
    for owner, kind, _ in parts:
        proof = owner.d.get("proof")
        tree = proof.get(f"{kind}_tree") if isinstance(proof, dict) else None
        if isinstance(tree, list):
            raw.extend(_leaf_cost(kind, t) for t in tree)
    if not _pool.worth_a_pool(sum(raw), sum(1 for c in raw if c)):
        return None
    trees: list[_pool.Tree] = []
    with _pool.collector_paused():  # the walks keep many new objects, no cycles: a third faster
        for owner, kind, _ in parts:
            trees.append(owner.tree_work(kind))
            if trees[-1].error is not None:
                break  # the later trees are not reached
    if not _pool.worth_a_pool(sum(sum(t.costs) for t in trees), sum(len(t.leaves) for t in trees)):
        return None
    try:
        with _pool.Pool(trees, jobs) as workers:
            for i, (_, _, j) in enumerate(parts[:len(trees)]):
                with _scope(j) if j is not None else nullcontext():
                    workers.result(i, tick)
    except _pool.Unavailable as exc:  # the same verdict, in process
        warnings.warn(f"verify check: no worker processes ({exc}); checking in process", RuntimeWarning, stacklevel=2)
        return None
    return [len(t.leaves) for t in trees]


# ---------------------------------------------------------------- entry point ----------------
def _guarded(run: Any) -> Any:
    saved = ctx.prec
    ctx.prec = PREC
    try:
        return run()
    except CheckFailure:
        raise
    except (RecursionError, MemoryError, OverflowError) as exc:
        raise CheckFailure("structure", f"the certificate exceeds the kernel's limits ({type(exc).__name__})") from None
    except (TypeError, AttributeError, KeyError, IndexError, ValueError, ZeroDivisionError) as exc:
        raise CheckFailure("structure", f"malformed certificate ({type(exc).__name__}: {str(exc)[:120]})") from None
    finally:
        ctx.prec = saved


def check_certificate(data: Any, jobs: int = 1, progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Check every link; returns a summary, raises :class:`CheckFailure` at the first failing link.

    A ``"refuted"`` certificate is valid when its counterexample re-evaluates as one; an
    ``"inconclusive"`` one claims nothing (its structure is still checked). Malformed data that
    slips past the explicit shape checks is reported as a ``structure`` failure, never as valid.

    With ``jobs`` > 1, ``jobs`` worker processes check the leaves of the trees (:mod:`.pool`)
    when they are large enough to be worth it; the verdict, and on a failure its message (the
    first failing leaf in pre-order), are those of ``jobs`` = 1.

    Parameters
    ----------
    data : dict
        The certificate as read by :func:`load_exact`.
    jobs : int
        Worker processes for the leaves of large trees (1: in this process).
    progress : callable or None
        Called as ``progress(done, total)`` with the number of proof leaves (of every tree
        together) found to hold so far and their total, counted from the trees' entries before the
        check; at most about :data:`TICKS` times, in increasing order of ``done``, and a last time
        as ``progress(total, total)`` when every link holds (with ``jobs`` > 1 the counts advance as
        the workers' slices complete, in pre-order). Only certificates with trees call it (a
        refuted or inconclusive one does not). It is a side channel: the verdict and the summary
        do not depend on it; an exception it raises stops further calls and is reported as a
        :class:`RuntimeWarning` once every link holds (a failing check raises its
        :class:`CheckFailure` unchanged).

    Returns
    -------
    dict
        The kernel's summary.

    Raises
    ------
    CheckFailure
        At the first link that fails.
    ValueError
        For a bad ``jobs``.
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs: expected a positive integer, found {jobs!r}")
    ticker = None if progress is None else _Ticker(progress)

    def run() -> dict[str, Any]:
        if isinstance(data, dict) and data.get("format") == FORMAT_3:
            return MultiCertificate(data).check(jobs, ticker)
        if isinstance(data, dict) and data.get("method") == "direct":
            return DirectCertificate(data).check(jobs, ticker)
        if isinstance(data, dict) and "method" in data:
            raise CheckFailure("structure", "method: expected 'direct' or no method field")
        return Certificate(data).check(jobs, ticker)

    out = _guarded(run)
    if ticker is not None:  # every link holds (a failure propagates unchanged, without a warning)
        ticker.finish()
        ticker.warn()
    return out
