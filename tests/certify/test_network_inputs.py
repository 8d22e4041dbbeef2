"""Both certify pipelines refuse a network whose inputs are not the model's network inputs, with
the same one line (verify.certify.outcome.check_network_inputs), before any work."""

from __future__ import annotations

from pathlib import Path

import pytest

from verify.certify.multi import certify_multi
from verify.certify.pipeline import certify_objects
from verify.errors import InputError
from verify.gains import load_model_and_gain
from verify.network import ReluNetwork, load_network

ROOT = Path(__file__).resolve().parents[2]


def _renamed(net: ReluNetwork) -> ReluNetwork:
    names = list(net.inputs)
    names[0], names[1] = names[1], names[0]  # same weights, the first two inputs' names swapped
    return ReluNetwork(tuple(names), net.weights, net.biases, net.metadata)


def test_single_input_pipeline_refuses_swapped_inputs() -> None:
    model, gain = load_model_and_gain("quad1d", gain_name="paper_clf")
    net = _renamed(load_network(ROOT / "models" / "quad1d" / "network.json"))
    with pytest.raises(InputError, match=r"^mine\.json\.inputs: expected \['z2', 'z3', 'v'\] \(the model's network "
                                         r"inputs\), found \['z3', 'z2', 'v'\]$"):
        certify_objects(model, net, gain, network_sources=["mine.json"])


def test_multi_input_pipeline_refuses_swapped_inputs() -> None:
    model, gain = load_model_and_gain("arm2")
    nets = [load_network(v.network_path) for v in (model.for_input(j) for j in range(model.m))]
    nets[1] = _renamed(nets[1])
    with pytest.raises(InputError, match=r"\.inputs: expected \[.*\] \(the model's network inputs\), found \[.*\]$"):
        certify_multi(model, gain, networks=nets, network_sources=["a.json", "b.json"])
