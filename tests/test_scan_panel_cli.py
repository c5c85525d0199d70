"""``scan simulate --format`` (PCD and the others) and ``twin panel --nominal`` (a panel's CAD surface)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robosand.perception import read_cloud

INCH = 0.0254


def _scan(run_cli, path, *extra):
    code, out, err = run_cli("scan", "simulate", "--panel", "moose-nose", "--lines", "120", "--beams", "130",
                             "--seed", "4", "--out", path, "--json", *extra)
    assert code == 0, err
    return json.loads(out)


@pytest.mark.parametrize("ascii_", [False, True])
def test_pcd_scan_is_the_same_cloud_as_the_ply(run_cli, tmp_path, ascii_):
    extra = ("--ascii",) if ascii_ else ()
    ply = _scan(run_cli, tmp_path / "a.ply", *extra)
    pcd = _scan(run_cli, tmp_path / "a.pcd", "--format", "pcd", *extra)
    assert pcd["format"] == "pcd" and ply["format"] == "ply"
    head = (tmp_path / "a.pcd").read_bytes()[:400].decode("ascii", "replace")
    assert head.startswith("# .PCD v0.7")
    assert f"WIDTH 130\nHEIGHT 120\n" in head and f"DATA {'ascii' if ascii_ else 'binary'}" in head
    a, b = read_cloud(tmp_path / "a.ply"), read_cloud(tmp_path / "a.pcd")
    assert len(a) == len(b) == pcd["points"] == 120 * 130 - pcd["dropouts"]
    assert b.organized and b.shape == (120, 130)
    # same seed, same rays: the same points in both formats (float32 in both files)
    ka = np.lexsort((a.beam, a.line))
    kb = np.lexsort((b.beam, b.line))
    assert np.array_equal(a.line[ka], b.line[kb]) and np.array_equal(a.beam[ka], b.beam[kb])
    np.testing.assert_allclose(b.points[kb], a.points[ka], rtol=0, atol=1e-6 if ascii_ else 0)


def test_format_without_a_suffix_and_the_pcd_processes(run_cli, tmp_path):
    d = _scan(run_cli, tmp_path / "cloud", "--format", "pcd")
    assert (tmp_path / "cloud").read_bytes().startswith(b"# .PCD")
    code, out, err = run_cli("scan", "process", tmp_path / "cloud", "--out", tmp_path / "part.npy", "--json")
    assert code == 0, err
    r = json.loads(out)
    assert r["points_in"] == d["points"] and 0 < r["points_out"] < r["points_in"]


@pytest.mark.parametrize("args, needle", [
    (("--format", "pcd", "--out", "x.ply"), "the name says PLY but --format is pcd"),
    (("--format", "npy", "--ascii", "--out", "x.npy"), "--ascii"),
    (("--out", "x.txt"), "--out"),
])
def test_scan_format_errors_write_nothing(run_cli, tmp_path, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli("scan", "simulate", "--lines", "10", "--beams", "10", *args)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def _nominal(run_cli, tmp_path, panel, name="cad.ply", spacing="2mm"):
    code, out, err = run_cli("twin", "panel", "--panel", panel, "--nominal", tmp_path / name, "--spacing", spacing,
                             "--json")
    assert code == 0, err
    return json.loads(out), read_cloud(tmp_path / name)


def test_sidewall_nominal_is_the_cylinder(run_cli, tmp_path):
    d, c = _nominal(run_cli, tmp_path, "sidewall")
    a, b, t, R = 15 * INCH, 10 * INCH, 0.5 * INCH, 1.5  # App. A's sidewall as the twin draws it (illustrative)
    nx, ny = int(2 * a / 2e-3) + 1, int(2 * b / 2e-3) + 1
    assert d["points"] == len(c) == nx * ny and d["grid"] == [ny, nx]
    x, y, z = c.points.T
    assert abs(x).max() <= a + 1e-7 and abs(y).max() <= b + 1e-7  # float32 in the file
    assert np.mean(x) == pytest.approx(0, abs=1e-9) and np.mean(y) == pytest.approx(0, abs=1e-9)
    assert np.allclose(np.diff(np.unique(np.round(x, 7))), 2e-3, atol=2e-7)
    zc = t + np.sqrt(R * R - y * y) - np.sqrt(R * R - b * b)  # arc of radius R about x, long edges at t
    np.testing.assert_allclose(z, zc, atol=2e-7)  # float32 in the file
    n_exact = np.column_stack([np.zeros_like(y), y, np.sqrt(R * R - y * y)]) / R
    np.testing.assert_allclose(c.normals, n_exact, atol=1e-6)
    assert d["max_height_m"] == pytest.approx(t + R - np.sqrt(R * R - b * b), rel=1e-12)


def test_moose_nose_nominal_is_the_paraboloid(run_cli, tmp_path):
    d, c = _nominal(run_cli, tmp_path, "moose-nose", name="cad.npy", spacing="3mm")
    a, b, t, H = 10 * INCH, 8 * INCH, 0.5 * INCH, 0.060
    x, y, z = c.points.T
    np.testing.assert_allclose(z, t + H * (1 - 0.5 * (x * x / a**2 + y * y / b**2)), atol=1e-12)
    assert z.max() <= t + H and z.min() >= t - 1e-12


@pytest.mark.parametrize("panel", ["flat"])
def test_the_nominal_is_in_the_scans_frame(run_cli, tmp_path, panel):
    """A 40 um repair scanned with 3 um noise: against the CAD surface the target is the repair
    (a nominal off by a tenth of a millimetre, or in another frame, would not be). Flat only: on a
    sloped part a sparse scan's cell means sit elsewhere in the cell than the CAD points' (the
    sidewall's 0.17 slope at its edge times a 4 mm cell is 0.7 mm), which no nominal can fix."""
    H, s = 40e-6, 0.05
    code, _, err = run_cli("scan", "simulate", "--panel", panel, "--lines", "300", "--beams", "300",
                           "--bump", "40um", "50mm", "0", "0", "--noise", "3um", "--out", tmp_path / "repair.ply")
    assert code == 0, err
    code, _, err = run_cli("scan", "process", tmp_path / "repair.ply", "--out", tmp_path / "part.ply")
    assert code == 0, err
    _nominal(run_cli, tmp_path, panel, spacing="1mm")
    code, out, err = run_cli("simulate", "target", "--scenario", "scan", "--scan", tmp_path / "part.ply",
                             "--nominal", tmp_path / "cad.ply", "--mode", "constant-mrr", "--ideal", "--grid", "4mm",
                             "--json")
    assert code == 0, err
    info = json.loads(out)["info"]
    # the target's peak: the bump, smoothed over the 4 mm of target.scan_smooth (peak x s/sqrt(s^2+sm^2))
    assert info["target_max_m"] == pytest.approx(H * s / np.hypot(s, 4e-3), rel=0.06)
    # the raster covers the bump: its support (2 % of the peak) is at about 2.8 sigma
    assert info["raster_half_m"] == pytest.approx(2.8 * s, rel=0.15)


def test_panel_errors_write_nothing(run_cli, tmp_path):
    cad = tmp_path / "cad.ply"
    code, _, err = run_cli("twin", "panel", "--format", "pcd")
    assert code == 2 and "--format" in err
    code, _, err = run_cli("twin", "panel", "--nominal", cad, "--format", "pcd")
    assert code == 2 and "--format is pcd" in err and not cad.exists()
    code, _, err = run_cli("twin", "panel", "--nominal", cad, "--spacing", "5")
    assert code == 2 and "--spacing" in err and not cad.exists()
    cad.write_text("mine")
    code, _, err = run_cli("twin", "panel", "--nominal", cad, "--spacing", "10mm")
    assert code == 2 and "--overwrite" in err and cad.read_text() == "mine"
    code, _, err = run_cli("twin", "panel", "--nominal", cad, "--spacing", "10mm", "--overwrite")
    assert code == 0 and read_cloud(cad).points.shape[1] == 3


def test_panel_without_nominal_describes_it(run_cli):
    code, out, _ = run_cli("twin", "panel", "--panel", "flat", "--json")
    d = json.loads(out)
    assert code == 0 and d["nominal"] is None and d["points"] == 0
    assert d["bounds_m"] == pytest.approx([-12 * INCH, 12 * INCH, -9 * INCH, 9 * INCH])
    assert d["thickness_m"] == d["max_height_m"] == pytest.approx(0.5 * INCH)
