r"""The trusted kernel's own rule for an ``inside`` leaf of the direct tree (:class:`KernelInsideRule`).

The search proposes a box as ``inside`` with the toolkit's enclosure of :math:`\phi_u(z, Kz)`
(:meth:`verify.direct.enclosure.DirectProblem.box_enclosure`: interval endpoints, the natural
extension intersected with the mean-value form of the *symbolic* gradient). The kernel checks an
inside leaf with a different enclosure of the same function
(:meth:`verify.check.kernel.DirectCertificate.direct_leaf`: ``arb`` midpoint-radius balls at the
kernel's precision :data:`verify.check.kernel.PREC`, the natural extension or, side by side, the
mean-value form of a *forward-mode* gradient). Both are rigorous, neither contains the other: on
elongated boxes near :math:`\phi_u = -\bar u` each is sometimes the tighter one (maglev, where the
certificate was rejected, e.g. a lower end of -11.93 for the toolkit's enclosure and below -12 for
the kernel's on the same box).

So a box is closed as ``inside`` only when the kernel's rule, run on the exact box that the
certificate will describe (the dyadic doubles of the search, read as exact rationals, as the kernel
reads ``proof.direct_root`` and its midpoints) and on the system the certificate embeds, accepts it.
The rule is the kernel's code itself, on a :class:`~verify.check.kernel.DirectCertificate` read
from a document with the certificate's system, gain and bound: the same computation as the check,
hence the same verdict (``arb`` is deterministic at a fixed precision), with no margin to choose.
This is the producer's side only: the certificate is still judged by the kernel as a whole.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from fractions import Fraction
from typing import TYPE_CHECKING, Any

from flint import ctx

from verify.check import CheckFailure, load_exact
from verify.check.kernel import PREC, DirectCertificate, exact
from verify.check.schema import FORMAT_2, SYSTEM_KEYS
from verify.errors import InputError
from verify.numeric.exact import exact_str

if TYPE_CHECKING:  # pragma: no cover
    from verify.gains import Gain
    from verify.model import FlatModel

__all__ = ["KernelInsideRule", "rule_document"]

#: The certificate format whose rule is applied (that of ``verify certify --method direct``).
RULE_FORMAT = FORMAT_2
#: The ``proof.direct_tree`` position named in the kernel's messages (the rule does not read it).
_POSITION = 0
_INSIDE = {"kind": "inside"}


def rule_document(model: FlatModel, gain: Gain) -> dict[str, Any]:
    """A direct certificate document with the fields the kernel's leaf rule reads, as the
    certificate will carry them: the model's system (its claim keys), ``u_bar``, ``u_scale``, the
    Brunovsky ``A``, ``B``, the gain's exact ``K``, ``P``, ``kappa``. Its level (1), status and
    empty proof are placeholders: the inside rule does not read them.

    Parameters
    ----------
    model : FlatModel
        The single-input flat model.
    gain : Gain
        The gain (exact ``K``, ``P``, ``kappa``).

    Returns
    -------
    dict
        JSON-serialisable, numbers as exact decimal strings.
    """
    n = gain.n
    system = {k: v for k, v in model.to_dict().items() if k in SYSTEM_KEYS}
    return {
        "format": RULE_FORMAT, "method": "direct", "model": model.name, "system": system,
        "network": None, "workspace": None, "epsilon": "0", "epsilon_lower": None,
        "u_bar": exact_str(model.u_bar_exact), "u_scale": exact_str(model.u_scale_exact),
        "A": [[int(j == i + 1) for j in range(n)] for i in range(n)], "B": [[int(i == n - 1)] for i in range(n)],
        "K": [exact_str(Fraction(k)) for k in gain.K_exact],
        "P": [[exact_str(Fraction(x)) for x in row] for row in gain.P_exact],
        "kappa": exact_str(Fraction(gain.kappa_exact)),
        "level": "1", "level_upper": None, "status": "verified", "proof": {},
    }


class KernelInsideRule:
    """The kernel's inside-leaf rule for one model and gain (see the module docstring).

    Parameters
    ----------
    model : FlatModel
        The single-input flat model.
    gain : Gain
        The gain.

    Raises
    ------
    InputError
        The kernel cannot read the model's system or the gain as a direct certificate (then no
        direct certificate of this model could be checked either).
    """

    def __init__(self, model: FlatModel, gain: Gain) -> None:
        text = json.dumps(rule_document(model, gain))
        saved = ctx.prec
        ctx.prec = PREC
        try:
            self._cert = DirectCertificate(load_exact(text, "direct leaf rule"))
            self._u_bar = exact(self._cert.u_bar)  # the ball the kernel's check_direct builds, at its precision
        except CheckFailure as exc:
            raise InputError(f"model {model.name}, gain {gain.name}: the kernel cannot read them as a direct "
                             f"certificate ({exc})") from None
        finally:
            ctx.prec = saved

    def holds(self, lo: Iterable[float], hi: Iterable[float]) -> bool:
        """Whether the kernel accepts ``{"kind": "inside"}`` on the box ``[lo, hi]``.

        Parameters
        ----------
        lo, hi : iterable of float
            The box's corners (doubles, read exactly).

        Returns
        -------
        bool
            True if the kernel's rule proves :math:`|\\phi_u(z, Kz)| \\le \\bar u` on the box with
            phi_u defined there; False where it cannot (the leaf must be split).

        Raises
        ------
        CheckFailure
            A failure other than the leaf's own (link ``direct``): a fault of this bridge, never a
            verdict.
        """
        lo_q = [Fraction(float(x)) for x in lo]
        hi_q = [Fraction(float(x)) for x in hi]
        saved = ctx.prec
        ctx.prec = PREC
        try:
            self._cert.direct_leaf(_POSITION, lo_q, hi_q, _INSIDE, self._u_bar)
        except CheckFailure as exc:
            if exc.link != "direct":
                raise
            return False
        finally:
            ctx.prec = saved
        return True
