"""`simulate stroke --surface/--pad-stiffness`: the JSON's new keys, the numbers, the bad inputs."""

import json
import math

import pytest

from robosand.config import Config

TWIN_PAD = Config().twin.sander.pad_stiffness  # the twin's own pad, which sands (the stack's default: 1.41e6 Pa/m)
FAST = ("simulate", "stroke", "--ideal", "--mode", "constant-force", "--grid", "2mm", "--rate", "200Hz", "--json")


def test_curvature_json_and_contact_area(run_cli):
    code, out, err = run_cli(*FAST, "--surface", "curvature:8,8", "--pad-stiffness", "1.41e6")
    assert code == 0, err
    d = json.loads(out)
    assert d["surface"] == "curvature:8,8" and d["pad_stiffness"] == 1.41e6
    # partial contact at 20 N under the twin's pad, which sands: the ellipse of semi-axes sqrt(2 d / k),
    # d = sqrt(F sqrt(kx ky) / (pi k_pad))
    dd = math.sqrt(20 * 8 / (math.pi * TWIN_PAD))
    assert d["metrics"]["contact_area_m2"] == pytest.approx(math.pi * 2 * dd / 8, rel=0.03)
    flat = json.loads(run_cli(*FAST)[1])
    assert flat["surface"] == "flat"
    assert flat["metrics"]["contact_area_m2"] == pytest.approx(math.pi * 0.0635 ** 2, rel=1e-9)
    zero = json.loads(run_cli(*FAST, "--surface", "curvature:0,0")[1])
    assert zero["centerline"]["depth_m"] == pytest.approx(flat["centerline"]["depth_m"], rel=1e-9, abs=1e-18)


def test_sidewall_panel_is_its_curvature(run_cli):
    # the sidewall is a cylinder of radius 1.5 m about x: the stroke along x sees ky = 1/1.5 /m
    a = json.loads(run_cli(*FAST, "--surface", "panel:sidewall")[1])
    b = json.loads(run_cli(*FAST, "--surface", f"curvature:0,{1 / 1.5}")[1])
    assert a["surface"] == "panel:sidewall"
    assert a["metrics"]["mean_depth_m"] == pytest.approx(b["metrics"]["mean_depth_m"], rel=0.005)


@pytest.mark.parametrize("args,needle", [(("--surface", "curvature:8"), "--surface"),
                                         (("--surface", "curvature:a,b"), "--surface"),
                                         (("--surface", "bumpy"), "--surface"),
                                         (("--surface", "panel:nope"), "--surface"),
                                         (("--pad-stiffness", "0"), "--pad-stiffness"),
                                         (("--pad-stiffness", "-1e6"), "--pad-stiffness")])
def test_bad_surface_options_exit_2(run_cli, args, needle, tmp_path):
    code, out, err = run_cli(*FAST, *args, "--out", tmp_path / "figs")
    assert code == 2
    assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "figs").exists()


LAW = ("simulate", "stroke", "--ideal", "--mode", "constant-mrr", "--grid", "2mm", "--rate", "200Hz", "--json")


@pytest.mark.parametrize("surface", ["curvature:8,8", "panel:sidewall", "panel:moose-nose"])
def test_contact_law_keeps_the_flat_centreline_depth(run_cli, surface):
    # the flat part's depth per pass at constant MRR is the target; the contact-aware law planned with the pad the
    # twin sands with (as a profile's pad.json gives it) keeps it (interior CoV <= 1 %, mean within 2 %), the flat
    # model's force on the same surface misses it
    flat = json.loads(run_cli(*LAW)[1])["metrics"]
    code, out, err = run_cli(*LAW, "--surface", surface, "--pad-stiffness", str(TWIN_PAD))
    assert code == 0, err
    d = json.loads(out)
    assert d["law"] == "contact"
    m = d["metrics"]
    assert m["interior_cov"] <= 0.01
    assert m["mean_depth_m"] == pytest.approx(flat["mean_depth_m"], rel=0.02)
    f = json.loads(run_cli(*LAW, "--surface", surface, "--flat-law")[1])
    assert f["law"] == "flat"
    assert abs(f["metrics"]["mean_depth_m"] / flat["mean_depth_m"] - 1) > 0.05


def test_contact_law_on_a_pad_it_does_not_know(run_cli):
    """Planned with the stack's default pad (1.41e6 Pa/m) on the twin's softer one (1.2e6), the 8, 8 /m part in partial
    contact: the approach d = sqrt(F sqrt(kx ky) / (pi k)) is deeper on the softer pad, the patch wider and the
    pressure on the centreline lower, so the law cuts less than the flat depth: by about (k_twin / k_stack)^(1/4)
    (the centreline's line integral of p = k (d - gap) over the patch's chord scales as k d^(3/2) / ..., i.e. as
    k^(1/4) at a given force), -4 % here (measured 0.956 on 2 mm cells, 0.958 on 1 mm: the grid's error); given the
    twin's pad it keeps the depth within 2 % (the test above)."""
    flat = json.loads(run_cli(*LAW)[1])["metrics"]["mean_depth_m"]
    guess = json.loads(run_cli(*LAW, "--surface", "curvature:8,8")[1])
    assert guess["pad_stiffness"] == Config().sander.pad_stiffness != TWIN_PAD
    ratio = guess["metrics"]["mean_depth_m"] / flat
    assert ratio == pytest.approx((TWIN_PAD / Config().sander.pad_stiffness) ** 0.25, abs=0.01)


def test_contact_law_in_the_closed_loop(run_cli, tmp_path):
    # the twin's force loop tracks the contact-aware law's reference (at the rpm model): the 8, 8 /m
    # part gets the flat part's centreline depth per pass, where the flat-model law cuts about twice it.
    # The law can keep the depth only as well as its rpm model describes the sander (the flat and the
    # curved part run at different forces): the twin's sander here turns as the stack's rpm model without
    # a profile says (the thesis's 5946 rpm, no drop with force to speak of)
    cfg = tmp_path / "cell.toml"
    cfg.write_text("[twin.sander]\nfree_rpm = 5946\nrpm_drop_per_n = 1e-9\nrpm_curvature = 0\n")
    args = ("simulate", "stroke", "--mode", "constant-mrr", "--grid", "2mm", "--json", "--config", cfg)
    flat = json.loads(run_cli(*args)[1])["metrics"]
    code, out, err = run_cli(*args, "--surface", "curvature:8,8", "--pad-stiffness", str(TWIN_PAD))
    assert code == 0, err
    d = json.loads(out)
    assert d["law"] == "contact" and d["ideal"] is False
    assert d["metrics"]["mean_depth_m"] == pytest.approx(flat["mean_depth_m"], rel=0.02)
    assert d["metrics"]["interior_cov"] <= 0.01
