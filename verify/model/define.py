"""A model built in Python: the tables of ``model.toml`` as keyword arguments, with expressions as
strings of the model grammar or as sympy expressions (:func:`model_table`; the validated model is
:meth:`verify.model.FlatModel.define` / :func:`verify.model.define_model`).

The keyword arguments mirror the schema of :mod:`verify.model.spec` one to one (``states``,
``flat``, ``u_bar``, ``network_inputs``, ``parameters``, ``definitions``, ``dynamics``, ``maps``,
``workspace``, ``[[inputs]]`` as ``inputs``...), and the result goes through the same validation as
a model file: :func:`verify.model.build_spec` (names, shapes, the grammar, exact numbers) and, by
default, :func:`verify.model.validate_model` (phi_u proven defined on the workspace, the
equilibrium, the sampled flatness check). Numbers are exact: decimal strings, ``"p/q"``, ints,
:class:`~fractions.Fraction`, :class:`~decimal.Decimal` or sympy integers and rationals; a binary
float is refused (``0.1`` is not one tenth), as in a model file.

sympy expressions are printed into the grammar by :func:`sympy_to_grammar` (sympy is imported only
when a sympy object is passed): symbols, integers and rationals, ``+ - * /``, integer powers,
``sqrt`` and the grammar's functions (``sin, cos, tan, asin, acos, atan, exp, log, sec``). Anything
else (``Abs``, ``pi``, floats, fractional powers other than ``1/2``, ``Piecewise``...) is refused
with one line naming it: the certificate must enclose every map rigorously, and the kernel
re-evaluates exactly the grammar. sympy orders the terms of a sum its own way, so the text of a
map printed from sympy may differ from a hand-written one with the same value.

Why there is no ``FlatModel.from_control``: python-control's ``NonlinearIOSystem`` holds its
dynamics as Python callables (``updfcn(t, x, u, params)``, ``outfcn``), and
``control.flatsys.FlatSystem`` its flat maps as callables too (``forward(x, u)`` returning the flag
of the flat output, ``reverse(zflag)`` returning ``x, u``), evaluated at points in floating point.
A certificate needs the maps as expressions that an independent checker can enclose with
rigorous interval arithmetic on whole boxes (phi_u on the workspace, f and g at exact points), and
an opaque callable gives neither the expression nor a guarantee that it means the same thing on a
box as at the sampled points; tracing it (e.g. calling it with sympy symbols) works only for
callables written with sympy-compatible operations, and silently gives a different function for
any that branch on values or call numpy. So the natural bridge is the other way: write the maps
as sympy expressions (the form from which such callables are usually made), pass them here, and
build the python-control system from the same expressions with ``sympy.lambdify``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from decimal import Decimal
from fractions import Fraction
from typing import Any

from verify.errors import InputError
from verify.model.expr import FUNCTIONS, is_valid_name

__all__ = ["is_sympy", "model_table", "sympy_to_grammar"]

#: sympy function classes printed as the grammar's function of the same name (sqrt is a power).
_SYMPY_FUNCTIONS = tuple(f for f in FUNCTIONS if f != "sqrt")


def is_sympy(value: Any) -> bool:
    """Whether ``value`` is a sympy object (tested without importing sympy).

    Parameters
    ----------
    value : object
        Anything.

    Returns
    -------
    bool
    """
    return type(value).__module__.split(".")[0] == "sympy"


def sympy_to_grammar(expr: Any, where: str = "expression") -> str:
    """Print a sympy expression in the model grammar (:mod:`verify.model.expr`).

    Parameters
    ----------
    expr : sympy.Expr
        The expression: symbols, integers, rationals, ``+ - * /``, integer powers, ``sqrt`` and the
        grammar's functions.
    where : str
        The field, the start of every error message.

    Returns
    -------
    str
        A string that :func:`verify.model.parse` reads as an expression with the same value.

    Raises
    ------
    InputError
        An unsupported sympy object (a float, ``pi``, ``Abs``, a fractional power other than 1/2...),
        named in one line.
    """
    import sympy

    def refuse(e: Any, why: str) -> InputError:
        return InputError(f"{where}: {why} (in {sympy.sstr(expr)!r}); the grammar has +, -, *, /, integer powers, "
                          f"sqrt and {', '.join(_SYMPY_FUNCTIONS)} of symbols and exact rationals")

    def wrap(pair: tuple[str, int], prec: int) -> str:
        text, p = pair
        return f"({text})" if p < prec else text

    def rational(q: Any) -> tuple[str, int]:
        p_, d_ = int(q.p), int(q.q)
        text = str(abs(p_)) if d_ == 1 else f"{abs(p_)}/{d_}"
        prec = 4 if d_ == 1 else 2
        return (f"-{wrap((text, prec), 3)}", 2) if p_ < 0 else (text, prec)

    # precedence: 1 sum, 2 product / quotient / negation, 3 power, 4 atom or call
    def pr(e: Any) -> tuple[str, int]:
        if isinstance(e, sympy.Symbol):
            if not is_valid_name(e.name):
                raise refuse(e, f"symbol {e.name!r} is not a valid name of the grammar")
            return e.name, 4
        if isinstance(e, sympy.Rational):  # Integer included
            return rational(e)
        if isinstance(e, sympy.Float):
            raise refuse(e, f"the float {e} is not exact: write sympy.Rational('{e}') or a parameter")
        if e.is_Number or isinstance(e, sympy.NumberSymbol) or e in (sympy.I, sympy.oo, -sympy.oo, sympy.zoo, sympy.nan):
            raise refuse(e, f"{sympy.sstr(e)} is not an exact rational of the grammar (give it as a parameter)")
        if isinstance(e, sympy.Add):
            terms = e.as_ordered_terms()
            out = wrap(pr(terms[0]), 1) if not terms[0].could_extract_minus_sign() else pr(terms[0])[0]
            for t in terms[1:]:
                if t.could_extract_minus_sign():
                    out += " - " + wrap(pr(-t), 2)
                else:
                    out += " + " + wrap(pr(t), 2)
            return out, 1
        if isinstance(e, sympy.Mul):
            coeff, rest = e.as_coeff_Mul()
            if coeff.is_negative:
                return "-" + wrap(pr(-e), 3), 2
            num: list[str] = []
            den: list[str] = []
            if isinstance(coeff, sympy.Rational) and coeff != 1:
                if coeff.p != 1 or coeff.q == 1:
                    num.append(str(int(coeff.p)))
                if coeff.q != 1:
                    den.append(str(int(coeff.q)))
            elif isinstance(coeff, sympy.Float):
                raise refuse(coeff, f"the float {coeff} is not exact: write sympy.Rational('{coeff}') or a parameter")
            for f in sympy.Mul.make_args(rest):
                if isinstance(f, sympy.Pow) and f.exp.is_Rational and f.exp.is_negative:
                    den.append(wrap(pr(sympy.Pow(f.base, -f.exp)), 3))
                else:
                    num.append(wrap(pr(f), 2))
            top = "*".join(num) if num else "1"
            if not den:
                return top, 2
            bottom = den[0] if len(den) == 1 else "(" + "*".join(den) + ")"
            return f"{top}/{bottom}", 2
        if isinstance(e, sympy.Pow):
            b, x = e.base, e.exp
            if x == sympy.Rational(1, 2):
                return f"sqrt({pr(b)[0]})", 4
            if x == sympy.Rational(-1, 2):
                return f"1/sqrt({pr(b)[0]})", 2
            if isinstance(x, sympy.Integer):
                if x < 0:
                    return "1/" + wrap(pr(sympy.Pow(b, -x)), 3), 2
                return f"{wrap(pr(b), 4)}**{int(x)}", 3
            raise refuse(e, f"the power {sympy.sstr(e)} has exponent {sympy.sstr(x)}: only non-negative integer "
                            f"powers, 1/x and sqrt are in the grammar")
        if isinstance(e, sympy.Function) and not isinstance(e, sympy.core.function.AppliedUndef):
            fname = type(e).__name__
            if fname in _SYMPY_FUNCTIONS and len(e.args) == 1:
                return f"{fname}({pr(e.args[0])[0]})", 4
            raise refuse(e, f"unsupported sympy function {fname}")
        raise refuse(e, f"unsupported sympy object {type(e).__name__} {sympy.sstr(e)!r}")

    if not isinstance(expr, sympy.Basic):
        raise InputError(f"{where}: expected a sympy expression, found {type(expr).__name__}")
    return pr(sympy.sympify(expr))[0]


def _expr(value: Any, where: str) -> Any:
    """One expression field: a grammar string as is, a sympy expression printed, an exact number as
    its string; anything else is left for the schema to refuse."""
    if isinstance(value, str):
        return value
    if is_sympy(value):
        return sympy_to_grammar(value, where)
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, Fraction)):
        f = Fraction(value)
        return str(f.numerator) if f.denominator == 1 else f"{f.numerator}/{f.denominator}"
    if isinstance(value, Decimal):
        return str(value)
    if isinstance(value, float):
        raise InputError(f"{where}: the float {value!r} is not exact: give the number as a string ({str(value)!r}) "
                         f"or a Fraction")
    return value


def _number(value: Any, where: str) -> Any:
    """One exact-number field: sympy integers and rationals become Fractions; the rest is the schema's."""
    if is_sympy(value):
        import sympy

        if isinstance(value, sympy.Rational):
            return Fraction(int(value.p), int(value.q))
        raise InputError(f"{where}: expected an exact number, found the sympy object {sympy.sstr(value)!r}")
    return value


def _exprs(value: Any, where: str) -> Any:
    if isinstance(value, (list, tuple)):
        return [_exprs(v, f"{where}[{k}]") for k, v in enumerate(value)]
    if is_sympy(value) and getattr(value, "is_Matrix", False):  # a column or row: a list; else rows
        rows = value.tolist()
        flat = [x for r in rows for x in r] if 1 in (value.rows, value.cols) else rows
        return _exprs(flat, where)
    return _expr(value, where)


def _put(raw: dict[str, Any], key: str, value: Any) -> None:
    if value is not None:
        raw[key] = value


def model_table(
    name: str,
    *,
    states: Sequence[str],
    network_inputs: Sequence[str],
    dynamics: Mapping[str, Any],
    maps: Mapping[str, Any],
    workspace: Mapping[str, Sequence[Any]],
    flat: Sequence[str] | None = None,
    u_bar: Any = None,
    u_scale: Any = None,
    u_e: Any = None,
    input: str | None = None,  # noqa: A002 (the schema's key)
    parameters: Mapping[str, Any] | None = None,
    definitions: Mapping[str, Any] | None = None,
    description: str | None = None,
    network: str | None = None,
    relative_degrees: Sequence[int] | None = None,
    inputs: Sequence[Mapping[str, Any]] | None = None,
    gains: Mapping[str, Mapping[str, Any]] | None = None,
    source: str | None = None,
) -> dict[str, Any]:
    """The raw model table (as ``model.toml`` would parse) of a model given in Python.

    Parameters
    ----------
    name : str
        The system name.
    states : sequence of str
        State names (n of them).
    network_inputs : sequence of str
        Network inputs in order: a subset of z1..zn, then the flat input(s).
    dynamics : mapping
        ``{"f": n expressions, "g": n expressions}`` (n rows of m for m > 1 inputs).
    maps : mapping
        ``{"phi_x": n expressions of z, "phi_x_inv": n expressions of x, "phi_u": one expression of
        z and v}`` (no ``phi_u`` with ``inputs``).
    workspace : mapping
        ``{network input: [lo, hi]}`` (exact numbers, containing 0).
    flat : sequence of str, optional
        Flat coordinates (default ``z1..zn``, the only names allowed).
    u_bar, u_scale, u_e : exact number or expression, optional
        The single-input form's bound (required without ``inputs``), scale (default 1) and
        equilibrium input (default 0).
    input : str, optional
        The physical input's name (default ``"u"``).
    parameters : mapping, optional
        ``name -> exact number``.
    definitions : mapping, optional
        ``name -> expression``.
    description : str, optional
        Free text.
    network : str, optional
        The default network file (meaningful for a model with a folder only).
    relative_degrees : sequence of int, optional
        The flat outputs' relative degrees (required for m > 1 inputs).
    inputs : sequence of mappings, optional
        The ``[[inputs]]`` tables (``name``, ``u_bar``, ``u_scale``, ``u_e``, ``phi_u``, ``network``).
    gains : mapping, optional
        ``[gains.NAME]`` tables (the schema of :func:`verify.gains.load_gain`).
    source : str, optional
        The label that starts error messages (default ``"define_model('NAME')"``).

    Returns
    -------
    dict
        The table, expressions as grammar strings (sympy ones printed), numbers as given (sympy
        rationals as Fractions); :func:`verify.model.build_spec` validates it.

    Raises
    ------
    InputError
        A float where an exact number is expected, an unsupported sympy object.
    """
    S = source if source is not None else f"define_model({name!r})"
    raw: dict[str, Any] = {"name": name}
    _put(raw, "description", description)
    raw["states"] = list(states) if isinstance(states, (list, tuple)) else states
    if flat is None and isinstance(states, (list, tuple)):
        flat = [f"z{i}" for i in range(1, len(states) + 1)]
    _put(raw, "flat", list(flat) if isinstance(flat, (list, tuple)) else flat)
    _put(raw, "input", input)
    _put(raw, "u_bar", None if u_bar is None else _number(u_bar, f"{S}: u_bar"))
    _put(raw, "u_scale", None if u_scale is None else _number(u_scale, f"{S}: u_scale"))
    _put(raw, "u_e", None if u_e is None else _expr(u_e, f"{S}: u_e"))
    raw["network_inputs"] = list(network_inputs) if isinstance(network_inputs, (list, tuple)) else network_inputs
    _put(raw, "network", network)
    _put(raw, "relative_degrees", list(relative_degrees) if isinstance(relative_degrees, (list, tuple)) else relative_degrees)
    if parameters is not None:
        if not isinstance(parameters, Mapping):
            raise InputError(f"{S}: parameters: expected a mapping name -> exact number, found {type(parameters).__name__}")
        raw["parameters"] = {str(k): _number(v, f"{S}: parameters.{k}") for k, v in parameters.items()}
    if definitions is not None:
        if not isinstance(definitions, Mapping):
            raise InputError(f"{S}: definitions: expected a mapping name -> expression, found {type(definitions).__name__}")
        raw["definitions"] = {str(k): _expr(v, f"{S}: definitions.{k}") for k, v in definitions.items()}
    for key, table in (("dynamics", dynamics), ("maps", maps)):
        if not isinstance(table, Mapping):
            raise InputError(f"{S}: {key}: expected a mapping, found {type(table).__name__}")
        raw[key] = {str(k): _exprs(v, f"{S}: {key}.{k}") for k, v in table.items()}
    if not isinstance(workspace, Mapping):
        raise InputError(f"{S}: workspace: expected a mapping network input -> [lo, hi], found {type(workspace).__name__}")
    raw["workspace"] = {str(k): ([_number(x, f"{S}: workspace.{k}") for x in v] if isinstance(v, (list, tuple)) else v)
                        for k, v in workspace.items()}
    if inputs is not None:
        if not isinstance(inputs, (list, tuple)):
            raise InputError(f"{S}: inputs: expected a list of tables, found {type(inputs).__name__}")
        tables = []
        for j, tab in enumerate(inputs):
            if not isinstance(tab, Mapping):
                raise InputError(f"{S}: inputs[{j}]: expected a mapping, found {type(tab).__name__}")
            t = dict(tab)
            for k in ("u_bar", "u_scale"):
                if k in t:
                    t[k] = _number(t[k], f"{S}: inputs[{j}].{k}")
            for k in ("u_e", "phi_u"):
                if k in t:
                    t[k] = _expr(t[k], f"{S}: inputs[{j}].{k}")
            tables.append(t)
        raw["inputs"] = tables
    if gains is not None:
        raw["gains"] = dict(gains)
    return raw
