"""Force and material-removal-rate control (thesis chapter 6).

* :class:`ForceController` -- the discrete FF + PI force controller of Fig. 6.2, with
  output limits and anti-windup; one implementation for the simulations and the runtime loop.
* :mod:`.design` -- K_ff = 1/dcgain(G) (Eq. 6.1), K_P for a settling target (Fig. 6.3),
  K_I against the plants scaled x0.5 ... x2 (Fig. 6.5), step responses (Figs. 6.1, 6.4).
* :func:`mrr_force` / :class:`MrrLaw` -- the force reference for a constant depth per pass,
  Eq. 3.19 x pad area at the orbit speed the rpm model predicts at that very force.

Gain convention: ``d = K_ff f_ref + K_P e + K_I sum(e) dt`` with ``e = f_ref - f`` in N and
d in m, so K_P is in m/N and K_I in m/(N s). The thesis's dimensionless K_P = 18 and
K_I = 15 are these gains divided by K_ff (the loop normalized by the plant's DC gain):
``K_P = 18 K_ff``, ``K_I = 15 K_ff``.
"""

from __future__ import annotations

__all__ = ["ForceController", "MrrLaw", "mrr_force"]

# loaded on first use, so that ``robosand.control.laws`` (the mode names the CLI's options list)
# imports without the model's scipy
_LAZY = {"ForceController": ".controller", "MrrLaw": ".mrr", "mrr_force": ".mrr"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
