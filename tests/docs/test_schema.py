"""The certificate's JSON Schema (docs/schema/certificate.schema.json) against the kernel.

The schema describes shape only; these tests keep it honest in both directions: every shipped
certificate validates (the schema accepts what the kernel accepts), certificates mutated in shape are
rejected by the schema *and* by the kernel, the field sets equal the kernel's
(:mod:`verify.check.schema`), and the file is what ``docs/schema/make_schema.py`` writes.
"""

from __future__ import annotations

import copy
import importlib.util
import json
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest

from verify.check import CheckFailure, check_certificate, load_exact
from verify.check import schema as kernel_schema

jsonschema = pytest.importorskip("jsonschema")

ROOT = Path(__file__).resolve().parents[2]
SCHEMA_DIR = ROOT / "docs" / "schema"
SCHEMA_FILE = SCHEMA_DIR / "certificate.schema.json"
PROOFS = sorted((ROOT / "proofs").rglob("*.json"))
#: certificates above this size validate in about 4 s per MB: they run with the slow tests
FAST_BYTES = 2_000_000


def _maker() -> Any:
    spec = importlib.util.spec_from_file_location("make_schema", SCHEMA_DIR / "make_schema.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def schema() -> dict[str, Any]:
    return json.loads(SCHEMA_FILE.read_text())


@pytest.fixture(scope="module")
def validator(schema: dict[str, Any]) -> Any:
    return jsonschema.Draft202012Validator(schema)


def _defs(schema: dict[str, Any], name: str) -> dict[str, Any]:
    return schema["$defs"][name]


def _kernel(doc: dict[str, Any]) -> dict[str, Any]:
    """The kernel's verdict on ``doc`` read as a file would be (numbers exact)."""
    return check_certificate(load_exact(json.dumps(doc)))


def _plain(x: Any) -> Any:
    """A certificate read with json (floats) as the JSON text it came from."""
    return json.loads(json.dumps(x))


# ---------------------------------------------------------------- the schema itself ----------
def test_schema_is_a_valid_draft_2020_12_schema(schema: dict[str, Any]) -> None:
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    jsonschema.Draft202012Validator.check_schema(schema)
    assert "shape only" in schema["description"].lower() or "SHAPE ONLY" in schema["description"]
    assert "kernel checks the mathematics" in schema["description"]


def test_schema_file_is_what_the_generator_writes() -> None:
    assert SCHEMA_FILE.read_text() == _maker().render(), "run: python docs/schema/make_schema.py"


def test_field_sets_equal_the_kernels(schema: dict[str, Any]) -> None:
    ks = kernel_schema
    for fmt in ("1", "2"):
        top = _defs(schema, f"certificate_{fmt}")
        legacy = ks.LEGACY_INFORMATIONAL[""] if fmt == "1" else frozenset()
        assert set(top["required"]) == ks.TOP_REQUIRED
        assert set(top["properties"]) == ks.TOP_REQUIRED | (ks.TOP_OPTIONAL - {"method"}) | legacy
        assert top["additionalProperties"] is False
        direct = _defs(schema, f"direct_{fmt}")
        assert set(direct["required"]) == ks.TOP_REQUIRED | {"method"}
        assert set(direct["properties"]) == ks.TOP_REQUIRED | {"method", "summary", "reason"} | legacy
        system = top["properties"]["system"]["oneOf"][1]
        assert set(system["required"]) == ks.SYSTEM_KEYS
        assert set(system["properties"]) == ks.SYSTEM_KEYS | (ks.LEGACY_INFORMATIONAL["system"] if fmt == "1" else set())
        network = top["properties"]["network"]
        assert set(network["required"]) == ks.NETWORK_KEYS
        assert set(network["properties"]) == ks.NETWORK_KEYS | (ks.LEGACY_INFORMATIONAL["network"] if fmt == "1" else set())
    three = _defs(schema, "certificate_3")
    assert set(three["required"]) == ks.TOP3_REQUIRED
    assert set(three["properties"]) == ks.TOP3_REQUIRED | ks.TOP3_OPTIONAL
    constraint = three["properties"]["constraints"]["items"]
    assert set(constraint["required"]) == set(constraint["properties"]) == ks.CONSTRAINT_KEYS
    system3 = three["properties"]["system"]["oneOf"][1]
    assert set(system3["required"]) == set(system3["properties"]) == ks.SYSTEM3_KEYS
    assert set(system3["properties"]["inputs"]["items"]["required"]) == ks.SYSTEM3_INPUT_KEYS
    assert set(three["properties"]["counterexample"]["required"]) == ks.COUNTEREXAMPLE3_KEYS
    assert set(schema["properties"]["format"]["enum"]) == set(ks.FORMATS)


@pytest.mark.parametrize(("text", "ok"), [
    ("1.5", True), ("-0.25", True), (".5", True), ("5.", True), ("1e-3", True), ("  2 ", True),
    ("3/4", True), ("-3/4", True), ("1/0", False), ("1/00", False), ("abc", False), ("1.2.3", False),
    ("", False), (".", False), ("1e", False), ("0x10", False), ("inf", False), ("NaN", False),
])
def test_exact_number_spellings_match_the_kernels_reader(validator: Any, text: str, ok: bool) -> None:
    """A decimal or ``p/q`` string validates exactly when the kernel's reader takes it."""
    exact = jsonschema.Draft202012Validator({"$ref": "#/$defs/exact", "$defs": validator.schema["$defs"]})
    assert exact.is_valid(text) is ok
    from verify.check.numbers import num
    if ok:
        assert isinstance(num(text, "x"), Fraction)
    else:
        with pytest.raises(CheckFailure, match="expected an exact number"):
            num(text, "x")


# ---------------------------------------------------------------- shipped certificates -------
def _proof_params() -> list[Any]:
    out = []
    for p in PROOFS:
        marks = [pytest.mark.slow] if p.stat().st_size > FAST_BYTES else []
        out.append(pytest.param(p, id=str(p.relative_to(ROOT / "proofs")), marks=marks))
    return out


@pytest.mark.parametrize("path", _proof_params())
def test_every_shipped_certificate_validates(validator: Any, path: Path) -> None:
    doc = json.loads(path.read_text())
    errors = [f"{e.json_path}: {e.message[:200]}" for e in validator.iter_errors(doc)]
    assert errors == []


def test_every_format_is_shipped() -> None:
    """proofs/ holds an example of every format and route the schema describes."""
    seen = set()
    for p in PROOFS:
        doc = json.loads(p.read_text())
        seen.add((doc["format"], doc.get("method")))
    assert seen >= {("flatcert-certificate/1", None), ("flatcert-certificate/2", None),
                    ("flatcert-certificate/2", "direct"), ("flatcert-certificate/3", None)}


# ---------------------------------------------------------------- mutated certificates -------
@pytest.fixture(scope="module")
def quad1d() -> dict[str, Any]:
    return json.loads((ROOT / "proofs" / "quad1d.json").read_text())


@pytest.fixture(scope="module")
def arm2_inconclusive() -> dict[str, Any]:
    """proofs/arm2.json (format 3) as an inconclusive certificate without its proof trees: small,
    and every field but the proofs is still read by the kernel."""
    doc = json.loads((ROOT / "proofs" / "arm2.json").read_text())
    doc["status"] = "inconclusive"
    doc["reason"] = "proof trees removed for a schema test"
    for c in doc["constraints"]:
        c["proof"] = {}
    return doc


@pytest.fixture(scope="module")
def direct_inconclusive() -> dict[str, Any]:
    doc = json.loads((ROOT / "proofs" / "quad1d_direct.json").read_text())
    doc["status"] = "inconclusive"
    doc["reason"] = "proof tree removed for a schema test"
    doc["proof"] = {}
    return doc


def test_unmutated_bases_pass_both(validator: Any, quad1d: dict[str, Any], arm2_inconclusive: dict[str, Any],
                                   direct_inconclusive: dict[str, Any]) -> None:
    assert _kernel(quad1d)["status"] == "verified"
    for doc in (quad1d, arm2_inconclusive, direct_inconclusive):
        assert list(validator.iter_errors(doc)) == []
    assert _kernel(arm2_inconclusive) == {"status": "inconclusive", "checked": False, "format": "flatcert-certificate/3"}
    assert _kernel(direct_inconclusive)["status"] == "inconclusive"


def _set(path: list[Any], value: Any) -> Callable[[dict[str, Any]], None]:
    def run(doc: dict[str, Any]) -> None:
        for k in path[:-1]:
            doc = doc[k]
        doc[path[-1]] = value
    return run


def _drop(path: list[Any]) -> Callable[[dict[str, Any]], None]:
    def run(doc: dict[str, Any]) -> None:
        for k in path[:-1]:
            doc = doc[k]
        del doc[path[-1]]
    return run


QUAD1D_MUTATIONS = {
    "unknown top-level key": _set(["solver_log"], "x"),
    "missing level": _drop(["level"]),
    "level of the wrong type": _set(["level"], [1]),
    "kappa a boolean": _set(["kappa"], True),
    "epsilon not a number": _set(["epsilon"], "0.1.2"),
    "ratio with zero denominator": _set(["u_bar"], "1/0"),
    "unknown status": _set(["status"], "probably"),
    "summary not an object": _set(["summary"], ["x"]),
    "counterexample on a verified certificate": _set(["counterexample"], {"kind": "epsilon", "point": [0, 0, 0]}),
    "unknown key in system": _set(["system", "units"], "m"),
    "unknown key in a network layer": _set(["network", "layers", 0, "activation"], "relu"),
    "network input not a flat name": _set(["network", "inputs", 0], "speed"),
    "workspace without upper": _drop(["workspace", "upper"]),
    "missing proof tree": _drop(["proof", "inclusion_tree"]),
    "epsilon-tree entry a string": _set(["proof", "epsilon_tree", 0], "1"),  # the kernel: link epsilon
    "inclusion leaf with an extra key": _set(["proof", "inclusion_tree", 1], {"y": [0], "note": "x"}),
    "reason on a verified certificate": _set(["reason"], "because"),
    "model null with a system": _set(["model"], None),
}


@pytest.mark.parametrize("name", sorted(QUAD1D_MUTATIONS))
def test_mutated_certificate_is_rejected_by_schema_and_kernel(validator: Any, quad1d: dict[str, Any], name: str) -> None:
    doc = copy.deepcopy(quad1d)
    QUAD1D_MUTATIONS[name](doc)
    assert not validator.is_valid(doc)
    with pytest.raises(CheckFailure) as info:
        _kernel(doc)
    # a malformed tree entry is a failure of the tree's link (exit 1), every other one "not a certificate"
    assert info.value.link == ("epsilon" if "tree entry" in name else "structure"), str(info.value)


ARM2_MUTATIONS = {
    "unknown top-level key": _set(["network"], None),
    "missing level": _drop(["level"]),
    "unknown key in a constraint": _set(["constraints", 0, "weight"], 1),
    "K a vector (m x n expected)": _set(["K"], ["1", "2", "3", "4"]),
    "counterexample without input": _set(["counterexample"], {"kind": "epsilon", "point": [0, 0, 0, 0, 0]}),
    "relative degree not an integer": _set(["system", "relative_degrees"], ["two", 2]),
}


@pytest.mark.parametrize("name", sorted(ARM2_MUTATIONS))
def test_mutated_format3_certificate_is_rejected_by_both(validator: Any, arm2_inconclusive: dict[str, Any], name: str) -> None:
    doc = copy.deepcopy(arm2_inconclusive)
    ARM2_MUTATIONS[name](doc)
    if name.startswith("counterexample"):
        doc["status"] = "refuted"
        del doc["reason"]
    assert not validator.is_valid(doc)
    with pytest.raises(CheckFailure) as info:
        _kernel(doc)
    assert info.value.link == "structure", str(info.value)


DIRECT_MUTATIONS = {
    "a network on a direct certificate": _set(["network"], {"inputs": ["z1"], "layers": []}),
    "non-zero epsilon": _set(["epsilon"], "0.001"),
    "refuted direct certificate": _set(["status"], "refuted"),
    "unknown key": _set(["workspace_note"], "x"),
}


@pytest.mark.parametrize("name", sorted(DIRECT_MUTATIONS))
def test_mutated_direct_certificate_is_rejected_by_both(validator: Any, direct_inconclusive: dict[str, Any], name: str) -> None:
    doc = copy.deepcopy(direct_inconclusive)
    DIRECT_MUTATIONS[name](doc)
    if name.startswith("refuted"):
        doc["counterexample"] = {"kind": "inclusion", "point": [0, 0, 0]}
        del doc["reason"]
    assert not validator.is_valid(doc)
    with pytest.raises(CheckFailure) as info:
        _kernel(doc)
    assert info.value.link == "structure", str(info.value)


def test_summary_is_free_form(validator: Any, quad1d: dict[str, Any]) -> None:
    """Anything inside ``summary`` validates and leaves the kernel's verdict unchanged."""
    doc = copy.deepcopy(quad1d)
    doc["summary"] = {"anything": [1, {"nested": None}], "level_qp": "not even a number"}
    assert validator.is_valid(doc)
    assert _kernel(doc)["status"] == "verified"
