"""The same certificate from any engine (issue 14): in process, one worker, two workers; and a
worker killed mid-run loses nothing.

The clusters are ``eager`` (every map and tree piece goes to the workers however small) and the
inclusion tree is cut into pieces of a few nodes, so that these small problems run every
distributed path: steering rounds in pieces, the rigorous pass in chunks, inclusion trees from
holes, direct-route rounds. Equality is of the certificate's bytes as ``write_certificate``
writes them."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("distributed")

import verify.level.proof as proof_mod  # noqa: E402
from verify.certify.direct import certify_direct_model  # noqa: E402
from verify.certify.pipeline import certify_model  # noqa: E402
from verify.epsilon import certify_epsilon  # noqa: E402
from verify.model import load_model  # noqa: E402
from verify.network import load_network  # noqa: E402
from verify.parallel import DaskEngine, InProcess  # noqa: E402
from tests.multi_input_models import write_folder  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def text(cert: dict[str, Any]) -> str:
    return json.dumps(cert, indent=1, sort_keys=True)


@pytest.fixture(scope="module")
def two():
    with DaskEngine(workers=2, eager=True) as eng:
        yield eng


@pytest.fixture(scope="module")
def one():
    with DaskEngine(workers=1, eager=True) as eng:
        yield eng


@pytest.fixture
def small_pieces(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(proof_mod, "PIECE_NODES", 3)


def test_quad1d_certificate_is_byte_identical_on_every_engine(two, one, small_pieces):
    base = certify_model("quad1d", gain_name="paper_clf")
    assert base.status.value == "verified"
    shipped = (ROOT / "proofs" / "quad1d.json").read_text()
    assert text(base.certificate) + "\n" == shipped
    for eng in (one, two):
        out = certify_model("quad1d", gain_name="paper_clf", engine=eng)
        assert text(out.certificate) == text(base.certificate), eng.describe()


@pytest.mark.slow  # 8 s: the quad1d test above takes the same paths with fewer leaves
def test_first_order_rule_and_a_bigger_inclusion_tree(two, small_pieces):
    kw: dict[str, Any] = dict(gain_name="paper_clf", epsilon_rule="first", epsilon_target_ratio=1.2)
    base = certify_model("quad1d", **kw)
    out = certify_model("quad1d", engine=two, **kw)
    assert base.status.value == out.status.value == "verified"
    assert len(base.certificate["proof"]["epsilon_tree"]) > 1000
    assert text(out.certificate) == text(base.certificate)


def test_direct_route_is_byte_identical(two):
    base = certify_direct_model("quad1d", gain_name="paper_clf", rel_tol=1e-2)
    out = certify_direct_model("quad1d", gain_name="paper_clf", rel_tol=1e-2, engine=two)
    assert base.status.value == "verified"
    assert text(out.certificate) == text(base.certificate)


def test_two_input_model_is_byte_identical(two, small_pieces, tmp_path):
    folder = write_folder(tmp_path / "two_input")
    base = certify_model(str(folder))
    out = certify_model(str(folder), engine=two)
    assert base.status.value == "verified"
    assert text(out.certificate) == text(base.certificate)


class _Killer(DaskEngine):
    """A local cluster that kills one worker process (SIGKILL) while the ``at``-th distributed
    map is under way: after its first chunk came back, with the others in flight."""

    def __init__(self, at: int) -> None:
        super().__init__(workers=2, eager=True)
        self.at, self.maps, self.killed = at, 0, None

    def map(self, task, context, items, *, cost=None, progress=None):  # type: ignore[override]
        self.maps += 1
        if self.maps != self.at or self.killed is not None or len(items) < 8:
            if self.maps == self.at:
                self.at += 1  # too small to have chunks in flight: the next one
            return super().map(task, context, items, cost=cost, progress=progress)

        def kill(done: int, total: int) -> None:
            if self.killed is None and done < total:
                self.killed = self.worker_pids()[0]
                os.kill(self.killed, signal.SIGKILL)
            if progress is not None:
                progress(done, total)

        return super().map(task, context, items, cost=cost, progress=kill)


def test_a_killed_worker_loses_nothing():
    model = load_model("quad1d")
    net = load_network(ROOT / "bench" / "networks" / "quad1d_3-16-1.json", inputs=model.network_inputs)
    base = certify_epsilon(model, net)
    with _Killer(at=3) as eng:
        before = set(eng.worker_pids())
        got = certify_epsilon(model, net, engine=eng)
        assert eng.killed in before
        assert eng.killed not in set(eng.worker_pids())  # the nanny started another one
    assert got.tree == base.tree
    assert (got.epsilon, got.lower, got.leaves, got.worst_lower, got.worst_upper) == \
        (base.epsilon, base.lower, base.leaves, base.worst_lower, base.worst_upper)


def test_in_process_engine_is_the_default():
    model = load_model("quad1d")
    net = load_network(model.network_path, inputs=model.network_inputs)
    a = certify_epsilon(model, net)
    b = certify_epsilon(model, net, engine=InProcess())
    assert a.tree == b.tree and a.epsilon == b.epsilon


def test_direct_route_over_its_budget_is_the_same_on_every_engine(two):
    """Beyond max_boxes splits the direct route builds its tree best first within the budget: the
    same on every engine, and a sound (replayable) level."""
    from verify.direct import direct_level, ray_cast_limit, replay_direct_tree
    from verify.gains import load_model_and_gain

    model, gain = load_model_and_gain("quad1d", gain_name="paper_clf")
    ray = ray_cast_limit(model, gain)
    base = direct_level(model, gain, rel_tol=1e-2, ray=ray, max_boxes=300)
    got = direct_level(model, gain, rel_tol=1e-2, ray=ray, max_boxes=300, engine=two)
    assert not base.converged and base.boxes <= 300
    assert (got.tree, got.leaf_kinds, got.certified_level, got.boxes) == (base.tree, base.leaf_kinds, base.certified_level, base.boxes)
    assert 0 < base.certified_level < ray.limit
    replay_direct_tree(model, gain, base.certified_level, base.root_lower, base.root_upper, base.tree, base.leaf_kinds)


def test_inflated_level_fails_alike_on_every_engine(two, small_pieces):
    """A seeded fault: the inclusion tree at 1.5 times the certified level cannot be closed; the
    distributed exploration reports the same first unclosable piece (pre-order) as in process."""
    from verify.gains import load_model_and_gain
    from verify.level import LevelProblem, level_qp
    from verify.level.proof import ProofError, build_inclusion_tree

    model, gain = load_model_and_gain("quad1d", gain_name="paper_clf")
    net = load_network(model.network_path, inputs=model.network_inputs)
    lo, hi = model.workspace
    pr = LevelProblem(network=net, lower=lo, upper=hi, A=model.A, B=model.B, K=gain.K, P=gain.P, kappa=gain.kappa,
                      epsilon=0.0023016, u_bar=model.u_bar, u_scale=model.u_scale, model=model.name)
    bad = 1.5 * level_qp(pr).level
    messages = []
    for eng in (None, two):
        with pytest.raises(ProofError) as exc:
            build_inclusion_tree(pr, bad, engine=eng)
        messages.append(str(exc.value))
    assert messages[0] == messages[1] and "z'Pz" in messages[0]
