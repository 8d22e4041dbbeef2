"""Write ``certificate.schema.json``: the JSON Schema (draft 2020-12) of flatcert certificates.

Run ``python docs/schema/make_schema.py`` after a change of the certificate format; the test suite
(``tests/docs/test_schema.py``) fails when the written file differs from what this script builds,
when a field set differs from the kernel's (:mod:`verify.check.schema`), or when a shipped
certificate in ``proofs/`` does not validate. The schema describes shape only: the trusted kernel
(``verify check``) checks the mathematics, the limits and everything a schema cannot say (equal
dimensions across fields, exact values written twice, duplicate keys).

Standard library only.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
OUT = HERE / "certificate.schema.json"

FORMAT_1 = "flatcert-certificate/1"
FORMAT_2 = "flatcert-certificate/2"
FORMAT_3 = "flatcert-certificate/3"

#: a decimal as the kernel reads it (surrounding white space allowed); ASCII digits only
DECIMAL = r"^\s*[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?\s*$"
#: an exact ratio ``p/q``, q not zero
RATIO = r"^\s*[+-]?[0-9]+/0*[1-9][0-9]*\s*$"
#: the spellings of the number zero (a direct certificate's epsilon)
ZERO_DECIMAL = r"^\s*[+-]?(0+\.?0*|\.0+)([eE][+-]?[0-9]+)?\s*$"
ZERO_RATIO = r"^\s*[+-]?0+/0*[1-9][0-9]*\s*$"
NAME = r"^[A-Za-z_][A-Za-z0-9_]*$"
FLAT = r"^z[1-9][0-9]*$"
NET_INPUT = r"^(z[1-9][0-9]*|v|v[1-9][0-9]*)$"

#: informational fields that format 1 carried outside ``summary`` (the kernel's LEGACY_INFORMATIONAL)
LEGACY = {
    "": ("gain", "tools"),
    "system": ("description", "config", "network", "phi_u_expanded"),
    "network": ("input_lower", "input_upper", "model", "config"),
    "counterexample": ("violation",),
}


def _ref(name: str) -> dict[str, str]:
    return {"$ref": f"#/$defs/{name}"}


def _array(items: Any, **kw: Any) -> dict[str, Any]:
    return {"type": "array", "items": items, **kw}


def _obj(required: dict[str, Any], optional: dict[str, Any] | None = None, *, description: str | None = None,
        closed: bool = True) -> dict[str, Any]:
    """An object with exactly the ``required`` keys plus some of the ``optional`` ones."""
    out: dict[str, Any] = {"type": "object"}
    if description:
        out["description"] = description
    out["properties"] = {**required, **(optional or {})}
    out["required"] = sorted(required)
    if closed:
        out["additionalProperties"] = False
    return out


def _informational(what: str) -> dict[str, Any]:
    return {"description": f"{what}: informational, never read by the kernel (any JSON value)."}


def _legacy(fmt: str, section: str) -> dict[str, Any]:
    if fmt != FORMAT_1:
        return {}
    return {k: _informational("format 1 descriptive field") for k in LEGACY[section]}


def _witness(where: str) -> dict[str, Any]:
    return {"oneOf": [{"type": "null"}, _obj({"value": _ref("exact"), "point": _ref("vector")},
                                           description=f"value and the point ({where}) where it is attained")]}


def _system12(fmt: str) -> dict[str, Any]:
    return _obj({
        "name": {"type": "string", "minLength": 1, "description": "the model's name (equals the top-level model)"},
        "states": _ref("names"),
        "input": _ref("name"),
        "flat": _array({"type": "string", "pattern": FLAT}, minItems=1, description="z1..zn, in order"),
        "parameters": _ref("parameters"),
        "definitions": _ref("definitions"),
        "dynamics": _obj({"f": _ref("expressions"), "g": _ref("expressions")},
                        description="x' = f(x) + g(x) u, one expression per state"),
        "maps": _obj({"phi_x": _ref("expressions"), "phi_x_inv": _ref("expressions"), "phi_u": _ref("expression")}),
        "u_bar": _ref("exact"),
        "u_scale": _ref("exact"),
        "u_e": _ref("exact_or_expression"),
        "workspace": _ref("named_workspace"),
        "network_inputs": _ref("network_inputs"),
    }, _legacy(fmt, "system"), description="the embedded model definition (so the kernel re-evaluates phi_u "
                                            "without the model folder)")


def _network(fmt: str) -> dict[str, Any]:
    return _obj({
        "inputs": _ref("network_inputs"),
        "layers": _array(_obj({"weight": _ref("matrix"), "bias": _ref("vector")},
                            description="weight is out x in (row j: the weights into neuron j), one bias per row"),
                        minItems=1, maxItems=32, description="ReLU after every layer but the last, which has one output"),
    }, _legacy(fmt, "network"), description="the ReLU network, weights on raw model units")


def _counterexample(fmt: str, multi: bool = False) -> dict[str, Any]:
    req: dict[str, Any] = {"kind": {"enum": ["epsilon", "inclusion"]}, "point": _ref("vector")}
    if multi:
        req["input"] = {"type": "integer", "minimum": 0, "description": "the 0-based index of the refuted constraint"}
    return _obj(req, _legacy(fmt, "counterexample"),
               description="where the claim fails: an epsilon point (network inputs) or an inclusion point (z)")


def _status_rules(proof_verified: dict[str, Any], extra: list[dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """Rules shared by the certificate kinds: counterexample iff refuted, reason only when not
    verified, the proof's trees for a verified certificate, model null iff system null."""
    return [
        {"if": {"properties": {"status": {"const": "refuted"}}},
         "then": {"required": ["counterexample"]}, "else": {"not": {"required": ["counterexample"]}}},
        {"if": {"properties": {"status": {"const": "verified"}}},
         "then": {"not": {"required": ["reason"]}, "properties": {"proof": proof_verified}}},
        {"if": {"properties": {"model": {"type": "null"}}},
         "then": {"properties": {"system": {"type": "null"}}},
         "else": {"properties": {"system": {"type": "object"}}}},
        *(extra or []),
    ]


def _common_top() -> dict[str, Any]:
    return {
        "model": {"type": ["string", "null"], "description": "system name, or null for an abstract problem"},
        "A": _ref("matrix"),
        "P": _ref("matrix"),
        "kappa": _ref("exact"),
        "level": _ref("exact"),
        "level_upper": _witness("in z"),
        "status": {"enum": ["verified", "refuted", "inconclusive"]},
    }


def _common_optional() -> dict[str, Any]:
    return {
        "summary": {"type": "object", "description": "free-form, informational: timings, solver statistics, "
                                                     "second-pass opinions, tool versions; never read or trusted by the kernel"},
        "reason": {"type": "string", "description": "why the status is not verified (claims nothing)"},
    }


def _network_certificate(fmt: str) -> dict[str, Any]:
    top = {
        "format": {"const": fmt},
        **_common_top(),
        "system": {"oneOf": [{"type": "null"}, _system12(fmt)]},
        "network": _network(fmt),
        "workspace": _ref("workspace"),
        "u_bar": _ref("exact"),
        "u_scale": _ref("exact"),
        "epsilon": _ref("exact"),
        "epsilon_lower": _witness("in network input coordinates"),
        "B": _ref("column"),
        "K": _ref("vector"),
        "proof": {"type": "object", "description": "for a verified certificate the two trees; "
                                                    "otherwise not read by the kernel"},
    }
    optional = {**_common_optional(), "counterexample": _counterexample(fmt), **_legacy(fmt, "")}
    s = _obj(top, optional, description=f"{fmt}: one input, the network route")
    s["allOf"] = _status_rules(
        _obj({"epsilon_tree": _ref("epsilon_tree"), "inclusion_tree": _ref("inclusion_tree")}),
        [{"if": {"properties": {"system": {"type": "null"}}},
          "then": {"properties": {"epsilon_lower": {"type": "null"}}}}])
    return s


def _direct_certificate(fmt: str) -> dict[str, Any]:
    top = {
        "format": {"const": fmt},
        "method": {"const": "direct"},
        **_common_top(),
        "status": {"enum": ["verified", "inconclusive"]},
        "system": _system12(fmt),
        "model": {"type": "string"},
        "network": {"type": "null"},
        "workspace": {"type": "null"},
        "u_bar": _ref("exact"),
        "u_scale": _ref("exact"),
        "epsilon": {"anyOf": [{"type": "number", "const": 0}, {"type": "string", "pattern": ZERO_DECIMAL},
                              {"type": "string", "pattern": ZERO_RATIO}], "description": "zero: no network"},
        "epsilon_lower": {"type": "null"},
        "B": _ref("column"),
        "K": _ref("vector"),
        "proof": {"type": "object"},
    }
    s = _obj(top, {**_common_optional(), **_legacy(fmt, "")},
            description=f"{fmt} with method direct: a box tree on phi_u itself covering E(P, level), no network")
    s["allOf"] = _status_rules(_obj({"direct_root": _ref("workspace"), "direct_tree": _ref("direct_tree")}))
    return s


def _format3() -> dict[str, Any]:
    constraint = _obj({
        "input": _ref("name"),
        "network": _network(FORMAT_3),
        "u_bar": _ref("exact"),
        "u_scale": _ref("exact"),
        "epsilon": _ref("exact"),
        "epsilon_lower": _witness("in network input coordinates"),
        "proof": {"type": "object", "description": "for a verified certificate the two trees of this input"},
    }, description="input j: its network, bound, certified epsilon and proof trees")
    system = _obj({
        "name": {"type": "string", "minLength": 1},
        "states": _ref("names"),
        "flat": _array({"type": "string", "pattern": FLAT}, minItems=1),
        "parameters": _ref("parameters"),
        "definitions": _ref("definitions"),
        "dynamics": _obj({"f": _ref("expressions"),
                         "g": _array(_ref("expressions"), description="n rows of m expressions")}),
        "maps": _obj({"phi_x": _ref("expressions"), "phi_x_inv": _ref("expressions")}),
        "workspace": _ref("named_workspace"),
        "network_inputs": _ref("network_inputs"),
        "relative_degrees": _array({"type": "integer", "minimum": 1}, minItems=1),
        "inputs": _array(_obj({"name": _ref("name"), "u_bar": _ref("exact"), "u_scale": _ref("exact"),
                             "u_e": _ref("exact_or_expression"), "phi_u": _ref("expression")}), minItems=1),
    }, description="the embedded model with m inputs")
    top = {
        "format": {"const": FORMAT_3},
        **_common_top(),
        "system": {"oneOf": [{"type": "null"}, system]},
        "workspace": _ref("workspace"),
        "B": _ref("matrix"),
        "K": _ref("matrix"),
        "constraints": _array(constraint, minItems=1),
    }
    s = _obj(top, {**_common_optional(), "counterexample": _counterexample(FORMAT_3, multi=True)},
            description=f"{FORMAT_3}: m inputs, one network and one constraint per input")
    proofs = _obj({"epsilon_tree": _ref("epsilon_tree"), "inclusion_tree": _ref("inclusion_tree")})
    s["allOf"] = _status_rules({}, [
        {"if": {"properties": {"status": {"const": "verified"}}},
         "then": {"properties": {"constraints": {"items": {"properties": {"proof": proofs}}}}}},
        {"if": {"properties": {"system": {"type": "null"}}},
         "then": {"properties": {"constraints": {"items": {"properties": {"epsilon_lower": {"type": "null"}}}}}}},
    ])
    return s


def _defs() -> dict[str, Any]:
    split = _obj({"split": _array({"type": "integer", "minimum": 0}, minItems=2, maxItems=2)},
                description="split neuron j of layer k: children pre <= 0 (first, pre-order) and pre >= 0")
    signs = _obj({"y+": _ref("vector"), "y-": _ref("vector")},
                description="multipliers (>= 0) of the leaf's rows, one list per sign of the output row")
    return {
        "exact": {
            "description": "an exact number: a JSON number or a decimal string denotes that exact decimal, "
                           "\"p/q\" that exact ratio (kernel limits: 400 digits, decimal exponent 400)",
            "anyOf": [{"type": "number"}, {"type": "string", "pattern": DECIMAL}, {"type": "string", "pattern": RATIO}],
        },
        "exact_or_expression": {"anyOf": [{"type": "number"}, _ref("expression")],
                                "description": "a JSON number, or an expression string (a decimal string included)"},
        "vector": _array(_ref("exact")),
        "matrix": _array(_ref("vector"), minItems=1, description="a list of rows (the kernel checks the dimensions)"),
        "column": _array(_array(_ref("exact"), minItems=1, maxItems=1), minItems=1, maxItems=24, description="n x 1"),
        "name": {"type": "string", "pattern": NAME},
        "names": _array(_ref("name"), minItems=1, uniqueItems=True),
        "network_inputs": _array({"type": "string", "pattern": NET_INPUT}, minItems=1, uniqueItems=True,
                                description="names in the order z1..zn, then the flat input(s) v (or v1..vm)"),
        "expression": {"type": "string", "description": "an expression of the kernel's grammar (verify/check/expr.py)"},
        "expressions": _array(_ref("expression")),
        "parameters": {"type": "object", "propertyNames": {"pattern": NAME}, "additionalProperties": _ref("exact")},
        "definitions": {"type": "object", "propertyNames": {"pattern": NAME}, "additionalProperties": _ref("expression")},
        "workspace": _obj({"lower": _ref("vector"), "upper": _ref("vector")}, description="a box, one bound per coordinate"),
        "named_workspace": {"type": "object", "propertyNames": {"pattern": NET_INPUT},
                            "additionalProperties": _array(_ref("exact"), minItems=2, maxItems=2),
                            "description": "{name: [lower, upper]} over the network inputs"},
        "epsilon_tree": _array({"anyOf": [
            {"type": "integer", "minimum": -1,
             "description": "-1: a first-order leaf; i >= 0: bisect dimension i (pre-order)"},
            _obj({"taylor": _array({"anyOf": [split, signs]})}, description="a second-order leaf with its phase tree"),
        ]}, description="pre-order box tree over the workspace"),
        "inclusion_tree": _array({"anyOf": [
            split,
            _obj({"y": _ref("vector")}, description="a partially fixed leaf: multipliers bounding z'Pz on the leaf"),
            signs,
        ]}, description="pre-order activation tree covering every sign pattern"),
        "direct_tree": _array({"anyOf": [
            {"type": "integer", "minimum": 0, "description": "bisect dimension i (pre-order)"},
            _obj({"kind": {"const": "outside"}, "z0": _ref("vector")}, description="tangent bound at z0 exceeds the level"),
            _obj({"kind": {"const": "inside"}}, description="|phi_u| <= u_bar on the box"),
        ]}, description="pre-order box tree on z over proof.direct_root"),
    }


def build() -> dict[str, Any]:
    """The schema.

    Returns
    -------
    dict
        The JSON Schema (draft 2020-12) of every certificate format the kernel reads, ready for
        :func:`json.dumps`.
    """
    kinds = {
        "certificate_1": _network_certificate(FORMAT_1),
        "certificate_2": _network_certificate(FORMAT_2),
        "direct_1": _direct_certificate(FORMAT_1),
        "direct_2": _direct_certificate(FORMAT_2),
        "certificate_3": _format3(),
    }
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "urn:flatcert:schema:certificate",
        "title": "flatcert certificate",
        "description": (
            "The certificate written by `verify certify` and read by `verify check` (formats "
            "flatcert-certificate/1, /2 and /3; network and direct routes). This schema checks SHAPE ONLY: "
            "required keys, types, nesting, the spellings of exact numbers, and no unknown field outside "
            "`summary` (as the kernel). The trusted kernel checks the mathematics and everything a schema "
            "cannot express: equal dimensions across fields, values written twice agreeing exactly, "
            "duplicate keys, the limits on digits, nesting and sizes, and every proof link. A certificate "
            "that validates is not thereby valid; only `verify check` says so."
        ),
        "type": "object",
        "required": ["format"],
        "properties": {"format": {"enum": [FORMAT_1, FORMAT_2, FORMAT_3]}},
        "allOf": [
            {"if": {"properties": {"format": {"const": FORMAT_3}}},
             "then": _ref("certificate_3")},
            {"if": {"properties": {"format": {"const": FORMAT_1}}, "required": ["method"]},
             "then": _ref("direct_1")},
            {"if": {"properties": {"format": {"const": FORMAT_2}}, "required": ["method"]},
             "then": _ref("direct_2")},
            {"if": {"properties": {"format": {"const": FORMAT_1}}, "not": {"required": ["method"]}},
             "then": _ref("certificate_1")},
            {"if": {"properties": {"format": {"const": FORMAT_2}}, "not": {"required": ["method"]}},
             "then": _ref("certificate_2")},
        ],
        "$defs": {**_defs(), **kinds},
    }


def render() -> str:
    """The text of ``certificate.schema.json``.

    Returns
    -------
    str
        :func:`build` as indented JSON with a final newline (keys in the order they are built,
        which reads top-down).
    """
    return json.dumps(build(), indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write :data:`OUT`, or with ``--check`` compare it with what would be written.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``): none, or ``["--check"]``.

    Returns
    -------
    int
        0 written or up to date; 1 ``--check`` found a difference; 2 a usage error.
    """
    args = sys.argv[1:] if argv is None else argv
    text = render()
    if args == ["--check"]:
        return 0 if OUT.exists() and OUT.read_text() == text else 1
    if args:
        print("usage: make_schema.py [--check]", file=sys.stderr)
        return 2
    OUT.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
