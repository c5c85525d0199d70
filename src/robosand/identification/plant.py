"""The whole of thesis 5.1 on one sweep: centre, ARX, bilinear transform, simulate, fit."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arx import ArxModel, fit_percent, select_order, simulate_continuous


@dataclass
class PlantIdentification:
    """An identified plant and how well its continuous form reproduces the sweep (Fig. 5.2)."""

    model: ArxModel
    num: np.ndarray      # continuous, from the bilinear transform
    den: np.ndarray
    t: np.ndarray
    y: np.ndarray        # centred measured force
    y_sim: np.ndarray    # continuous model on the centred sweep input
    fit_percent: float
    selection: dict | None = None

    @property
    def dc_gain(self) -> float:
        return float(self.num[-1] / self.den[-1])

    def to_json(self) -> dict:
        m = self.model
        out = {"discrete": {"num": m.num_.tolist(), "den": m.den_.tolist(), "dt": m.dt_},
               "continuous": {"num": self.num.tolist(), "den": self.den.tolist()},
               "dc_gain": self.dc_gain, "fit_percent": self.fit_percent, "discrete_fit_percent": m.fit_percent_,
               "na": m.na, "nb": m.nb, "nk": m.nk, "method": m.method,
               "poles": [[float(p.real), float(p.imag)] for p in np.roots(self.den)],
               "u_mean": m.u_mean_, "y_mean": m.y_mean_}
        if self.selection is not None:
            out["selection"] = self.selection
        return out


def identify_plant(t, d, force, dt: float, *, na: int = 3, nb: int = 3, nk: int = 1, method: str = "oe",
                   select: str | None = None, max_order: int = 4) -> PlantIdentification:
    """Thesis 5.1: centre, fit ARX (order fixed or selected), Tustin to continuous, simulate the sweep."""
    selection = None
    if select:
        ch = select_order(d, force, dt, how=select, max_order=max_order, method=method)
        na, nb = ch.na, ch.nb
        selection = {"how": select, "na": na, "nb": nb,
                     "table": [{"na": a, "nb": b, "score": s} for a, b, s in ch.table]}
    m = ArxModel(na, nb, nk, method=method).fit(d, force, dt)
    num, den = m.to_continuous()
    u = np.asarray(d, dtype=float) - m.u_mean_
    y = np.asarray(force, dtype=float) - m.y_mean_
    y_sim = simulate_continuous(num, den, t, u)
    return PlantIdentification(m, num, den, np.asarray(t, dtype=float), y, y_sim, fit_percent(y, y_sim), selection)
