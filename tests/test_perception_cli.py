"""``robosand scan simulate`` and ``robosand scan process``."""

import json

import numpy as np
import pytest

from robosand.perception import read_cloud


def test_simulate_then_process(run_cli, tmp_path):
    scan = tmp_path / "scan.ply"
    code, out, err = run_cli("scan", "simulate", "--panel", "moose-nose", "--lines", "150", "--beams", "160",
                             "--noise", "0.5mm", "--seed", "2", "--out", scan, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["rays"] == 150 * 160 and d["points"] + d["dropouts"] == d["rays"]
    assert scan.read_bytes().startswith(b"ply\nformat binary_little_endian 1.0")
    c = read_cloud(scan)
    assert c.organized and c.shape == (150, 160)
    part = tmp_path / "part.ply"
    code, out, err = run_cli("scan", "process", scan, "--out", part, "--json")
    assert code == 0, err
    r = json.loads(out)
    assert {"points_in", "points_out", "table_plane", "elapsed_s"} <= set(r)
    a, b, c_, dd = r["table_plane"]
    assert c_ > 0 and np.hypot(np.hypot(a, b), c_) == pytest.approx(1.0)
    assert 0 < r["points_out"] < r["points_in"]
    o = read_cloud(part)
    assert o.normals is not None and o.organized and len(o) == r["points_out"]
    code, out, err = run_cli("scan", "process", scan, "--out", tmp_path / "part.npy")
    assert code == 0 and "table plane" in out
    a = np.load(tmp_path / "part.npy")          # organized: (lines, beams, 6), NaN where no point
    assert a.shape == (150, 160, 6) and np.isfinite(a[..., 0]).sum() == r["points_out"]


def test_bump_and_ascii(run_cli, tmp_path):
    f = tmp_path / "b.ply"
    code, out, err = run_cli("scan", "simulate", "--panel", "flat", "--lines", "40", "--beams", "40", "--ascii",
                             "--bump", "3mm", "30mm", "0", "0", "--out", f)
    assert code == 0, err
    assert b"format ascii" in f.read_bytes()[:60]


@pytest.mark.parametrize("args,needle", [
    (("scan", "process", "missing.ply", "--out", "o.ply"), "no such file"),
    (("scan", "simulate", "--panel", "round", "--out", "o.ply"), "--panel"),
    (("scan", "simulate", "--out", "o.txt"), "--out"),
    (("scan", "simulate", "--lines", "0", "--out", "o.ply"), "--lines"),
    (("scan", "simulate", "--noise", "-1mm", "--out", "o.ply"), "--noise"),
    (("scan", "process", "bad.ply", "--out", "o.ply", "--threshold", "0"), "--threshold"),
])
def test_cli_errors(run_cli, tmp_path, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.ply").write_bytes(b"ply\nformat ascii 1.0\n")
    code, out, err = run_cli(*args)
    assert code == 2 and needle in err and "Traceback" not in err


def test_bad_input_keeps_existing_output(run_cli, tmp_path):
    dst = tmp_path / "o.ply"
    dst.write_bytes(b"precious")
    (tmp_path / "bad.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 5\nproperty float x\n"
                                       b"property float y\nproperty float z\nend_header\n" + bytes(7))
    code, out, err = run_cli("scan", "process", tmp_path / "bad.ply", "--out", dst, "--overwrite")
    assert code == 2 and "truncated" in err
    assert dst.read_bytes() == b"precious"


def test_an_unorganized_cloud_too_large_for_knn_normals_is_refused_before_them(run_cli, tmp_path):
    """scan.max_unorganized_points caps the points *above the table* of an unorganized cloud (KD-tree
    normals cost about 20 s per million points): over it, one line naming the file, the count and
    the key, exit 2, nothing written; a larger cloud that is mostly table passes."""
    from robosand.perception.io import Cloud, write_cloud

    rng = np.random.default_rng(4)
    cfg = tmp_path / "cap.toml"
    cfg.write_text("[scan]\nmax_unorganized_points = 1000\n")
    cube = tmp_path / "cube.ply"
    write_cloud(cube, Cloud(rng.uniform(-0.1, 0.1, (3000, 3))))  # no table: all 3000 need normals
    out_file = tmp_path / "out.ply"
    code, out, err = run_cli("scan", "process", cube, "--out", out_file, "--config", cfg)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert str(cube) in err and "3,000 points" in err and "scan.max_unorganized_points (1,000)" in err
    assert not out_file.exists()
    # a table of 6000 points and a 400-point part above it: 400 <= 1000
    table = np.column_stack([rng.uniform(-0.2, 0.2, (6000, 2)), 1e-5 * rng.standard_normal(6000)])
    part = np.column_stack([rng.uniform(-0.05, 0.05, (400, 2)), 0.02 + 1e-3 * rng.uniform(0, 1, 400)])
    mixed = tmp_path / "mixed.ply"
    write_cloud(mixed, Cloud(np.vstack([table, part])))
    code, out, err = run_cli("scan", "process", mixed, "--out", out_file, "--config", cfg, "--json")
    assert code == 0, err
    assert json.loads(out)["points_in"] == 6400 and 0 < json.loads(out)["points_out"] <= 400
