"""The model's named gains: ``models/<name>/gains.toml`` read, built and validated exactly
(:func:`load_gain`; the schema is in its docstring)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from decimal import Decimal
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from verify.errors import IllPosedError, InputError, check_shape
from verify.gains.design import lmi_gain, lqr_gain, lyapunov_gain, mpc_gain
from verify.gains.dynamics import exact_dynamics
from verify.gains.gain import Gain
from verify.gains.numbers import exact_gain_matrix, exact_matrix, exact_value, exact_vector
from verify.gains.validate import validate_gain
from verify.numeric import tolerances as tol
from verify.numeric.exact import exact_string
from verify.numeric.linalg import Mat, Vec, matmul, transpose

if TYPE_CHECKING:  # pragma: no cover
    from verify.model import FlatModel

__all__ = ["default_gain_name", "gain_from_spec", "list_gains", "load_gain", "load_model_and_gain", "model_gain"]


_COMMON_KEYS = {"kind", "source", "notes", "digits"}


_SPEC_KEYS: dict[str, set[str]] = {
    "preset": {"P", "K", "kappa"},
    "lmi": {"kappa", "objective", "scale"},
    "lqr": {"Q", "R", "kappa"},
    "lyapunov": {"K", "M", "kappa"},
    "mpc": {"Q", "R", "delta", "kappa", "reference_K", "reference_P"},
}


_REQUIRED: dict[str, set[str]] = {
    "preset": {"P", "kappa"}, "lmi": {"kappa"}, "lqr": {"Q", "R"}, "lyapunov": {"K"},
    "mpc": {"Q", "R"},
}


def _preset(spec: Mapping[str, Any], name: str, A: Any, B: Any, digits: int) -> Gain:
    _, Bq = exact_dynamics(A, B)
    m = len(Bq[0])
    P = exact_matrix(spec["P"], f"gain '{name}': P")
    K: Vec | Mat
    if "K" in spec:
        K = (exact_vector(spec["K"], f"gain '{name}': K") if m == 1
             else exact_gain_matrix(spec["K"], m, len(Bq), f"gain '{name}': K"))
        how = "K as given"
    else:
        if len(P) != len(Bq) or m > 1:
            check_shape(f"gain '{name}': P", (len(P), len(P[0])), (len(Bq), len(Bq)))
        BtP = matmul(transpose(Bq), P)
        K = tuple(-x for x in BtP[0]) if m == 1 else tuple(tuple(-x for x in r) for r in BtP)
        how = "K = -B'P computed exactly from P (eq:gainPara)"
    return Gain(name=name, kind="preset", K_exact=K, P_exact=P,
                kappa_exact=exact_value(spec["kappa"], f"gain '{name}': kappa"),
                objective="explicit preset", notes=(how,))


def _input_count(B: Any) -> int:
    """The number of columns of B (1 for a vector or anything malformed: the builders report it)."""
    try:
        shape = np.shape(B.tolist() if isinstance(B, np.ndarray) else B)
    except (TypeError, ValueError):
        return 1
    return shape[1] if len(shape) == 2 and shape[1] > 1 else 1


_BUILDERS: dict[str, Callable[[Mapping[str, Any], str, Any, Any, int], Gain]] = {
    "preset": _preset,
    "lmi": lambda s, nm, A, B, d: lmi_gain(A, B, s["kappa"], objective=s.get("objective", "max_logdet"),
                                          scale=s.get("scale", 1), digits=d, name=nm),
    "lqr": lambda s, nm, A, B, d: lqr_gain(A, B, s["Q"], s["R"], kappa=s.get("kappa"), digits=d,
                                          name=nm),
    "lyapunov": lambda s, nm, A, B, d: lyapunov_gain(A, B, s["K"], M=s.get("M", 1),
                                                    kappa=s.get("kappa"), digits=d, name=nm),
    "mpc": lambda s, nm, A, B, d: mpc_gain(A, B, s["Q"], s["R"], delta=s.get("delta", tol.MPC_DELTA),
                                          kappa=s.get("kappa"), digits=d,
                                          reference_K=s.get("reference_K"),
                                          reference_P=s.get("reference_P"), name=nm),
}


def _jsonable(x: Any) -> Any:
    if isinstance(x, Decimal):
        return exact_string(Fraction(x))
    if isinstance(x, (list, tuple)):
        return [_jsonable(e) for e in x]
    if isinstance(x, Mapping):
        return {k: _jsonable(v) for k, v in x.items()}
    return x


def gain_from_spec(spec: Mapping[str, Any], name: str, A: Any, B: Any) -> Gain:
    """Build and exactly validate one preset from its table (see :func:`load_gain` for the schema).

    Raises
    ------
    InputError
        Unknown kind or keys, missing keys, malformed numbers.
    IllPosedError
        The gain fails exact validation.
    """
    if not isinstance(spec, Mapping):
        raise InputError(f"gain '{name}': expected a table, found {type(spec).__name__}")
    kind = spec.get("kind")
    if kind not in _SPEC_KEYS:
        raise InputError(f"gain '{name}': kind: expected one of {', '.join(_SPEC_KEYS)}, "
                         f"found {kind!r}")
    allowed = _COMMON_KEYS | _SPEC_KEYS[kind]
    unknown = set(spec) - allowed
    if unknown:
        raise InputError(f"gain '{name}': unknown keys {sorted(unknown)} for kind {kind!r} "
                         f"(allowed: {sorted(allowed)})")
    missing = _REQUIRED[kind] - set(spec)
    if missing:
        raise InputError(f"gain '{name}': missing keys {sorted(missing)} for kind {kind!r}")
    digits = spec.get("digits", tol.GAIN_DIGITS)
    if isinstance(digits, bool) or not isinstance(digits, int) or digits < 1:
        raise InputError(f"gain '{name}': digits: expected a positive integer, found {digits!r}")
    try:
        g = _BUILDERS[kind](spec, name, A, B, digits)
    except (InputError, IllPosedError) as e:
        # multi-input recipes: the builders' own messages ("K: expected 2 rows of 4 numbers, ...",
        # "R: expected a symmetric positive definite matrix") get the preset's name; single-input
        # messages stay as they always were
        if _input_count(B) == 1 or str(e).startswith("gain '"):
            raise
        raise type(e)(f"gain '{name}': {e}") from None
    validate_gain(A, B, g)  # builders validate already; presets are validated here
    extra = tuple(str(s) for s in ([spec["notes"]] if isinstance(spec.get("notes"), str)
                                   else spec.get("notes", ())))
    params = {**g.params, "recipe": _jsonable({k: v for k, v in spec.items() if k != "notes"})}
    return Gain(name=g.name, kind=g.kind, K_exact=g.K_exact, P_exact=g.P_exact,
                kappa_exact=g.kappa_exact, objective=g.objective, notes=g.notes + extra,
                params=params, stage_cost=g.stage_cost)


def _read_gains_file(folder: Path | str) -> tuple[Path, str | None, dict[str, Any]]:
    from verify.model.spec import read_toml

    path = Path(folder) / "gains.toml"
    if not path.exists():
        raise InputError(f"{path}: no gains file")
    data = read_toml(path, str(path))  # one-line InputError for a directory, bad UTF-8, bad TOML...
    unknown = set(data) - {"default", "gains"}
    if unknown:
        raise InputError(f"{path}: unknown top-level keys {sorted(unknown)} (allowed: default, gains)")
    gains = data.get("gains", {})
    if not isinstance(gains, dict) or not gains:
        raise InputError(f"{path}: gains: expected a non-empty table of presets")
    default = data.get("default")
    if default is not None and default not in gains:
        raise InputError(f"{path}: default: {default!r} is not a preset (available: "
                         f"{', '.join(gains)})")
    return path, default, gains


def list_gains(folder: Path | str) -> list[str]:
    """Names of the presets in ``folder/gains.toml``, in file order."""
    return list(_read_gains_file(folder)[2])


def default_gain_name(folder: Path | str) -> str:
    """The preset named by the file's ``default`` key (else the first preset)."""
    _, default, gains = _read_gains_file(folder)
    return default if default is not None else next(iter(gains))


def load_gain(folder: Path | str, name: str | None, A: Any, B: Any) -> Gain:
    r"""Load, compute if a recipe, and exactly validate the preset ``name`` of ``folder/gains.toml``.

    Schema of ``gains.toml``::

        default = "paper_clf"            # optional; the preset used when no name is given

        [gains.NAME]                     # one table per preset; quote names with dots:
        kind = "preset"                  #   [gains."lmi_k0.1"]
        P = [[0.214, 0.307, 0.394], ...] # explicit numbers, used exactly as spelled
        K = [-0.394, -0.797, -1.290]     # optional: omitted -> K = -B'P exactly
        kappa = 0.01

        [gains.NAME]
        kind = "lmi"                     # recipe computed at load: lmi_gain
        kappa = 0.1                      # + optional objective = "max_logdet", scale = 1

        kind = "lqr"                     # lqr_gain:      Q, R (+ kappa)
        kind = "lyapunov"                # lyapunov_gain: K (+ M = 1, kappa)
        kind = "mpc"                     # mpc_gain:      Q, R (+ delta, kappa,
                                         #   reference_K, reference_P: compared, never used)

    Multi-input models (B n x m, m > 1): ``K`` and ``reference_K`` are lists of m lists of n
    numbers (``K = [[-1, -1.5, 0, 0], [0, 0, -1, -1.5]]``), kind ``preset`` with P only means
    ``K = -B'P`` (m x n), and ``R`` is a scalar (times I), a length-m list (diagonal) or an m x m
    symmetric positive definite matrix. A shape error names the preset and field, e.g.
    ``gains.toml: gain 'lqr': K: expected 2 rows of 4 numbers, found 1 row of 4``.

    Common optional keys: ``source`` (where the numbers come from), ``notes`` (string or list),
    ``digits`` (significant digits of rounded entries). Numbers are TOML numbers, read as the exact
    decimals they spell (never through binary floats), or strings (decimal or ``"p/q"``). Matrices
    ``Q``, ``M``: a scalar (times I), a list (diagonal) or a nested list. Unknown keys are errors.

    Parameters
    ----------
    folder
        Model folder holding ``gains.toml``.
    name
        Preset name; ``None`` for the file's default.
    A, B
        The model's flat dynamics.

    Raises
    ------
    InputError
        Missing/malformed file, unknown preset (the message lists the available ones), bad keys.
    IllPosedError
        The preset fails exact validation (message names file, preset and field).
    """
    path, default, gains = _read_gains_file(folder)
    if name is None:
        name = default if default is not None else next(iter(gains))
    if name not in gains:
        raise InputError(f"{path}: unknown gain {name!r} (available: {', '.join(gains)})")
    try:
        g = gain_from_spec(gains[name], name, A, B)
    except IllPosedError as e:
        raise type(e)(f"{path}: {e}") from None
    except InputError as e:
        raise type(e)(f"{path}: {e}") from None
    return g


def load_model_and_gain(model_name: str, *, config: str | None = None,
                        gain_name: str | None = None) -> tuple[FlatModel, Gain]:
    """The model (with its configuration) and one of its gain presets, validated exactly.

    Parameters
    ----------
    model_name
        A folder name under ``models/`` (or a path), as for :func:`verify.model.load_model`.
    config
        The model's configuration (``None`` for the default).
    gain_name
        The preset of ``gains.toml`` (``None`` for the file's default).

    Returns
    -------
    tuple[FlatModel, Gain]

    Raises
    ------
    InputError
        The model has no folder to read ``gains.toml`` from, or the file or preset is malformed.
    IllPosedError
        The preset fails exact validation.
    """
    from verify.model import load_model

    model = load_model(model_name, config=config)
    if model.folder is None:
        raise InputError(f"model '{model_name}': no folder to load gains from")
    gain = load_gain(model.folder, gain_name, model.A, model.B)
    validate_gain(model.A, model.B, gain)
    return model, gain


def model_gain(model: FlatModel, name: str | None = None) -> Gain:
    """A named gain of a model object, built and validated exactly for its (A, B).

    For a model with a folder, the preset ``name`` of its ``gains.toml`` (:func:`load_gain`;
    ``None``: the file's default); otherwise (a model defined in Python) the ``[gains.NAME]``
    tables given with it (``None``: the first).

    Parameters
    ----------
    model : FlatModel
        The model.
    name : str, optional
        The preset's name.

    Returns
    -------
    Gain
        Validated exactly (:func:`verify.gains.validate_gain`).

    Raises
    ------
    InputError
        The model has no gains (a model defined in Python without ``gains``: use
        :meth:`Gain.from_matrices`, :func:`lqr_gain` or :func:`lmi_gain`), or an unknown or
        malformed preset.
    IllPosedError
        The preset fails exact validation.
    """
    from verify.model import FlatModel

    if not isinstance(model, FlatModel):
        raise InputError(f"model: expected a FlatModel, found {type(model).__name__}")
    if name is not None and not isinstance(name, str):
        raise InputError(f"name: expected a gain name (string) or None, found {type(name).__name__}")
    if model.folder is not None and (Path(model.folder) / "gains.toml").exists():
        gain = load_gain(model.folder, name, model.A, model.B)
    else:
        presets = model.gain_presets
        if not presets:
            raise InputError(f"model {model.name!r}: no gains (it has no gains.toml and no gains tables); build one with "
                             f"verify.Gain.from_matrices, verify.lqr_gain or verify.lmi_gain")
        if name is None:
            name = next(iter(presets))
        if name not in presets:
            raise InputError(f"model {model.name!r}: unknown gain {name!r} (available: {', '.join(presets)})")
        gain = gain_from_spec(dict(presets[name]), name, model.A, model.B)
    validate_gain(model.A, model.B, gain)
    return gain
