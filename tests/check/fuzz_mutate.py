"""Mutations of certificates for the fuzzer: a hypothesis strategy that draws a path into the JSON
and an operator, applies it to a copy of a genuine certificate (one to four times) and returns the
mutated certificate with a readable log of what was done.

Operators
---------
numbers (JSON numbers and decimal / ``"p/q"`` strings): +-1 ulp of the double, +-0.1 %, +-1 %,
+-50 %, negated, zeroed, +-1, a small integer, huge (1e300, max double, "1e400", raw ``1e400``,
"1e99999999"), tiny (5e-324, 1e-300, "1e-400"), the same value respelled (JSON number <-> decimal
string <-> ``"p/q"`` <-> exponent form);
strings: swapped with another string of the certificate, emptied; expressions (phi_u, f, g, maps,
definitions): a literal nudged (ulp or percent), two names swapped, an operator or function
replaced, a term added (``+ 1e-9*x``, ``+ 0*x``), a factor added;
lists: an element dropped, duplicated, two swapped, a copy appended, reversed, truncated, emptied;
objects: a key deleted, added (fresh or a name used elsewhere), renamed, two values swapped;
any node: its type changed (number, string, list, object, null, boolean);
semantic: status switched, inclusion-tree multipliers scaled / zeroed / one entry changed, a full
leaf turned into a partial one, a split neuron changed, an epsilon-tree split flipped, a subtree
duplicated, the level set to level_upper.value or to "0" with a one-leaf all-zero inclusion tree.

Raw numbers that Python's json cannot write (``1e400``) are carried as :class:`Raw` tokens and
spliced into the text by :func:`to_text`.
"""

from __future__ import annotations

import copy
import json
import math
import re
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from hypothesis import strategies as st

Path = tuple[Any, ...]


class Raw:
    """A JSON number written verbatim (one Python's json would refuse or round)."""

    def __init__(self, text: str) -> None:
        self.text = text

    def __repr__(self) -> str:
        return f"Raw({self.text})"

    def __deepcopy__(self, memo: Any) -> Raw:
        return self


def to_text(cert: Any) -> str:
    """The certificate as JSON text, :class:`Raw` numbers spliced in verbatim."""
    raws: list[str] = []

    def enc(x: Any) -> Any:
        if isinstance(x, Raw):
            raws.append(x.text)
            return f"\u0000RAW{len(raws) - 1}\u0000"
        if isinstance(x, dict):
            return {k: enc(v) for k, v in x.items()}
        if isinstance(x, list):
            return [enc(v) for v in x]
        return x

    text = json.dumps(enc(cert), allow_nan=True)
    for i, r in enumerate(raws):
        text = text.replace(json.dumps(f"\u0000RAW{i}\u0000"), r)
    return text


@dataclass
class Mutated:
    name: str
    cert: Any
    log: list[str] = field(default_factory=list)

    @property
    def text(self) -> str:
        return to_text(self.cert)

    def __repr__(self) -> str:  # what hypothesis prints for a falsifying example
        return f"Mutated({self.name!r}, [{'; '.join(self.log)}])"


# ------------------------------------------------------------------ paths ------------------------
def get(obj: Any, path: Path) -> Any:
    for p in path:
        obj = obj[p]
    return obj


def put(obj: Any, path: Path, value: Any) -> Any:
    if not path:
        return value
    get(obj, path[:-1])[path[-1]] = value
    return obj


def paths(obj: Any, prefix: Path = ()) -> list[Path]:
    """Every node under ``prefix`` (itself included), in a deterministic order."""
    out: list[Path] = []
    stack = [prefix]
    try:
        root = get(obj, prefix)
    except (KeyError, IndexError, TypeError):
        return []
    del root
    while stack:
        p = stack.pop()
        out.append(p)
        node = get(obj, p)
        if isinstance(node, dict):
            stack.extend(p + (k,) for k in reversed(list(node)))
        elif isinstance(node, list):
            stack.extend(p + (i,) for i in reversed(range(len(node))))
    return out


def fmt_path(path: Path) -> str:
    s = ""
    for p in path:
        s += f"[{p}]" if isinstance(p, int) else (f".{p}" if s else str(p))
    return s or "<root>"


#: Where mutations land (a path prefix) and how often: the fields the claim depends on get most.
REGIONS: tuple[tuple[tuple[Any, ...], int], ...] = (
    (("level",), 4), (("epsilon",), 4), (("kappa",), 2), (("u_bar",), 2), (("u_scale",), 2),
    (("status",), 2), (("K",), 3), (("P",), 3), (("A",), 1), (("B",), 1),
    (("workspace",), 3), (("network",), 4), (("epsilon_lower",), 2), (("level_upper",), 3),
    (("proof", "epsilon_tree"), 3), (("proof", "inclusion_tree"), 5), (("proof", "direct_tree"), 3),
    (("proof", "direct_root"), 2), (("proof",), 1), (("counterexample",), 3),
    (("system", "maps"), 3), (("system", "dynamics"), 3), (("system", "parameters"), 2),
    (("system", "definitions"), 1), (("system",), 3), (("format",), 1), (("model",), 1),
    (("method",), 1), (("summary",), 1), ((), 2),
)
_REGION_LIST = [r for r, w in REGIONS for _ in range(w)]

#: Key names tried when adding or renaming keys (fresh ones and names with a meaning elsewhere).
KEY_POOL = ("fuzz", "level", "epsilon", "value", "point", "y", "y+", "y-", "split", "kind", "method",
            "counterexample", "summary", "format", "u_bar", "lower", "upper", "status", "gain", "tools")


# ------------------------------------------------------------------ numbers ----------------------
_NUM = re.compile(r"\s*[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d{1,4})?\s*\Z|\s*[+-]?\d+/\d+\s*\Z")


def as_fraction(x: Any) -> Fraction | None:
    """The exact value of a JSON number or a number string (None otherwise)."""
    if isinstance(x, bool) or x is None:
        return None
    if isinstance(x, int):
        return Fraction(x)
    if isinstance(x, float):
        return Fraction(repr(x)) if math.isfinite(x) else None
    if isinstance(x, str) and _NUM.match(x) and len(x) < 200:
        try:
            return Fraction(x.strip())
        except (ValueError, ZeroDivisionError):
            return None
    return None


def spell(q: Fraction, like: Any) -> Any:
    """``q`` in the spelling of ``like``: a JSON float, an int, or a string (decimal if exact, else p/q)."""
    if isinstance(like, bool):
        return like
    if isinstance(like, int) and q.denominator == 1:
        return int(q)
    if isinstance(like, (int, float)):
        f = _float(q)
        return f if math.isfinite(f) else Raw(_decimal(q) or str(f))
    return _decimal(q) or f"{q.numerator}/{q.denominator}"


def _float(q: Fraction) -> float:
    try:
        return float(q)
    except OverflowError:
        return math.inf if q > 0 else -math.inf


def _decimal(q: Fraction) -> str | None:
    """The exact decimal spelling of q when it has one of reasonable length."""
    d = q.denominator
    twos = fives = 0
    while d % 2 == 0:
        d //= 2
        twos += 1
    while d % 5 == 0:
        d //= 5
        fives += 1
    if d != 1:
        return None
    k = max(twos, fives)
    if k > 400:
        return None
    digits = abs(q.numerator) * 10**k // q.denominator
    s = str(digits).rjust(k + 1, "0")
    out = (s[:-k] + "." + s[-k:]).rstrip("0").rstrip(".") if k else s
    return ("-" if q < 0 else "") + out


def _ulp(x: Any, up: bool) -> Any:
    q = as_fraction(x)
    assert q is not None
    f = _float(q)
    if not math.isfinite(f):
        return x
    g = math.nextafter(f, math.inf if up else -math.inf)
    return g if isinstance(x, (int, float)) and not isinstance(x, bool) else repr(g)


NUMBER_OPS = ("ulp+", "ulp-", "pct+0.1", "pct-0.1", "pct+1", "pct-1", "pct+50", "pct-50", "negate", "zero",
              "plus1", "minus1", "small_int", "huge", "tiny", "respell")
HUGE = (1e300, 1.7976931348623157e308, "1e400", Raw("1e400"), "1e99999999", Raw("-1e99999999"), "1" + "0" * 500)
TINY = (5e-324, 1e-300, "1e-400", Raw("1e-400"), "-1e-300")


def number_op(draw: st.DrawFn, x: Any) -> tuple[Any, str]:
    q = as_fraction(x)
    assert q is not None
    op = draw(st.sampled_from(NUMBER_OPS))
    if op in ("ulp+", "ulp-"):
        return _ulp(x, op == "ulp+"), op
    if op.startswith("pct"):
        p = Fraction(op[4:])
        sign = 1 if op[3] == "+" else -1
        return spell(q * (1 + sign * p / 100), x), op
    if op == "negate":
        return spell(-q, x), op
    if op == "zero":
        return spell(Fraction(0), x), op
    if op == "plus1":
        return spell(q + 1, x), op
    if op == "minus1":
        return spell(q - 1, x), op
    if op == "small_int":
        k = draw(st.sampled_from([-2, -1, 0, 1, 2, 3, 5]))
        return spell(Fraction(k), x), f"{op}({k})"
    if op == "huge":
        v = draw(st.sampled_from(HUGE))
        return v, f"huge({v!r})"
    if op == "tiny":
        v = draw(st.sampled_from(TINY))
        return v, f"tiny({v!r})"
    # respell: the same exact value, another spelling
    form = draw(st.sampled_from(["json", "decimal", "ratio", "exponent", "plus"]))
    dec = _decimal(q)
    if form == "json" and dec is not None and len(dec) < 60:
        return Raw(dec), f"respell({form})"
    if form == "decimal" and dec is not None:
        return dec, f"respell({form})"
    if form == "exponent" and dec is not None:
        return f"{dec}e0", f"respell({form})"
    if form == "plus" and dec is not None and q >= 0:
        return f"+{dec}", f"respell({form})"
    return f"{q.numerator * 3}/{q.denominator * 3}", "respell(ratio)"


# ------------------------------------------------------------------ expressions ------------------
_FUNCS = ("sin", "cos", "tan", "asin", "acos", "atan", "sqrt", "exp", "log", "sec")
_LITERAL = re.compile(r"(?<![\w.])(\d+\.\d*|\d+)(?![\w.])")
_NAME = re.compile(r"[A-Za-z_]\w*")


def looks_like_expression(s: str) -> bool:
    return bool(re.search(r"[A-Za-z_]", s)) and len(s) < 500 and not s.startswith("flatcert")


def expression_op(draw: st.DrawFn, s: str) -> tuple[str, str]:
    ops = ["literal", "swap_names", "operator", "function", "add_term", "add_zero_term", "factor", "negate"]
    op = draw(st.sampled_from(ops))
    names = sorted({m.group(0) for m in _NAME.finditer(s)} - set(_FUNCS))
    lits = list(_LITERAL.finditer(s))
    if op == "literal" and lits:
        m = lits[draw(st.integers(0, len(lits) - 1))]
        q = Fraction(m.group(0))
        how = draw(st.sampled_from(["ulp+", "pct+1", "pct-50", "zero", "plus1"]))
        if how == "ulp+":
            new = repr(math.nextafter(float(q), math.inf))
        elif how == "pct+1":
            new = _decimal(q * Fraction(101, 100)) or str(float(q) * 1.01)
        elif how == "pct-50":
            new = _decimal(q / 2) or str(float(q) / 2)
        elif how == "zero":
            new = "0"
        else:
            new = _decimal(q + 1) or str(q + 1)
        return s[:m.start()] + new + s[m.end():], f"expr_literal({m.group(0)}->{new})"
    if op == "swap_names" and len(names) >= 2:
        a, b = draw(st.sampled_from([(x, y) for x in names for y in names if x < y]))
        t = re.sub(rf"\b{re.escape(a)}\b", "\u0001", s)
        t = re.sub(rf"\b{re.escape(b)}\b", a, t)
        return t.replace("\u0001", b), f"expr_swap({a},{b})"
    if op == "operator":
        found = [(m.start(), m.group(0)) for m in re.finditer(r"(?<=[\w)\s])[-+*/](?=[\s\w(])", s)]
        if found:
            i, o = found[draw(st.integers(0, len(found) - 1))]
            new = draw(st.sampled_from([x for x in "+-*/" if x != o]))
            return s[:i] + new + s[i + 1:], f"expr_operator({o}->{new})"
    if op == "function":
        fs = [m for m in re.finditer(r"\b(" + "|".join(_FUNCS) + r")\(", s)]
        if fs:
            m = fs[draw(st.integers(0, len(fs) - 1))]
            new = draw(st.sampled_from([f for f in _FUNCS if f != m.group(1)]))
            return s[:m.start()] + new + s[m.end() - 1:], f"expr_function({m.group(1)}->{new})"
    if op in ("add_term", "add_zero_term", "factor") and names:
        nm = draw(st.sampled_from(names))
        if op == "add_term":
            c = draw(st.sampled_from(["1e-9", "0.001", "1"]))
            return f"{s} + {c}*{nm}", f"expr_add_term({c}*{nm})"
        if op == "add_zero_term":
            return f"{s} + 0*{nm}", f"expr_add_zero_term(0*{nm})"
        c = draw(st.sampled_from(["1.0000001", "2", "0"]))
        return f"({s})*{c}", f"expr_factor({c})"
    return f"-({s})", "expr_negate"


# ------------------------------------------------------------------ the strategy -----------------
TYPE_VALUES = (0, 1.5, -1, "0", "x", "", [], {}, None, True, False)


@st.composite
def mutation_step(draw: st.DrawFn, m: Mutated) -> None:
    """Apply one mutation to ``m.cert`` in place (or to the root) and log it."""
    kind = draw(st.sampled_from(["generic"] * 5 + ["semantic"]))
    if kind == "semantic" and _semantic(draw, m):
        return
    region = draw(st.sampled_from(_REGION_LIST))
    ps = paths(m.cert, tuple(region))
    if not ps:
        ps = paths(m.cert, ())
    path = ps[draw(st.integers(0, len(ps) - 1))]
    node = get(m.cert, path)
    where = fmt_path(path)
    choices = ["type"]
    q = as_fraction(node)
    if q is not None:
        choices += ["number"] * 6
    elif isinstance(node, str):
        choices += ["string"] * 3 + (["expression"] * 4 if looks_like_expression(node) else [])
    elif isinstance(node, list):
        choices += ["list"] * 4
    elif isinstance(node, dict):
        choices += ["dict"] * 4
    what = draw(st.sampled_from(choices))
    if what == "number":
        new, op = number_op(draw, node)
        m.cert = put(m.cert, path, new)
        m.log.append(f"{where}: {op} {node!r} -> {new!r}")
    elif what == "string":
        pool = sorted({s for s in _strings(m.cert) if s != node})
        if pool and draw(st.booleans()):
            new = draw(st.sampled_from(pool))
        else:
            new = draw(st.sampled_from(["", " " + node, node.upper(), node + "x"]))
        m.cert = put(m.cert, path, new)
        m.log.append(f"{where}: string {node!r} -> {new!r}")
    elif what == "expression":
        new, op = expression_op(draw, node)
        m.cert = put(m.cert, path, new)
        m.log.append(f"{where}: {op}: {node!r} -> {new!r}")
    elif what == "list":
        _list_op(draw, m, path, node, where)
    elif what == "dict":
        _dict_op(draw, m, path, node, where)
    else:
        choice = draw(st.sampled_from(["number", "string", "str(value)", "list", "wrap", "dict", "wrapdict", "null", "bool"]))
        if choice == "number":
            new = draw(st.sampled_from([0, 1.5, -1, 1e-3]))
        elif choice == "string":
            new = draw(st.sampled_from(["0", "x", "", "verified", "nan", "inf", "1/0"]))
        elif choice == "str(value)":
            new = to_text(node) if not isinstance(node, str) else node
        elif choice == "list":
            new = []
        elif choice == "wrap":
            new = [copy.deepcopy(node)]
        elif choice == "dict":
            new = {}
        elif choice == "wrapdict":
            new = {"value": copy.deepcopy(node)}
        elif choice == "null":
            new = None
        else:
            new = draw(st.booleans())
        m.cert = put(m.cert, path, new)
        m.log.append(f"{where}: type {type(node).__name__} -> {_short(new)}")


def _short(x: Any) -> str:
    r = repr(x)
    return r if len(r) <= 60 else r[:57] + "..."


def _strings(obj: Any) -> list[str]:
    out = []
    stack = [obj]
    while stack:
        x = stack.pop()
        if isinstance(x, str):
            out.append(x)
        elif isinstance(x, dict):
            out.extend(k for k in x if isinstance(k, str))
            stack.extend(x.values())
        elif isinstance(x, list):
            stack.extend(x)
    return out


def _list_op(draw: st.DrawFn, m: Mutated, path: Path, node: list[Any], where: str) -> None:
    n = len(node)
    ops = ["append_copy", "append_value", "clear"] + (["drop", "dup", "swap", "reverse", "truncate"] if n else [])
    op = draw(st.sampled_from(ops))
    new = list(node)
    if op == "drop":
        i = draw(st.integers(0, n - 1))
        del new[i]
        op += f"[{i}]"
    elif op == "dup":
        i = draw(st.integers(0, n - 1))
        new.insert(i, copy.deepcopy(node[i]))
        op += f"[{i}]"
    elif op == "swap":
        i, j = draw(st.integers(0, n - 1)), draw(st.integers(0, n - 1))
        new[i], new[j] = new[j], new[i]
        op += f"[{i},{j}]"
    elif op == "reverse":
        new.reverse()
    elif op == "truncate":
        k = draw(st.integers(0, n - 1))
        new = new[:k]
        op += f"({k})"
    elif op == "append_copy":
        new.append(copy.deepcopy(node[draw(st.integers(0, n - 1))]) if n else 0)
    elif op == "append_value":
        v = draw(st.sampled_from([0, -1, 1, "0", None, [], {}]))
        new.append(v)
        op += f"({v!r})"
    else:
        new = []
    m.cert = put(m.cert, path, new)
    m.log.append(f"{where}: list {op} (len {n} -> {len(new)})")


def _dict_op(draw: st.DrawFn, m: Mutated, path: Path, node: dict[str, Any], where: str) -> None:
    keys = list(node)
    ops = ["add"] + (["delete", "rename", "swap_values"] if keys else [])
    op = draw(st.sampled_from(ops))
    new = dict(node)
    if op == "delete":
        k = draw(st.sampled_from(keys))
        del new[k]
        desc = f"delete {k!r}"
    elif op == "add":
        k = draw(st.sampled_from(KEY_POOL))
        v = draw(st.sampled_from([0, "0", None, [], {}, "verified", True]))
        if k in new:
            k = k + "_extra"
        new[k] = v
        desc = f"add {k!r}: {v!r}"
    elif op == "rename":
        k = draw(st.sampled_from(keys))
        to = draw(st.sampled_from([x for x in (*keys, *KEY_POOL, k + "_") if x != k]))
        v = new.pop(k)
        new[to] = v
        desc = f"rename {k!r} -> {to!r}"
    else:
        a, b = draw(st.sampled_from(keys)), draw(st.sampled_from(keys))
        new[a], new[b] = new[b], new[a]
        desc = f"swap values of {a!r} and {b!r}"
    m.cert = put(m.cert, path, new)
    m.log.append(f"{where}: dict {desc}")


def _semantic(draw: st.DrawFn, m: Mutated) -> bool:
    c = m.cert
    if not isinstance(c, dict):
        return False
    proof = c.get("proof") if isinstance(c.get("proof"), dict) else {}
    itree = proof.get("inclusion_tree") if isinstance(proof.get("inclusion_tree"), list) else None
    etree = proof.get("epsilon_tree") if isinstance(proof.get("epsilon_tree"), list) else None
    dtree = proof.get("direct_tree") if isinstance(proof.get("direct_tree"), list) else None
    ops = ["status"]
    leaves = [i for i, nd in enumerate(itree or []) if isinstance(nd, dict) and any(k in nd for k in ("y", "y+", "y-"))]
    splits = [i for i, nd in enumerate(itree or []) if isinstance(nd, dict) and isinstance(nd.get("split"), list)]
    if leaves:
        ops += ["mult_scale", "mult_zero_all", "mult_entry", "full_to_partial"]
    if splits:
        ops += ["split_neuron"]
    if etree:
        ops += ["tree_flip"]
    if etree or dtree:
        ops += ["subtree_dup"]
    lu = c.get("level_upper")
    if isinstance(lu, dict) and "value" in lu:
        ops += ["level_to_upper"]
    if itree is not None and isinstance(c.get("workspace"), dict) and isinstance(c["workspace"].get("lower"), list):
        ops += ["level_zero_allzero"]
    op = draw(st.sampled_from(ops))
    if op == "status":
        new = draw(st.sampled_from([x for x in ("verified", "refuted", "inconclusive", "Verified", None, 1) if x != c.get("status")]))
        m.log.append(f"status: {c.get('status')!r} -> {new!r}")
        c["status"] = new
    elif op in ("mult_scale", "mult_entry", "full_to_partial"):
        i = draw(st.sampled_from(leaves))
        nd = itree[i]
        key = draw(st.sampled_from(sorted(k for k in ("y", "y+", "y-") if k in nd)))
        ys = nd[key]
        if not isinstance(ys, list):
            return False
        if op == "mult_scale":
            f = draw(st.sampled_from([0, 0.5, 0.999, 1.001, 2, 1e6]))
            nd[key] = [v * f if isinstance(v, (int, float)) and not isinstance(v, bool) else v for v in ys]
            m.log.append(f"proof.inclusion_tree[{i}].{key}: multipliers scaled by {f}")
        elif op == "mult_entry" and ys:
            j = draw(st.integers(0, len(ys) - 1))
            v = draw(st.sampled_from([0.0, 1.0, 1e3, -1e-12, 1e-300]))
            m.log.append(f"proof.inclusion_tree[{i}].{key}[{j}]: {ys[j]!r} -> {v!r}")
            ys[j] = v
        else:
            nd.clear()
            nd["y"] = ys
            m.log.append(f"proof.inclusion_tree[{i}]: leaf replaced by a partial leaf with {key}")
    elif op == "mult_zero_all":
        for nd in itree:
            if isinstance(nd, dict):
                for k in ("y", "y+", "y-"):
                    if isinstance(nd.get(k), list):
                        nd[k] = [0.0] * len(nd[k])
        m.log.append("proof.inclusion_tree: every multiplier zeroed")
    elif op == "split_neuron":
        i = draw(st.sampled_from(splits))
        sp = itree[i]["split"]
        new = [sp[0], (sp[1] + draw(st.sampled_from([1, -1, 2]))) if isinstance(sp[1], int) else 0] if len(sp) == 2 else [0, 0]
        if draw(st.booleans()) and isinstance(sp[0], int):
            new = [sp[0] + 1, sp[1]] if len(sp) == 2 else new
        m.log.append(f"proof.inclusion_tree[{i}].split: {sp} -> {new}")
        itree[i]["split"] = new
    elif op == "tree_flip":
        i = draw(st.integers(0, len(etree) - 1))
        old = etree[i]
        new = 0 if old == -1 else draw(st.sampled_from([-1, (old + 1) if isinstance(old, int) else 0]))
        etree[i] = new
        m.log.append(f"proof.epsilon_tree[{i}]: {old!r} -> {new!r}")
    elif op == "subtree_dup":
        tree = etree if etree is not None else dtree
        name = "epsilon_tree" if etree is not None else "direct_tree"
        i = draw(st.integers(0, len(tree) - 1))
        j = _subtree_end(tree, i)
        tree[j:j] = copy.deepcopy(tree[i:j])
        m.log.append(f"proof.{name}[{i}:{j}]: subtree duplicated after itself")
    elif op == "level_to_upper":
        m.log.append(f"level: {c.get('level')!r} -> level_upper.value {lu['value']!r}")
        c["level"] = lu["value"]
    else:  # level_zero_allzero: issue 9 item 1's shape
        d = len(c["workspace"]["lower"])
        c["level"] = "0"
        c["level_upper"] = None
        proof["inclusion_tree"] = [{"y": [0.0] * (2 * d)}]
        m.log.append("level: '0', level_upper: null, inclusion_tree: one leaf with all-zero multipliers")
    return True


def _subtree_end(tree: list[Any], i: int) -> int:
    """End (exclusive) of the pre-order subtree starting at ``i`` (a split has two children)."""
    need, j = 1, i
    while need and j < len(tree):
        t = tree[j]
        need += 1 if (isinstance(t, int) and not isinstance(t, bool) and t >= 0) else -1
        j += 1
    return j


@st.composite
def mutated(draw: st.DrawFn, name: str, cert: dict[str, Any]) -> Mutated:
    """One to four mutations of a copy of ``cert``."""
    m = Mutated(name, copy.deepcopy(cert))
    count = draw(st.sampled_from([1, 1, 1, 1, 1, 2, 2, 3, 4]))
    for _ in range(count):
        draw(mutation_step(m))
    return m
