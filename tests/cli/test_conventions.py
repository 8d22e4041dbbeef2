"""Command-line conventions (issue 15): ``--version``, ``--progress``, self-contained help, the example
problem file, ``regions --list``/``--inputs``, one JSON rule for numbers, indented JSON, human output
without Python reprs, ``simulate --trajectories``, the certify flags and the CLF's named gains."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import verify
from verify.cli.app import build_parser, exact_number_fields, main
from verify.errors import InputError
from verify.network import load_network
from verify.regions import enumerate_regions

ROOT = Path(__file__).resolve().parents[2]
CERT = ROOT / "proofs" / "quad1d.json"
PAPER_CERT = ROOT / "proofs" / "quad1d_paper.json"
NETWORK = ROOT / "models" / "quad1d" / "network.json"
PAPER_NET = ROOT / "models" / "quad1d" / "network_paper.json"
EXAMPLE = ROOT / "examples" / "level" / "quad1d_problem.json"
BOX = ["--lower", "-3.2", "-2.3", "-1.6", "--upper", "3.2", "2.3", "1.6"]
AUDIT = [str(PAPER_NET), "--model", "quad1d", "--config", "paper"]


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, dict[str, Any], str]:
    rc, out, _ = run(capsys, *argv, "--json")
    return rc, json.loads(out), out


# ------------------------------------------------------------------------------------------------
# 1-3: --version, --progress, help texts
# ------------------------------------------------------------------------------------------------
def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out == f"verify (flatcert) {verify.__version__}\n"
    assert re.fullmatch(r"\d+\.\d+\.\d+", verify.__version__)


def test_version_of_the_console_script() -> None:
    script = Path(sys.executable).parent / "verify"
    if not script.is_file():
        pytest.skip("the console script is not installed beside this interpreter")
    done = subprocess.run([str(script), "--version"], capture_output=True, text=True, timeout=120,
                          check=False)
    assert done.returncode == 0 and done.stdout == f"verify (flatcert) {verify.__version__}\n"


def test_progress_flag() -> None:
    p = build_parser()
    assert p.parse_args(["regions", "n.json"]).progress is False
    assert p.parse_args(["--progress", "regions", "n.json"]).progress is True
    args = p.parse_args(["-q", "--progress", "regions", "n.json"])
    assert args.quiet and args.progress  # both given: -q wins where the bars are drawn


def _subcommands() -> list[str]:
    p = build_parser()
    sub = next(a for a in p._actions if a.dest == "command")
    return sorted(sub.choices)  # type: ignore[union-attr]


def test_every_subcommand_is_listed() -> None:
    assert {"regions", "train", "sweep", "level", "check", "certify", "simulate", "report", "audit"} <= set(_subcommands())


@pytest.mark.parametrize("argv", [[], *[[s] for s in _subcommands()]])
def test_help_is_self_contained(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "usage: verify" in text
    assert "contracts" not in text.lower() and "§" not in text and "section 4" not in text


def test_global_help_names_version_and_progress(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "--version" in text
    assert "show progress bars on stderr even when it is not a terminal" in " ".join(text.split())


@pytest.mark.parametrize("argv", [["level"], ["certify"], ["audit", "n.json"], ["regions"], ["level", "p.json", "--method", "x"]])
def test_usage_errors_are_self_contained(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "error:" in err and "contracts" not in err.lower() and "§" not in err


def test_level_help_says_what_a_problem_file_holds(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["level", "--help"])
    text = capsys.readouterr().out
    lines = [ln for ln in text.splitlines() if "level_upper" in ln or "kappa." in ln]
    assert len(lines) == 2, text  # two lines: what is left out, what is kept
    for key in ("level", "level_upper", "status", "epsilon_lower", "system"):
        assert key in lines[0]
    for key in ("model", "network", "workspace", "u_bar", "u_scale", "epsilon", "A", "B", "K", "P", "kappa"):
        assert key in lines[1]
    assert "taken as given" in lines[1]
    assert "examples/level/quad1d_problem.json" in text and (ROOT / "examples" / "level" / "quad1d_problem.json").is_file()


# ------------------------------------------------------------------------------------------------
# 4: the example problem file, kept in step with the shipped certificate
# ------------------------------------------------------------------------------------------------
#: Certificate keys a problem file leaves out (contracts section 4), and the certificate's own
#: bookkeeping, which is no part of a problem.
NOT_IN_A_PROBLEM = {"level", "level_upper", "status", "epsilon_lower", "system"}
CERTIFICATE_ONLY = {"format", "proof", "summary"}
#: The order of the keys in the example (contracts section 3's table; any other key after them).
PROBLEM_ORDER = ("model", "network", "workspace", "u_bar", "u_scale", "epsilon", "A", "B", "K", "P", "kappa")


def problem_from_certificate(cert: dict[str, Any]) -> dict[str, Any]:
    """The problem file of a certificate: its keys minus the claim's and the bookkeeping, unchanged.

    This is the script that wrote ``examples/level/quad1d_problem.json``
    (``json.dumps(problem_from_certificate(proofs/quad1d.json), indent=1)``)."""
    kept = [k for k in cert if k not in NOT_IN_A_PROBLEM | CERTIFICATE_ONLY]
    order = [k for k in PROBLEM_ORDER if k in kept] + [k for k in kept if k not in PROBLEM_ORDER]
    return {k: cert[k] for k in order}


def test_the_example_problem_matches_the_shipped_certificate() -> None:
    cert = json.loads(CERT.read_text())
    example = json.loads(EXAMPLE.read_text())
    assert example == problem_from_certificate(cert)
    assert set(example) == {"model", "network", "workspace", "u_bar", "u_scale", "epsilon", "A", "B", "K", "P", "kappa"}
    assert EXAMPLE.read_text() == json.dumps(problem_from_certificate(cert), indent=1) + "\n"
    assert (EXAMPLE.parent / "README.md").is_file()


def test_level_of_the_example_is_the_certificates(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run_json(capsys, "level", str(EXAMPLE))
    assert rc == 0
    cert = json.loads(CERT.read_text())
    assert isinstance(out["level"], float)
    assert out["level"] == pytest.approx(cert["summary"]["level_qp"], rel=1e-6)
    assert Fraction(cert["level"]) <= Fraction(repr(out["level"]))  # the certified level is backed off below it
    assert out["decay"]["holds"] is True


# ------------------------------------------------------------------------------------------------
# 5: regions --list in text, --inputs for files without names
# ------------------------------------------------------------------------------------------------
def test_regions_list_without_json(capsys: pytest.CaptureFixture[str]) -> None:
    net = load_network(NETWORK)
    expected = enumerate_regions(net, np.array([-3.2, -2.3, -1.6]), np.array([3.2, 2.3, 1.6]))
    rc, text, _ = run(capsys, "regions", str(NETWORK), *BOX)
    assert rc == 0 and len(text.strip().splitlines()) == 1  # the count line only
    rc, text, _ = run(capsys, "regions", str(NETWORK), *BOX, "--list")
    lines = text.strip().splitlines()
    assert rc == 0 and lines[0].startswith(f"{len(expected)} full-dimensional activation regions")
    assert "pattern" in lines[1] and "facets" in lines[1] and "interior point (z2, z3, v)" in lines[1]
    rows = lines[2:]
    assert len(rows) == len(expected)
    for k, (row, reg) in enumerate(zip(rows, expected)):
        idx, pattern, facets, *point = row.replace(",", " ").split()
        assert int(idx) == k and pattern == "".join("1" if a else "0" for a in reg.pattern)
        assert int(facets) == reg.polytope.A.shape[0]
        x = np.array([float(v) for v in point])
        assert x.shape == (3,) and np.allclose(x, reg.interior_point, rtol=1e-5, atol=1e-6)
        assert np.all(reg.polytope.A @ x <= reg.polytope.b + 1e-9)  # the printed point is inside its region


def _onnx_without_names(path: Path) -> None:
    """The shipped Quad1D network as an ONNX graph written with onnx.helper, no metadata."""
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper, numpy_helper

    net = load_network(NETWORK)
    nodes, inits, cur = [], [], "x"
    for k, (W, b) in enumerate(zip(net.weights, net.biases)):
        inits += [numpy_helper.from_array(np.array(W, dtype=np.float64), f"W{k}"),
                  numpy_helper.from_array(np.array(b, dtype=np.float64), f"b{k}")]
        nodes.append(helper.make_node("Gemm", [cur, f"W{k}", f"b{k}"], [f"g{k}"], transB=1))
        cur = f"g{k}"
        if k < len(net.weights) - 1:
            nodes.append(helper.make_node("Relu", [cur], [f"r{k}"]))
            cur = f"r{k}"
    graph = helper.make_graph(nodes, "g", [helper.make_tensor_value_info("x", TensorProto.DOUBLE, [1, net.n_inputs])],
                              [helper.make_tensor_value_info(cur, TensorProto.DOUBLE, [1, 1])], initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    assert not model.metadata_props
    onnx.save(model, str(path))


def _torch_state_without_names(path: Path) -> None:
    torch = pytest.importorskip("torch")
    from verify.network.torch_io import network_to_torch

    torch.save(network_to_torch(load_network(NETWORK)).state_dict(), str(path))  # a bare state_dict: no names


@pytest.mark.parametrize("write, name", [(_onnx_without_names, "net.onnx"), (_torch_state_without_names, "net.pt")])
def test_regions_inputs_for_files_without_names(tmp_path: Path, capsys: pytest.CaptureFixture[str], write: Any,
                                                name: str) -> None:
    path = tmp_path / name
    write(path)
    _, ref, _ = run_json(capsys, "regions", str(NETWORK), *BOX)
    rc, out, _ = run_json(capsys, "regions", str(path), *BOX, "--inputs", "z2", "z3", "v")
    assert rc == 0 and out["inputs"] == ["z2", "z3", "v"] and out["regions"] == ref["regions"]
    rc, _, err = run(capsys, "regions", str(path), *BOX)  # no names and no --inputs
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "--inputs" in err and str(path) in err
    rc, _, err = run(capsys, "regions", str(path), *BOX, "--inputs", "z2", "v")  # wrong count
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "3 inputs" in err and "Traceback" not in err


def test_regions_inputs_must_match_a_json_file(capsys: pytest.CaptureFixture[str]) -> None:
    rc, _, err = run(capsys, "regions", str(NETWORK), *BOX, "--inputs", "z1", "z3", "v")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "inputs" in err


# ------------------------------------------------------------------------------------------------
# 6: one rule for numbers in JSON
# ------------------------------------------------------------------------------------------------
_NUMBER = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$|^[+-]?\d+/\d+$")
#: Subtrees that are certificate data and keep the certificate's spelling; keys that hold digits
#: that are not numbers (activation patterns).
CERTIFICATE_DATA = {"summary", "proof", "network"}
NOT_NUMBERS = {"pattern"}


def numeric_strings(obj: Any, path: str = "") -> Iterator[str]:
    """Paths of string values that spell a number outside ``*_exact`` fields and certificate data."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k.endswith("_exact") or k in CERTIFICATE_DATA or k in NOT_NUMBERS:
                continue
            yield from numeric_strings(v, f"{path}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from numeric_strings(v, f"{path}[{i}]")
    elif isinstance(obj, str) and _NUMBER.match(obj):
        yield path


def exact_pairs(obj: Any) -> Iterator[tuple[Any, Any]]:
    """Every ``<key>`` / ``<key>_exact`` pair of the output."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k.endswith("_exact") and k[: -len("_exact")] in obj:
                yield obj[k[: -len("_exact")]], v
            elif k not in CERTIFICATE_DATA:
                yield from exact_pairs(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from exact_pairs(v)


def assert_pair(value: Any, exact: Any) -> None:
    """``exact`` spells ``value`` exactly: the same shape (lists, objects), strings beside numbers."""
    if isinstance(exact, dict):
        assert isinstance(value, dict) and set(value) == set(exact)
        for k in exact:
            assert_pair(value[k], exact[k])
    elif isinstance(exact, list):
        assert isinstance(value, list) and len(value) == len(exact)
        for v, e in zip(value, exact):
            assert_pair(v, e)
    else:
        assert isinstance(exact, str) and isinstance(value, (int, float)) and not isinstance(value, bool)
        assert value == float(Fraction(exact))  # the float is the nearest double of the exact value


def assert_json_rule(out: dict[str, Any]) -> None:
    assert list(numeric_strings(out)) == []
    for value, exact in exact_pairs(out):
        assert_pair(value, exact)


def test_exact_number_fields() -> None:
    assert exact_number_fields("1.68269311011") == (1.68269311011, "1.68269311011")
    assert exact_number_fields("1/3") == (1 / 3, "1/3")
    assert exact_number_fields(["0.1", "-2"]) == ([0.1, -2.0], ["0.1", "-2"])
    assert exact_number_fields(Fraction(349, 2000)) == (0.1745, "0.1745")
    assert exact_number_fields("349/2000", keep_spelling=False) == (0.1745, "0.1745")
    with pytest.raises(TypeError, match="exact number"):
        exact_number_fields(0.1)
    with pytest.raises(ValueError):
        exact_number_fields("abc")


@pytest.fixture(scope="module")
def certify_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """``verify certify quad1d`` once with ``--json --out`` and once in text (shared by the tests below)."""
    import contextlib
    import io

    out = tmp_path_factory.mktemp("certify") / "quad1d.json"
    runs: dict[str, Any] = {}
    for key, extra in (("json", ["--json", "--out", str(out)]), ("text", [])):
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            rc = main(["certify", "quad1d", *extra])
        runs[key] = (rc, buf.getvalue())
    runs["certificate"] = json.loads(out.read_text())
    return runs


def test_certify_json_follows_the_rule(certify_runs: dict[str, Any]) -> None:
    rc, text = certify_runs["json"]
    out, cert = json.loads(text), certify_runs["certificate"]
    assert rc == 0 and out["status"] == "verified"
    assert isinstance(out["level"], float) and out["level_exact"] == cert["level"]
    assert out["level"] == float(Fraction(cert["level"]))
    assert isinstance(out["epsilon"], float) and out["epsilon_exact"] == cert["epsilon"]
    assert list(out)[:6] == ["status", "certificate", "level", "level_exact", "epsilon", "epsilon_exact"]
    assert_json_rule(out)


def test_level_json_follows_the_rule(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run_json(capsys, "level", str(EXAMPLE), "--method", "both")
    assert rc == 0 and isinstance(out["level"], float)
    assert out["decay"]["kappa"] == 0.01 and out["decay"]["kappa_exact"] == "0.01"
    assert_json_rule(out)


def test_check_json_follows_the_rule(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run_json(capsys, "check", str(CERT))
    assert rc == 0 and out["valid"] is True
    assert_json_rule(out)


def test_audit_json_follows_the_rule(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run_json(capsys, "audit", *AUDIT, "--claimed-epsilon", "1/3000")
    assert rc == 1 and out["claim"] == "false"
    assert out["claimed_epsilon"] == 1 / 3000 and out["claimed_epsilon_exact"] == "1/3000"
    assert out["workspace"] == {"lower": [-1.5, -1.1, -0.75], "upper": [1.5, 1.1, 0.75]}
    assert out["workspace_exact"] == {"lower": ["-1.5", "-1.1", "-0.75"], "upper": ["1.5", "1.1", "0.75"]}
    assert isinstance(out["epsilon"], float) and Fraction(out["epsilon_exact"]) >= Fraction(1, 3000)
    assert_json_rule(out)


def test_simulate_json_follows_the_rule(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run_json(capsys, "simulate", "quad1d", "--controller", "clf", "--case", "1", "--t-final", "0.1")
    cert = json.loads(CERT.read_text())
    assert rc == 0 and out["u_bar"] == 0.1745 and out["u_bar_exact"] == "0.1745"
    assert Fraction(out["settings"]["level_exact"]) == Fraction(cert["level"])
    assert Fraction(out["settings"]["certificate"]["kappa_exact"]) == Fraction(cert["kappa"])
    assert_json_rule(out)


def test_the_rule_check_can_fail() -> None:
    with pytest.raises(AssertionError):
        assert_json_rule({"level": "1.5"})
    with pytest.raises(AssertionError):
        assert_json_rule({"level": 1.5, "level_exact": "1.25"})
    assert_json_rule({"level": 1.5, "level_exact": "3/2", "summary": {"epsilon": "0.1"}, "pattern": "101"})


# ------------------------------------------------------------------------------------------------
# 7: indented JSON from every subcommand
# ------------------------------------------------------------------------------------------------
def assert_indented(text: str) -> dict[str, Any]:
    obj = json.loads(text)
    assert isinstance(obj, dict) and text.endswith("}\n")
    lines = text.splitlines()
    assert len(lines) > 2 and lines[0] == "{" and lines[1].startswith(' "')
    assert text == json.dumps(obj, indent=1) + "\n"  # the same layout as emit_json(..., indent=1)
    return obj


FAST_JSON = {
    "regions": ["regions", str(NETWORK), *BOX, "--list"],
    "level": ["level", str(EXAMPLE)],
    "check": ["check", str(PAPER_CERT)],
    "audit": ["audit", *AUDIT],
    "simulate": ["simulate", "quad1d", "--controller", "erg", "--case", "1", "--t-final", "0.1"],
}


@pytest.mark.parametrize("name", sorted(FAST_JSON))
def test_json_is_indented(capsys: pytest.CaptureFixture[str], name: str) -> None:
    rc, out, _ = run(capsys, *FAST_JSON[name], "--json")
    assert rc == 0
    assert_indented(out)


def test_certify_json_is_indented(certify_runs: dict[str, Any]) -> None:
    assert_indented(certify_runs["json"][1])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["train", "report"])
def test_json_of_the_slow_subcommands_is_indented(tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str) -> None:
    argv = {
        "train": ["train", "quad1d", "--hidden", "3", "--mse-steps", "20", "--minimax-steps", "20", "--restarts", "1",
                  "--out", str(tmp_path / "net.json")],
        "report": ["report", str(PAPER_CERT), "--out", str(tmp_path / "report")],
    }[name]
    rc, out, _ = run(capsys, *argv, "--json")
    assert rc == 0
    assert_indented(out)


def test_sweep_json_is_indented(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """``verify sweep --json`` prints its result the same way (the sweep itself, minutes of training,
    is replaced by a stand-in: this tests the command line's printing, not the sweep)."""
    from verify.certify import sweep

    class Result:
        def to_dict(self) -> dict[str, Any]:
            return {"model": "quad1d", "rows": [{"hidden": [3], "level": 1.5, "level_exact": "1.5"}]}

    monkeypatch.setattr(sweep, "run_sweep", lambda *a, **kw: Result())
    rc, out, _ = run(capsys, "sweep", "quad1d", "--widths", "3", "--no-reference", "--json")
    assert rc == 0 and assert_indented(out) == Result().to_dict()


# ------------------------------------------------------------------------------------------------
# 8: human-readable output without Python reprs
# ------------------------------------------------------------------------------------------------
_REPR = re.compile(r"\('|\{'|\['|\(\d+,\)|array\(|np\.float|Fraction\(")


def assert_no_reprs(text: str) -> None:
    assert text.strip()
    bad = [ln for ln in text.splitlines() if _REPR.search(ln)]
    assert bad == [], bad


@pytest.mark.parametrize("argv", [
    ["regions", str(NETWORK), *BOX, "--list"],
    ["level", str(EXAMPLE), "--method", "both"],
    ["check", str(CERT)],
    ["audit", *AUDIT, "--claimed-epsilon", "0.0003"],
    ["simulate", "quad1d", "--controller", "clf", "--x0", "-1", "-0.3", "0.05", "--t-final", "0.1"],
])
def test_human_output_has_no_reprs(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    rc, out, _ = run(capsys, *argv)
    assert rc in (0, 1)
    assert_no_reprs(out)


def test_certify_text_has_no_reprs(certify_runs: dict[str, Any]) -> None:
    rc, text = certify_runs["text"]
    assert rc == 0 and "STATUS: VERIFIED" in text
    assert_no_reprs(text)


def test_audit_counterexample_reads_as_a_point(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run(capsys, "audit", *AUDIT, "--claimed-epsilon", "0.0003")
    line = next(ln for ln in out.splitlines() if ln.startswith("counterexample:"))
    assert rc == 1 and re.match(r"counterexample: z2 = \S+, z3 = \S+, v = \S+: error \d", line), line


def test_train_text_names_inputs_and_widths_plainly(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("torch")
    out = tmp_path / "net.json"
    rc, text, _ = run(capsys, "train", "quad1d", "--hidden", "2", "--mse-steps", "2", "--minimax-steps", "2",
                      "--restarts", "1", "--no-refit", "--out", str(out))
    assert rc == 0 and f"wrote {out}: z2, z3, v -> 2 -> 1, sampled max error" in text
    assert_no_reprs(text)


def test_the_repr_check_can_fail() -> None:
    for text in ("counterexample: {'z1': 0.1}", "wrote f: ('z1', 'v') -> (6,) -> 1", "x = ['a']"):
        with pytest.raises(AssertionError):
            assert_no_reprs(text)
    assert_no_reprs("counterexample: z1 = 0.1, v = -0.3: error 0.0021 (interior point [0.1, 0.2])")


# ------------------------------------------------------------------------------------------------
# 9: simulate --json: the summary first, the trajectories behind --trajectories
# ------------------------------------------------------------------------------------------------
SIM = ["simulate", "quad1d", "--controller", "erg", "--case", "1", "--t-final", "0.2"]
SUMMARY_ORDER = ["model", "controller", "case", "settings", "constraint_ok", "converged", "compute_ms", "max_abs_u"]


def test_simulate_json_summary_first(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run_json(capsys, *SIM)
    assert rc == 0 and list(out)[: len(SUMMARY_ORDER)] == SUMMARY_ORDER
    assert not {"t", "x", "u", "trace"} & set(out)
    assert out["model"] == "quad1d" and out["case"] == 1 and out["steps"] == 10


def test_simulate_json_trajectories_last(capsys: pytest.CaptureFixture[str]) -> None:
    rc, short, _ = run_json(capsys, *SIM)
    rc2, out, _ = run_json(capsys, *SIM, "--trajectories")
    assert rc == rc2 == 0 and list(out)[-3:] == ["t", "x", "u"]
    assert len(out["t"]) == len(out["x"]) == len(out["u"]) + 1 == 11 and out["x"][0] == [-2.0, -0.5, 0.085]
    summary = {k: v for k, v in out.items() if k not in ("t", "x", "u")}
    assert list(summary) == list(short)  # the same summary, in the same order
    rc, traced, _ = run_json(capsys, *SIM, "--trace")  # the diagnostics come with the steps they describe
    assert rc == 0 and list(traced)[-4:] == ["t", "x", "u", "trace"] and len(traced["trace"]["r_f"]) == 10


def test_simulate_steps_count_periods_with_two_inputs(capsys: pytest.CaptureFixture[str]) -> None:
    two = ROOT / "tests" / "control" / "fixtures" / "two_input"
    rc, out, _ = run_json(capsys, "simulate", str(two), "--controller", "nominal", "--x0", "0.9", "-0.8",
                          "--certificate", str(two / "cert.json"), "--t-final", "0.1", "--trajectories")
    assert rc == 0 and out["steps"] == len(out["u"]) == 5 and len(out["u"][0]) == 2
    assert out["u_bar_exact"] == ["1", "0.8"]


def test_not_applicable_names_the_model_first(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run_json(capsys, "simulate", "quad1d", "--controller", "clf", "--case", "2")
    assert rc == 3 and list(out)[:4] == ["model", "controller", "case", "applicable"] and out["applicable"] is False


def test_the_report_reader_takes_simulate_trajectories(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The report's simulations file is a list of ``verify simulate --json --trajectories`` outputs."""
    from verify.report.analysis import load_simulations

    rc, out, _ = run_json(capsys, *SIM, "--trajectories")
    p = tmp_path / "simulations.json"
    p.write_text(json.dumps([out]))
    runs = load_simulations(p)["runs"]
    assert rc == 0 and runs[0]["controller"] == "erg" and runs[0]["t"] and runs[0]["x"] and runs[0]["u"]
    script = (ROOT / "bench" / "simulations.py").read_text()
    assert '"--json", "--trajectories"' in script  # the script that writes reports/simulations.json asks for them


# ------------------------------------------------------------------------------------------------
# 10: certify's tolerances and limits on the command line
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("flag, value", [("--epsilon-target-ratio", "1"), ("--epsilon-target-ratio", "0.5"),
                                         ("--epsilon-target-ratio", "nan"), ("--epsilon-target-ratio", "inf"),
                                         ("--epsilon-target-ratio", "x"), ("--time-limit", "0"),
                                         ("--time-limit", "-1"), ("--time-limit", "inf"), ("--time-limit", "nan")])
def test_certify_limits_are_validated(tmp_path: Path, capsys: pytest.CaptureFixture[str], flag: str, value: str) -> None:
    out = tmp_path / "c.json"
    with pytest.raises(SystemExit) as exc:
        main(["certify", "quad1d", flag, value, "--out", str(out)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and flag in err and len(err.strip().splitlines()) == 1 and not out.exists()


@pytest.mark.parametrize("flag", [["--epsilon-target-ratio", "1.1"], ["--time-limit", "5"], ["--allow-model-mismatch"]])
def test_network_route_flags_are_refused_with_direct(capsys: pytest.CaptureFixture[str], flag: list[str]) -> None:
    rc, out, err = run(capsys, "certify", "quad1d", "--method", "direct", *flag)
    assert rc == 2 and out == "" and flag[0] in err and len(err.strip().splitlines()) == 1


def test_certify_passes_the_flags_on(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from verify.certify import pipeline

    seen: dict[str, Any] = {}

    def fake(model: str, **kw: Any) -> Any:
        seen.update(kw)
        raise InputError("stop here")

    monkeypatch.setattr(pipeline, "certify_model", fake)
    rc, _, err = run(capsys, "certify", "quad1d", "--epsilon-target-ratio", "1.05", "--time-limit", "30",
                     "--allow-model-mismatch")
    assert rc == 2 and "stop here" in err
    assert seen["epsilon_target_ratio"] == 1.05 and seen["time_limit"] == 30.0 and seen["allow_model_mismatch"] is True
    seen.clear()
    run(capsys, "certify", "quad1d")
    assert seen["epsilon_target_ratio"] == 1.01 and seen["time_limit"] is None and seen["allow_model_mismatch"] is False


def test_certify_keyword_names_exist() -> None:
    import inspect

    from verify.certify.pipeline import certify_model

    params = inspect.signature(certify_model).parameters
    assert {"epsilon_target_ratio", "time_limit", "allow_model_mismatch"} <= set(params)
    assert params["epsilon_target_ratio"].default == 1.01


@pytest.mark.parametrize("value", ["0", "-3", "inf", "nan", "x"])
def test_audit_time_limit_is_validated(capsys: pytest.CaptureFixture[str], value: str) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["audit", *AUDIT, "--time-limit", value])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "--time-limit" in err and len(err.strip().splitlines()) == 1


# ------------------------------------------------------------------------------------------------
# 11: the CLF controller takes any named gain
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("gain", ["paper_clf", "lmi_k0.01", "lqr_care"])
def test_clf_takes_any_named_gain(capsys: pytest.CaptureFixture[str], gain: str) -> None:
    rc, out, _ = run_json(capsys, "simulate", "quad1d", "--controller", "clf", "--x0", "-1", "-0.3", "0.05",
                          "--t-final", "0.1", "--gain", gain)
    assert rc == 0 and out["settings"]["desired_gain"] == gain


def test_clf_unknown_gain_lists_the_presets(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run(capsys, "simulate", "quad1d", "--controller", "clf", "--case", "1", "--gain", "nosuch")
    assert rc == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "'nosuch'" in err and all(g in err for g in ("paper_clf", "fmpc", "lqr", "lqr_care", "lmi_k0.01"))
