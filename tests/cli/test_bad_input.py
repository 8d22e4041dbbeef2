"""Bad input everywhere outside the kernel (issue 9, items 4-7): every command answers with exit 2
and one line on stderr naming the file and the field, never a traceback or the catch-all "internal
error", never a partial output file, never a hang; ``verify level`` refuses a K without decay;
``-v`` shows the toolkit's logs only, a closed stdout ends the program quietly.

Most tests run :func:`verify.cli.app.main` in-process; pipes and tracebacks run a subprocess.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest

from verify.cli import app as cli
from verify.files import jsonio
from verify.numeric import limits
from verify.files import outpaths
from verify.cli.app import EXIT_STDOUT_CLOSED, main
from verify.errors import InputError
from verify.model import load_model
from verify.model.expr import ExactTooLargeError, Num, Pow, Var, Mul, check_limits, eval_exact, parse, tree_measures

ROOT = Path(__file__).resolve().parents[2]
NETWORK = ROOT / "models" / "quad1d" / "network.json"
QUAD1D = ROOT / "models" / "quad1d"
CERT = ROOT / "proofs" / "quad1d.json"
VERIFY = Path(sys.executable).parent / "verify"


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def one_line(err: str, *needles: str) -> None:
    """One line on stderr, no traceback, not the catch-all, naming every needle."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and "internal error" not in err, err
    for needle in needles:
        assert needle in err, (needle, err)


def network_dict() -> dict[str, Any]:
    return json.loads(NETWORK.read_text())


# ------------------------------------------------------------------------------------------------
# the strict JSON reader
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "text, match",
    [
        ('{"a": 1, "a": 2}', r"x\.json: \(top level\): duplicate key 'a'"),
        ('{"a": {"b": [1, {"c": 1, "c": 2}]}}', r"x\.json: a\.b\[1\]: duplicate key 'c'"),
        ('{"a": [1, NaN]}', r"x\.json: a\[1\]: .*non-finite constant NaN"),
        ('{"a": Infinity}', r"x\.json: a: .*non-finite constant Infinity"),
        ('{"a": -Infinity}', r"x\.json: a: .*non-finite constant -Infinity"),
        ('{"a": 1e400}', r"x\.json: a: number 1e400 overflows a double"),
        ('{"a": -1e400}', r"x\.json: a: number -1e400 overflows a double"),
        ('{"a": 1e-99999999}', r"x\.json: a: exponent of '1e-99999999' is out of range"),
        ('{"a": 1' + "0" * 500 + "}", r"x\.json: a: integer 1000.* has more than 400 digits"),
        ('{"a": 0.' + "1" * 500 + "}", r"x\.json: a: number .* has more than 400 digits"),
        ("[" * 100_000 + "]" * 100_000, r"x\.json: JSON nested more than 64 levels deep"),
        ('{"a": [', r"x\.json: not valid JSON: Expecting value at line 1 column 8"),
    ],
)
def test_strict_json_reader(text: str, match: str) -> None:
    with pytest.raises(InputError, match=match):
        jsonio.parse_json(text, source="x.json")


def test_json_reader_counts_depth_outside_strings_only() -> None:
    assert jsonio.parse_json('{"a": "[[[[[[' + "[" * 100 + '", "b": [[1]]}', source="x") == {
        "a": "[[[[[[" + "[" * 100, "b": [[1]]}
    assert jsonio.json_depth('[{"a": "\\"]]]"}]') == 2


def test_json_reader_file_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(InputError, match=r"missing\.json: no such problem file"):
        jsonio.read_json(tmp_path / "missing.json", what="problem file")
    (tmp_path / "d.json").mkdir()
    with pytest.raises(InputError, match=r"d\.json: is a directory, expected a problem file"):
        jsonio.read_json(tmp_path / "d.json", what="problem file")
    (tmp_path / "latin1.json").write_bytes(b'{"a": "\xe9"}')
    with pytest.raises(InputError, match=r"latin1\.json: not UTF-8 text \(byte 0xe9 at offset 7\)"):
        jsonio.read_json(tmp_path / "latin1.json")
    f = tmp_path / "f.json"
    f.write_text("{}")
    with pytest.raises(InputError, match=r"f\.json/x\.json: no such file \(a parent of the path is a file\)"):
        jsonio.read_json(f / "x.json", what="file")

    def denied(*args: Any, **kwargs: Any) -> Any:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(jsonio, "open", denied, raising=False)
    with pytest.raises(InputError, match=r"f\.json: cannot read the JSON file \(permission denied\)"):
        jsonio.read_json(f)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no named pipes on this platform")
def test_a_named_pipe_is_refused_not_read(tmp_path: Path) -> None:
    fifo = tmp_path / "net.json"
    os.mkfifo(fifo)  # opening it for reading would block until a writer comes: a hang
    with pytest.raises(InputError, match=r"net\.json: not a regular file \(a pipe or a device\)"):
        jsonio.read_json(fifo, what="network file")


@pytest.mark.parametrize(
    "text, match",
    [
        ("1e401", r"n: exponent of '1e401' is out of range"),
        ("-2.5E-99999999", r"n: exponent of '-2.5E-99999999' is out of range"),
        ("1" * 401, r"n: number '1111.*' has more than 400 digits"),
        ("1/" + "3" * 401, r"n: ratio '1/333.*' has more than 400 digits"),
        ("9" * 2000, r"n: number too long"),
    ],
)
def test_number_text_limits(text: str, match: str) -> None:
    with pytest.raises(InputError, match=match):
        limits.check_number_text(text, "n")
    limits.check_number_text("1e400", "n")
    limits.check_number_text("-12.5/3", "n")  # not a ratio of the grammar: left to the caller's parser


def test_limits_equal_the_kernels() -> None:
    """The kernel keeps its own copy on purpose; a model accepted here must give a readable certificate."""
    from verify.check import numbers as kernel_numbers

    for name in ("MAX_DIGITS", "MAX_EXPONENT", "MAX_EXPR_CHARS", "MAX_EXPR_DEPTH", "MAX_EXPR_NODES", "MAX_POWER"):
        assert getattr(limits, name) == getattr(kernel_numbers, name), name
    assert limits.MAX_JSON_DEPTH == kernel_numbers.MAX_NESTING


# ------------------------------------------------------------------------------------------------
# network files: verify regions (and every other reader of a network)
# ------------------------------------------------------------------------------------------------
def _net_file(tmp_path: Path, kind: str) -> Path:
    p = tmp_path / "net.json"
    d = network_dict()
    text = json.dumps(d)
    if kind == "directory":
        p.mkdir()
    elif kind == "missing":
        pass
    elif kind == "not_utf8":
        p.write_bytes(text.replace('"v"', '"\\u00e9"').encode().replace(b"\\u00e9", b"\xe9"))
    elif kind == "malformed":
        p.write_text(text[:-3])
    elif kind == "overflow":
        p.write_text(text.replace('"bias": [', '"bias": [1e400, ', 1))
    elif kind == "nan":
        p.write_text(text.replace('"bias": [', '"bias": [NaN, ', 1))
    elif kind == "string_for_list":
        d["layers"][0]["bias"] = "1e400"
        p.write_text(json.dumps(d))
    elif kind == "list_for_scalar":
        d["layers"][0]["bias"] = [[b] for b in d["layers"][0]["bias"]]
        p.write_text(json.dumps(d))
    elif kind == "dict_for_list":
        d["layers"] = {"0": d["layers"][0]}
        p.write_text(json.dumps(d))
    elif kind == "deep":
        p.write_text('{"inputs": ' + "[" * 100_000 + "]" * 100_000 + "}")
    elif kind == "duplicate":
        p.write_text(text[:-1] + ', "inputs": ["z1", "z2", "v"]}')
    elif kind == "shape":
        d["layers"][1]["weight"] = [[1.0, 2.0]]
        p.write_text(json.dumps(d))
    return p


@pytest.mark.parametrize(
    "kind, needles",
    [
        ("directory", ["is a directory, expected a network file"]),
        ("missing", ["no such network file"]),
        ("not_utf8", ["not UTF-8 text"]),
        ("malformed", ["not valid JSON", "line 1"]),
        ("overflow", ["layers[0].bias[0]", "1e400 overflows a double"]),
        ("nan", ["layers[0].bias[0]", "non-finite constant NaN"]),
        ("string_for_list", ["layers[0].bias", "expected a list of numbers"]),
        ("list_for_scalar", ["layers[0].bias", "expected a list of numbers"]),
        ("dict_for_list", ["layers", "expected a non-empty list"]),
        ("deep", ["nested more than 64 levels"]),
        ("duplicate", ["duplicate key 'inputs'"]),
        ("shape", ["layers[1].weight", "expected 5 columns"]),
    ],
)
def test_regions_answers_a_bad_network_file(tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str,
                                            needles: list[str]) -> None:
    p = _net_file(tmp_path, kind)
    rc, out, err = run(capsys, "regions", str(p), "--json")
    assert rc == 2 and out == ""
    one_line(err, "verify regions: error:", str(p), *needles)


def test_onnx_and_torch_readers_answer_bad_files(tmp_path: Path) -> None:
    from verify.network import load_network

    (tmp_path / "d.onnx").mkdir()
    with pytest.raises(InputError, match=r"d\.onnx: is a directory, expected a network file"):
        load_network(tmp_path / "d.onnx", inputs=["z2", "z3", "v"])
    torch = pytest.importorskip("torch")
    bad = tmp_path / "lists.pt"
    torch.save({"0.weight": [[1.0, 2.0]], "0.bias": [0.0]}, bad)  # loads with weights_only=True, not tensors
    with pytest.raises(InputError, match=r"lists\.pt: not a supported torch network \(AttributeError"):
        load_network(bad, inputs=["z1", "v"])
    names = tmp_path / "names.pt"
    lin = torch.nn.Linear(2, 1).double()
    torch.save({"state_dict": torch.nn.Sequential(lin).state_dict(), "inputs": [1, 2]}, names)
    with pytest.raises(InputError, match=r"names\.pt: network\.inputs: expected names \(strings\), found int 1"):
        load_network(names)


def test_onnx_graph_with_a_missing_initializer(tmp_path: Path) -> None:
    onnx = pytest.importorskip("onnx")
    import numpy as np
    from onnx import TensorProto, helper, numpy_helper

    from verify.network import load_network

    g = helper.make_graph(
        [helper.make_node("Gemm", ["x", "W", "nobias"], ["y"], transB=1)], "g",
        [helper.make_tensor_value_info("x", TensorProto.DOUBLE, [None, 2])],
        [helper.make_tensor_value_info("y", TensorProto.DOUBLE, [None, 1])],
        initializer=[numpy_helper.from_array(np.ones((1, 2)), "W")],
    )
    p = tmp_path / "g.onnx"
    onnx.save(helper.make_model(g, opset_imports=[helper.make_opsetid("", 13)]), str(p))
    with pytest.raises(InputError, match=r"g\.onnx: .*(KeyError|graph input|initializer)"):
        load_network(p, inputs=["z1", "v"])


# ------------------------------------------------------------------------------------------------
# problem files: verify level (item 4), and the decay condition (item 6)
# ------------------------------------------------------------------------------------------------
def problem_dict() -> dict[str, Any]:
    cert = json.loads(CERT.read_text())
    return {k: cert[k] for k in ("model", "network", "workspace", "u_bar", "u_scale", "epsilon", "A", "B", "K", "P",
                                 "kappa")}


def write_problem(tmp_path: Path, d: dict[str, Any] | str, name: str = "problem.json") -> Path:
    p = tmp_path / name
    p.write_text(d if isinstance(d, str) else json.dumps(d))
    return p


@pytest.mark.parametrize(
    "edit, needles",
    [
        (lambda d: d.update(kappa="1e400"), ["kappa", "'1e400' overflows a double"]),
        (lambda d: d.update(kappa="1e99999999"), ["kappa", "exponent of '1e99999999' is out of range"]),
        (lambda d: d.update(u_bar=[0.1, 0.2]), ["u_bar: expected a number, found a list"]),
        (lambda d: d.update(kappa={"value": 1}), ["kappa: expected a number, found an object"]),
        (lambda d: d.update(K={"a": 1}), ["K: expected a list of numbers, found an object"]),
        (lambda d: d.update(K=[[1], [2], [3]]), ["K[0]: expected a number, found a list"]),
        (lambda d: d.update(P=[["1", "0", "0"], ["0", "1"], ["0", "0", "1"]]), ["P: rows of unequal length"]),
        (lambda d: d.update(P=[["1", "x", "0"], ["0", "1", "0"], ["0", "0", "1"]]), ["P[0][1]", "expected a number"]),
        (lambda d: d.update(A=[[0, 1], [0, 0], [0, 0]]), ["A: expected shape 3x3, found 3x2"]),
        (lambda d: d["workspace"].update(lower="-1"), ["workspace.lower: expected a list of numbers, found the string"]),
        (lambda d: d.update(network=[1, 2]), ["network: expected a JSON object"]),
        (lambda d: d.pop("K"), ["missing key 'K'"]),
        (lambda d: d.update(P=[[1, 0, 0], [0, -1, 0], [0, 0, 1]]), ["P: not positive definite"]),
    ],
)
def test_level_answers_a_bad_problem_file(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          edit: Callable[[dict[str, Any]], Any], needles: list[str]) -> None:
    d = problem_dict()
    edit(d)
    p = write_problem(tmp_path, d)
    rc, out, err = run(capsys, "level", str(p))
    assert rc == 2 and out == ""
    one_line(err, "verify level: error:", str(p), *needles)


@pytest.mark.parametrize(
    "text, needles",
    [
        ('{"kappa": "0.01", "kappa": "5"}', ["duplicate key 'kappa'"]),
        ('{"kappa": NaN}', ["kappa", "non-finite constant NaN"]),
        ('{"kappa": 1e400}', ["kappa", "overflows a double"]),
        ("[" * 100_000 + "]" * 100_000, ["nested more than 64 levels"]),
        ("{oops", ["not valid JSON"]),
    ],
)
def test_level_answers_a_malformed_problem_file(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str,
                                                needles: list[str]) -> None:
    p = write_problem(tmp_path, text)
    rc, out, err = run(capsys, "level", str(p))
    assert rc == 2 and out == ""
    one_line(err, str(p), *needles)
    rc, _, err = run(capsys, "level", str(tmp_path))  # a directory
    assert rc == 2
    one_line(err, str(tmp_path), "is a directory, expected a problem file")


def _no_decay(d: dict[str, Any]) -> None:
    d["K"] = [k.lstrip("-") for k in d["K"]]  # K = +B'P: the closed loop is unstable


def test_level_refuses_a_gain_without_decay(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = problem_dict()
    _no_decay(d)
    p = write_problem(tmp_path, d)
    rc, out, err = run(capsys, "level", str(p), "--json")
    assert rc == 2 and out == ""
    one_line(err, str(p), ": K: fails the decay condition", "--geometric")
    d = problem_dict()
    d["kappa"] = "-0.01"
    p = write_problem(tmp_path, d, "negative.json")
    rc, out, err = run(capsys, "level", str(p))
    assert rc == 2 and out == ""
    one_line(err, str(p), ": kappa: expected a decay rate > 0, found -0.01")


def test_level_geometric_flag_says_it_is_not_invariance(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = problem_dict()
    _no_decay(d)
    p = write_problem(tmp_path, d)
    rc, out, _ = run(capsys, "level", str(p), "--geometric", "--json")
    assert rc == 0
    res = json.loads(out)
    assert res["geometric_only"] is True and res["decay"]["holds"] is False and res["decay"]["field"] == "K"
    assert "NOT an invariance certificate" in res["warning"] and res["level"] > 0
    rc, out, _ = run(capsys, "level", str(p), "--geometric")
    assert rc == 0
    assert out.startswith("WARNING: K: fails the decay condition") and "purely geometric" in out
    assert "NOT an invariance certificate" in out


def test_level_with_decay_reports_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = write_problem(tmp_path, problem_dict())
    rc, out, _ = run(capsys, "level", str(p), "--json")
    assert rc == 0
    res = json.loads(out)
    assert res["geometric_only"] is False and res["decay"]["holds"] is True and res["decay"]["kappa"] == 0.01
    assert res["decay"]["kappa_exact"] == "0.01"  # the JSON rule: a number, and its exact spelling beside it
    assert "warning" not in res
    rc, out, _ = run(capsys, "level", str(p), "--geometric")  # harmless when the decay holds
    assert rc == 0 and "WARNING" not in out and "decay condition holds exactly" in out


# ------------------------------------------------------------------------------------------------
# model folders: model.toml, gains.toml, the expression parser
# ------------------------------------------------------------------------------------------------
PHI_U = 'phi_u = "tau*(v + gamma*z3)/(Gamma*sqrt(1 - nu**2)) + asin(nu)"'
NU = 'nu = "(z3 + gamma*z2)/Gamma"'
SQUARES = NU + "\n" + "\n".join(f'd{i} = "{f"d{i - 1}" if i else "nu"}*{f"d{i - 1}" if i else "nu"}"'
                                for i in range(40))


def model_copy(tmp_path: Path, *edits: tuple[str, str]) -> Path:
    d = tmp_path / "m"
    shutil.copytree(QUAD1D, d)
    text = (d / "model.toml").read_text()
    for old, new in edits:
        assert old in text
        text = text.replace(old, new, 1)
    (d / "model.toml").write_text(text)
    return d


@pytest.mark.parametrize(
    "edits, needles",
    [
        (((PHI_U, 'phi_u = "' + "-" * 3000 + 'v"'),), ["maps.phi_u", "nested deeper than 80 levels"]),
        (((PHI_U, PHI_U[:-1] + ' + 0*nu**10000000"'),), ["maps.phi_u", "exponent 10000000 is larger than the limit"]),
        (((PHI_U, PHI_U[:-1] + ' + 0*((nu**8)**16)"'),), ["maps.phi_u", "nested powers amount to an exponent of 128"]),
        (((PHI_U, 'phi_u = "' + "sin(" * 150 + "v" + ")" * 150 + '"'),), ["maps.phi_u", "nested deeper than 80 levels"]),
        (((PHI_U, 'phi_u = "' + "(" * 250 + "v" + ")" * 250 + '"'),), ["maps.phi_u", "too many nested parentheses"]),
        (((PHI_U, 'phi_u = "v' + " + v" * 5000 + '"'),), ["maps.phi_u", "longer than the limit of 20000"]),
        (((NU, SQUARES), (PHI_U, PHI_U[:-1] + ' + 0*d39"')), ["maps.phi_u", "larger than 20000 nodes"]),
        (((PHI_U, PHI_U[:-1] + ' + 1e99999999"'),), ["maps.phi_u", "exponent of '1e99999999' is out of range"]),
        ((('u_bar = "0.1745"', 'u_bar = "1e99999999"'),), ["u_bar", "exponent of '1e99999999' is out of range"]),
        ((('u_bar = "0.1745"', "u_bar = 1e99999999"),), ["u_bar", "out of range"]),
        ((('Gamma = "10"', 'Gamma = "1e350"'),), ["parameters.Gamma", "out of range"]),
        ((('u_e = "0"', 'u_e = "(9**64)*(9**64)*(9**64)*(9**64)*(9**64)*(9**64)*(9**64)*(9**64)"'),),
         ["u_e", "out of range"]),
        ((('u_bar = "0.1745"', "u_bar = " + "1" * 5000),), ["invalid TOML"]),
        ((('u_bar = "0.1745"', 'u_bar = "0.1745"\nxx = ' + "[" * 50_000 + "]" * 50_000),), ["invalid TOML"]),
        ((('z2 = ["-3.2", "3.2"]', 'z2 = [["-3.2"], "3.2"]'),), ["workspace.z2[0]", "expected a decimal string"]),
        ((('states = ["x1", "x2", "x3"]', "states = {a = 1}"),), ["states: expected a list of strings"]),
    ],
)
def test_certify_answers_a_bad_model_file(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          edits: tuple[tuple[str, str], ...], needles: list[str]) -> None:
    folder = model_copy(tmp_path, *edits)
    out = tmp_path / "cert.json"
    rc, stdout, err = run(capsys, "certify", str(folder), "--out", str(out))
    assert rc == 2 and stdout == "" and not out.exists()
    one_line(err, "verify certify: error:", "model.toml", *needles)


def test_model_and_gains_files_that_are_not_text(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = model_copy(tmp_path)
    toml = folder / "model.toml"
    toml.write_bytes(toml.read_bytes().replace(b"Horizontal", b"Horizontal\xff", 1))
    rc, _, err = run(capsys, "certify", str(folder))
    assert rc == 2
    one_line(err, "model.toml: not UTF-8 text (byte 0xff")
    shutil.copy(QUAD1D / "model.toml", toml)
    (folder / "gains.toml").unlink()
    (folder / "gains.toml").mkdir()
    rc, _, err = run(capsys, "certify", str(folder))
    assert rc == 2
    one_line(err, "gains.toml: is a directory")
    (folder / "gains.toml").rmdir()
    (folder / "gains.toml").write_text('[gains.g]\nkind = "preset"\nP = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n'
                                       'kappa = "1e99999999"\n')
    rc, _, err = run(capsys, "certify", str(folder), "--gain", "g")
    assert rc == 2
    one_line(err, "gains.toml", "kappa", "exponent of '1e99999999' is out of range")


def test_definitions_chained_too_deep_are_refused_in_any_order(tmp_path: Path) -> None:
    forward = NU + "\n" + "\n".join(f'c{i} = "{f"c{i - 1}" if i else "nu"}"' for i in range(200))
    backward = NU + "\n" + "\n".join(f'c{i} = "{f"c{i + 1}" if i < 199 else "nu"}"' for i in range(200))
    for k, defs in enumerate((forward, backward)):
        folder = model_copy(tmp_path / str(k), (NU, defs))
        with pytest.raises(InputError, match=r"model\.toml: definitions: definitions refer to each other more than 80"):
            load_model(folder)


@pytest.mark.parametrize(
    "text, match",
    [
        ("-" * 3000 + "x", "nested deeper than 80 levels"),
        ("x" + "+x" * 100, "nested deeper than 80 levels"),
        ("x**65", "exponent 65 is larger than the limit of 64"),
        ("x**" + "9" * 30, "is larger than the limit of 64"),
        ("(x**8)**9", "nested powers amount to an exponent of 72"),
        ("x" * 20_001, "longer than the limit of 20000"),
        ("x + 1" + "0" * 500, "has more than 400 digits"),
    ],
)
def test_expression_limits(text: str, match: str) -> None:
    with pytest.raises(InputError, match=r"f\.toml: maps\.phi_u: .*" + match):
        parse(text, ["x"], where="f.toml: maps.phi_u")
    assert parse("(x**8)**8", ["x"]) == Pow(Pow(Var("x"), 8), 8)  # x**64: at the limit


def test_tree_measures_count_shared_definitions_once_per_use() -> None:
    e: Any = Var("x")
    for _ in range(60):
        e = Mul(e, e)  # a DAG of 61 nodes, a tree of 2**61 - 1
    nodes, depth, power = tree_measures(e)
    assert nodes == limits.MAX_EXPR_NODES + 1 and depth == 61 and power == 1
    with pytest.raises(InputError, match="w: expression larger than 20000 nodes"):
        check_limits(e, "w")


def test_exact_evaluation_is_bounded() -> None:
    big = Num(Fraction(10) ** 300)
    with pytest.raises(ExactTooLargeError, match="needs more than 100000 bits"):
        eval_exact(Pow(Pow(big, 64), 64))
    e: Any = big
    for _ in range(12):
        e = Mul(e, e)
    with pytest.raises(ExactTooLargeError, match="needs more than 100000 bits"):
        eval_exact(e)


# ------------------------------------------------------------------------------------------------
# output paths: checked before any work, written atomically (item 4)
# ------------------------------------------------------------------------------------------------
def _forbid(monkeypatch: pytest.MonkeyPatch, target: str) -> None:
    def boom(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError(f"{target} ran although the output path is unusable")

    monkeypatch.setattr(target, boom)


def test_certify_checks_out_before_the_pipeline(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    _forbid(monkeypatch, "verify.certify.pipeline.certify_model")
    _forbid(monkeypatch, "verify.certify.direct.certify_direct_model")
    existing = tmp_path / "dir"
    existing.mkdir()
    rc, out, err = run(capsys, "certify", "quad1d", "--out", str(existing))
    assert rc == 2 and out == ""
    one_line(err, f"--out {existing}: is a directory")
    assert list(tmp_path.iterdir()) == [existing] and list(existing.iterdir()) == []  # no DIR.tmp
    rc, _, err = run(capsys, "certify", "quad1d", "--method", "direct", "--out", "/dev/null/x.json")
    assert rc == 2
    one_line(err, "--out /dev/null/x.json: cannot be created: /dev/null is not a directory")
    afile = tmp_path / "afile"
    afile.write_text("")
    rc, _, err = run(capsys, "certify", "quad1d", "--out", str(afile / "sub" / "c.json"))
    assert rc == 2
    one_line(err, f"{afile} is not a directory")
    rc, _, err = run(capsys, "certify", "quad1d", "--out", "")
    assert rc == 2
    one_line(err, "--out: expected a file path")


def test_train_checks_out_before_training(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    _forbid(monkeypatch, "verify.network.train.train_network")
    rc, _, err = run(capsys, "train", "quad1d", "--out", str(tmp_path))
    assert rc == 2
    one_line(err, f"--out {tmp_path}: is a directory")
    rc, _, err = run(capsys, "train", "quad1d", "--out", "/dev/null/net.json")
    assert rc == 2
    one_line(err, "/dev/null is not a directory")
    with pytest.raises(SystemExit) as exc:
        main(["train", "quad1d", "--hidden", "0"])
    assert exc.value.code == 2 and "expected an integer in 1..4096" in capsys.readouterr().err


def test_report_and_audit_check_their_directory_first(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    _forbid(monkeypatch, "verify.report.render.report_certificate")
    _forbid(monkeypatch, "verify.audit.audit_network")
    afile = tmp_path / "afile"
    afile.write_text("x")
    rc, _, err = run(capsys, "report", str(CERT), "--out", str(afile))
    assert rc == 2
    one_line(err, f"--out {afile}: exists and is not a directory")
    rc, _, err = run(capsys, "report", str(CERT), "--out", "/dev/null/rep")
    assert rc == 2
    one_line(err, "--out /dev/null/rep: cannot be created: /dev/null is not a directory")
    rc, _, err = run(capsys, "audit", str(NETWORK), "--model", "quad1d", "--report", str(afile / "r"))
    assert rc == 2
    one_line(err, f"--report {afile / 'r'}: cannot be created: {afile} is not a directory")
    sims = tmp_path / "sims.json"
    sims.write_text("[" * 100_000 + "]" * 100_000)
    rc, _, err = run(capsys, "report", str(CERT), "--out", str(tmp_path / "rep"), "--simulations", str(sims))
    assert rc == 2
    one_line(err, str(sims), "nested more than 64 levels")
    assert afile.read_text() == "x" and sorted(p.name for p in tmp_path.iterdir()) == ["afile", "sims.json"]


def _failing_replace(*args: Any, **kwargs: Any) -> None:
    raise OSError(28, "No space left on device")


def test_writers_leave_no_partial_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from verify.certify.certificate import write_certificate
    from verify.network import load_network, save_network

    net = load_network(NETWORK)
    monkeypatch.setattr(os, "replace", _failing_replace)
    with pytest.raises(InputError, match=r"c\.json: cannot write \(No space left on device\)"):
        write_certificate({"a": 1}, tmp_path / "c.json")
    with pytest.raises(InputError, match=r"n\.json: cannot write \(No space left on device\)"):
        save_network(net, tmp_path / "n.json")
    with pytest.raises(InputError, match=r"t\.txt: cannot write"):
        outpaths.atomic_write_text(tmp_path / "t.txt", "text")
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    write_certificate({"a": 1}, tmp_path / "sub" / "c.json")  # parents are created
    assert json.loads((tmp_path / "sub" / "c.json").read_text()) == {"a": 1}
    assert [p.name for p in (tmp_path / "sub").iterdir()] == ["c.json"]


def test_output_path_checks(tmp_path: Path) -> None:
    assert outpaths.check_output_file(tmp_path / "new" / "deeper" / "c.json") == tmp_path / "new" / "deeper" / "c.json"
    assert not (tmp_path / "new").exists()  # checking creates nothing
    assert outpaths.check_output_dir(tmp_path / "rep") == tmp_path / "rep"
    with pytest.raises(InputError, match="--out /dev/null: exists and is not a regular file"):
        outpaths.check_output_file("/dev/null")
    (tmp_path / "broken").symlink_to(tmp_path / "nowhere")
    with pytest.raises(InputError, match="is a broken symbolic link"):
        outpaths.check_output_dir(tmp_path / "broken")
    if os.geteuid() != 0:  # root may write anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            with pytest.raises(InputError, match="no write permission"):
                outpaths.check_output_file(ro / "c.json")
        finally:
            ro.chmod(0o700)


def test_simulate_refuses_a_run_that_could_not_end(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run(capsys, "simulate", "quad1d", "--controller", "clf", "--case", "1", "--dt", "1e-9")
    assert rc == 2 and out == ""
    one_line(err, "--dt 1e-09, --t-final 20: 2e+10 steps, more than the limit of 1000000")
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "quad1d", "--controller", "fmpc", "--case", "1", "--horizon", "1000000000"])
    assert exc.value.code == 2 and "expected an integer in 1..10000" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------------
# verify check: structural failures on stderr
# ------------------------------------------------------------------------------------------------
def test_check_prints_structural_failures_on_stderr(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for args in ([str(tmp_path)], [str(tmp_path), "--json"]):
        rc, out, err = run(capsys, "check", *args)
        assert rc == 2 and out == ""
        one_line(err, "verify check: error:", str(tmp_path), "is a directory")


# ------------------------------------------------------------------------------------------------
# the last-resort handler (item 4)
# ------------------------------------------------------------------------------------------------
def test_unexpected_exceptions_become_one_line(capsys: pytest.CaptureFixture[str],
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    def bug(args: Any) -> int:
        raise TypeError("unsupported operand\nsecond line")

    monkeypatch.setattr(cli, "cmd_regions", bug)
    rc, out, err = run(capsys, "regions", str(NETWORK))
    assert rc == 2 and out == ""
    assert err == ("verify regions: internal error (TypeError: unsupported operand); "
                   "run with -vv for the traceback\n")
    rc, _, err = run(capsys, "-vv", "regions", str(NETWORK))
    assert rc == 2 and "Traceback (most recent call last)" in err
    assert err.strip().splitlines()[-1] == "verify regions: internal error (TypeError: unsupported operand)"


def test_vv_shows_the_traceback_of_an_input_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, _, err = run(capsys, "-vv", "regions", str(tmp_path / "missing.json"))
    assert rc == 2 and "Traceback" in err and err.strip().splitlines()[-1].endswith("no such network file")


# ------------------------------------------------------------------------------------------------
# logging levels and a closed stdout (item 7)
# ------------------------------------------------------------------------------------------------
def test_log_levels_keep_solvers_quiet_below_vv() -> None:
    import logging

    loggers = [logging.getLogger(n) for n in ("verify", *cli.SOLVER_LOGGERS)]
    saved = [lg.level for lg in loggers]
    try:
        for verbose, quiet, mine, solver in [(0, False, logging.WARNING, logging.WARNING),
                                             (1, False, logging.INFO, logging.WARNING),
                                             (2, False, logging.DEBUG, logging.DEBUG),
                                             (3, False, logging.DEBUG, logging.DEBUG),
                                             (2, True, logging.ERROR, logging.ERROR)]:
            cli.configure_logging(verbose, quiet)
            assert logging.getLogger("verify.epsilon.certify").getEffectiveLevel() == mine
            for name in ("pyomo.contrib.appsi.solvers.highs", "pyomo.core", "highspy"):
                assert logging.getLogger(name).getEffectiveLevel() == solver, (verbose, name)
    finally:
        for lg, lvl in zip(loggers, saved):
            lg.setLevel(lvl)


def _run_with_closed_stdout(*argv: str, timeout: float = 180) -> tuple[int, str]:
    """Run ``verify ARGV`` with its stdout a pipe whose reader is gone (``| head`` that exited)."""
    proc = subprocess.Popen([str(VERIFY), *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            cwd=Path(__file__).parents[1])
    assert proc.stdout is not None
    proc.stdout.close()
    try:
        _, err = proc.communicate(timeout=timeout)  # a deadlock fails here instead of hanging the suite
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail(f"verify {' '.join(argv)} did not finish within {timeout} s with its stdout closed")
    return proc.returncode, err.decode()


def test_closed_stdout_ends_quietly() -> None:
    rc, err = _run_with_closed_stdout("regions", str(NETWORK), "--json", "--list")
    assert rc == EXIT_STDOUT_CLOSED == 141 and err == ""


def test_v_certify_into_a_closed_pipe_neither_hangs_nor_relays_solver_logs() -> None:
    # --json: the whole run, its INFO logs on stderr, then the one JSON write meets the closed pipe
    rc, err = _run_with_closed_stdout("-v", "certify", "quad1d", "--config", "paper", "--json")
    assert rc == EXIT_STDOUT_CLOSED
    assert "INFO verify." in err and "pyomo" not in err and "Traceback" not in err and "BrokenPipe" not in err
    # without --json the stage lines stream: the first one meets the closed pipe and the run ends there, quietly
    rc, err = _run_with_closed_stdout("-v", "certify", "quad1d", "--config", "paper")
    assert rc == EXIT_STDOUT_CLOSED
    assert "pyomo" not in err and "Traceback" not in err and "BrokenPipe" not in err
    done = subprocess.run([str(VERIFY), "-vv", "certify", "quad1d", "--config", "paper"], stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, timeout=180, cwd=Path(__file__).parents[1])
    assert done.returncode == 0 and b"DEBUG verify." in done.stderr and b"pyomo.contrib.appsi" in done.stderr
