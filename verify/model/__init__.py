"""Flat-system models: the expression grammar, its evaluators, model files and :class:`FlatModel`.

From a model folder (``models/<name>/model.toml``: the plant x' = f(x) + g(x) u, the flat maps
phi_x, phi_x_inv, phi_u, the input bound and the workspace), this stage builds a validated
:class:`FlatModel` (flatness checked at load, phi_u proven defined on the workspace) whose maps
evaluate in floats, intervals (``arb``) and torch.

Modules: :mod:`~verify.model.expr` (grammar, tree, printing, differentiation),
:mod:`~verify.model.interval` (pure interval functions on ``arb``), :mod:`~verify.model.evaluate`
(numpy / interval / torch evaluators), :mod:`~verify.model.spec` (model-file schema),
:mod:`~verify.model.domain` (proof that phi_u is defined on a box), :mod:`~verify.model.model`
(:class:`FlatModel`, :func:`load_model`, :func:`define_model`), :mod:`~verify.model.define` (a model
given in Python: the tables as keyword arguments, sympy expressions printed into the grammar).
"""

from verify.model.domain import check_defined_on, check_expr_defined_on
from verify.model.evaluate import ExprDomainError, eval_interval, eval_numpy, eval_torch
from verify.model.expr import Expr, diff, free_vars, parse, substitute, to_string
from verify.model.interval import Interval
from verify.model.model import (
    FlatModel,
    block_brunovsky,
    brunovsky,
    define_model,
    flatness_residual,
    load_model,
    shipped_models,
    validate_model,
)
from verify.model.spec import InputSpec, ModelSpec, build_spec, flat_input_names

__all__ = [
    "Expr",
    "ExprDomainError",
    "FlatModel",
    "Interval",
    "InputSpec",
    "ModelSpec",
    "block_brunovsky",
    "brunovsky",
    "build_spec",
    "check_defined_on",
    "check_expr_defined_on",
    "define_model",
    "diff",
    "eval_interval",
    "eval_numpy",
    "eval_torch",
    "flatness_residual",
    "flat_input_names",
    "free_vars",
    "load_model",
    "parse",
    "shipped_models",
    "substitute",
    "to_string",
    "validate_model",
]
