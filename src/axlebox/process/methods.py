"""The fitting methods: one table, name → how to fit, apply and read back its inverse.

``fit_targets`` dispatches through :data:`METHODS`, the model file reads each target's
``inverse`` entry back with the method's ``inverse.from_dict``, and the command line's
``fit --method`` choices are its keys. A new method is one entry here: a fitter with the
:data:`Fitter` signature and an inverse class implementing
:class:`~axlebox.process.targets.Reconstructor`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from axlebox.errors import InputError
from axlebox.process.blend import BlendInverse
from axlebox.process.fit_multichannel import count_candidates, fit_multichannel, narx_lacks
from axlebox.process.fit_siso import count_siso_candidates, fit_siso_targets
from axlebox.process.fitbase import Candidate, FitContext, Fitted
from axlebox.process.miso import MisoInverse
from axlebox.process.siso import SisoInverse

__all__ = ["BLEND", "DEFAULT_METHODS", "METHODS", "Fitter", "Method", "read_inverse"]

#: ``fitter(targets, method name, context, log) → {target: Fitted}``; appends its candidates
#: to the log; raises only for input errors (an ill-conditioned candidate is logged, not raised)
Fitter = Callable[[Sequence[str], str, FitContext, list[Candidate]], dict[str, Fitted]]


@dataclass(frozen=True)
class Method:
    """One fitting method.

    ``lacks(channels, options)`` names the channels the method needs that a fit does not
    have (a default method is then skipped, with a log entry; None: it needs none beyond the
    targets' own). ``candidates(name, options, n_targets)`` is how many candidates ``fit``
    scores (the fitter calls ``context.tick`` once per candidate). ``filtered``: its
    features or inverse depend on the high-pass corner (force targets are then fitted at each
    of ``FitOptions.force_highpass_hz``; ``fir``'s raw accelerations do not: one corner).
    """

    name: str
    summary: str
    fit: Fitter
    inverse: Any  # the Reconstructor class; ``inverse.from_dict`` reads the model file entry
    candidates: Callable[[str, Any, int], int]
    lacks: Callable[[Sequence[str], Any], list[str]] | None = None
    filtered: bool = True


METHODS: Mapping[str, Method] = MappingProxyType(
    {
        m.name: m
        for m in (
            Method(
                "miso",
                "multi-channel ridge inverse of accelerations, their integrals and speed terms",
                fit_multichannel,
                MisoInverse,
                count_candidates,
            ),
            Method(
                "fir",
                "two-sided FIR least squares of the accelerations (the floor)",
                fit_multichannel,
                MisoInverse,
                count_candidates,
                filtered=False,
            ),
            Method(
                "narx",
                "miso plus physics-informed corner terms (relative motion, friction, stages)",
                fit_multichannel,
                MisoInverse,
                count_candidates,
                lacks=narx_lacks,
            ),
            Method(
                "siso",
                "the paper: a polynomial model to the own axle box, inverted",
                fit_siso_targets,
                SisoInverse,
                count_siso_candidates,
            ),
        )
    }
)
#: Compared by ``axlebox fit`` unless told otherwise
DEFAULT_METHODS = ("miso", "fir", "narx")
#: The method of a target whose inverse is a weighted mean of other methods' (formed by
#: ``fit_targets`` from the methods it compared, not a fitter of its own)
BLEND = "blend"


def read_inverse(method: str, d: Mapping[str, Any]) -> Any:
    """A model file target's ``inverse`` entry read back by its ``method``'s inverse class."""
    if method == BLEND:
        return BlendInverse.from_dict(d, read=read_inverse)
    if method not in METHODS:
        raise InputError(f"unknown method {method!r} (known: {', '.join([*METHODS, BLEND])})")
    return METHODS[method].inverse.from_dict(d)
