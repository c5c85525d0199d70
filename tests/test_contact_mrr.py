"""The contact-aware constant-MRR law keeps the flat part's centreline depth per pass on curved parts."""

import math

import numpy as np
import pytest

from robosand.contact import Curvature
from robosand.contact.mrr import ContactMrrLaw, centreline_depth
from robosand.control.mrr import MrrLaw
from robosand.removal import removal_map
from robosand.rpm import RpmModel
from robosand.scenarios import stroke_grid, stroke_metrics, stroke_path

R, E, KP, K = 0.0635, 0.0047625, 1.362e-9, 1.41e6
RPM_MODEL = RpmModel(6100.0, -12.0)  # a sander slowing under load (thesis 5.2)
PATH = stroke_path(0.2, 0.18, 1.0, 1000.0)
GRID = stroke_grid(0.2, R, 1e-3)


def _run(law, surface, depth=5e-6):
    f = law.force(depth, PATH.v_l)
    w = law.omega(f)  # the rpm fixed point
    d = removal_map(GRID, PATH.t, PATH.xy, f, w, KP, R, E, exact=False, surface=surface, pad_stiffness=K)
    return stroke_metrics(GRID, d, 0.2, R, f)


@pytest.fixture(scope="module")
def flat():
    return _run(MrrLaw(RPM_MODEL, KP, R, E), None)


def test_flat_law_equals_thesis_law_and_centreline_is_4_over_pi(flat):
    law = ContactMrrLaw(RPM_MODEL, KP, R, E, K, None)
    v = np.linspace(0.01, 0.18, 7)
    assert np.allclose(law.force(5e-6, v), MrrLaw(RPM_MODEL, KP, R, E).force(5e-6, v), rtol=1e-3)
    # the flat pad's centreline gets 4/pi times the depth per pass of Eq. 3.16; one period is two passes
    assert flat["mean_depth_m"] == pytest.approx(2 * 4 / math.pi * 5e-6, rel=0.01)


@pytest.mark.parametrize("kx,ky,miss", [(8.0, 8.0, 1.03), (0.0, 0.667, 0.24), (1.0, 0.667, 0.10)])
def test_contact_law_keeps_the_centreline_depth(flat, kx, ky, miss):
    s = Curvature(kx, ky)
    c = _run(ContactMrrLaw(RPM_MODEL, KP, R, E, K, s), s)
    assert c["interior_cov"] <= 0.01
    assert c["mean_depth_m"] == pytest.approx(flat["mean_depth_m"], rel=0.015)
    f = _run(MrrLaw(RPM_MODEL, KP, R, E), s)  # the flat model's law on the curved part
    assert f["mean_depth_m"] / flat["mean_depth_m"] - 1 == pytest.approx(miss, abs=0.03)


def test_centreline_depth_closed_form_partial_contact():
    # 8 /m, 20 N, partial contact: I = (4/3) k a d, d = sqrt(F sqrt(kx ky) / (pi k)), a = sqrt(2 d / kx)
    d = math.sqrt(20 * 8 / (math.pi * K))
    I = 4 / 3 * K * math.sqrt(2 * d / 8) * d
    h = centreline_depth(20.0, 0.1, 600.0, KP, R, E, K, Curvature(8, 8), exact=False)
    assert float(h) == pytest.approx(KP * E * 600.0 * I / 0.1, rel=1e-12)
