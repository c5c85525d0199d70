"""The same answer as the peer mr_sim (by the thesis's author) on a scenario both can run."""

import numpy as np
import pytest

mr_sim = pytest.importorskip("mr_sim")  # a test extra; installed by `make test`

from robosand.removal import Grid, removal_map  # noqa: E402


def test_same_answer_as_mr_sim():
    R, E, KP, W = 0.0635, 0.0047625, 1.362e-9, 622.66
    Sim = mr_sim.create_simulation(mr_sim.Flat, mr_sim.Round, mr_sim.Orbital, mr_sim.Preston)
    sim = Sim(0.4, 0.3, dx=1e-3, dy=1e-3, dt=0.01, radius=R, eccentricity=E, kp=KP)
    sim.set_speed(orbital_speed=W)  # pad spin 0: mr_sim's speed is E*omega, Eq. 3.17
    n = 300
    t = np.arange(n + 1) * 0.01
    xy = np.column_stack([0.08 * np.sin(2.1 * t), 0.04 * np.cos(1.3 * t)])
    f = 12 + 8 * np.sin(3 * t)
    for i in range(n):
        sim.set_location(*xy[i])
        sim.set_force(f[i])
        sim.step()
    X, Y = sim.X[0], sim.Y[:, 0]
    g = Grid(float(X[0]), float(Y[0]), 1e-3, X.size, Y.size)
    ours = removal_map(g, t, xy, f, W, KP, R, E, exact=False)
    assert np.abs(ours - sim.profile).sum() / sim.profile.sum() < 0.01
    assert ours.sum() == pytest.approx(sim.profile.sum(), rel=0.01)
