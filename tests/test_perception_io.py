"""Point-cloud readers and writers: round trips, every format, and fuzzing (only InputError, never a hang)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robosand.errors import InputError
from robosand.perception.io import Cloud, read_cloud, write_cloud


def _cloud(n=50, organized=True, normals=False, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 3))
    nrm = rng.normal(size=(n, 3)) if normals else None
    if organized:
        idx = rng.permutation(10 * 10)[:n]
        return Cloud(pts, nrm, (idx // 10).astype(np.int32), (idx % 10).astype(np.int32), (10, 10))
    return Cloud(pts, nrm)


@pytest.mark.parametrize("suffix,binary", [(".ply", True), (".ply", False), (".pcd", True), (".pcd", False),
                                           (".npy", True)])
@pytest.mark.parametrize("normals", [False, True])
def test_round_trip(tmp_path, suffix, binary, normals):
    c = _cloud(normals=normals, organized=True)
    f = write_cloud(tmp_path / f"c{suffix}", c, binary=binary)
    r = read_cloud(f)
    order = np.lexsort((c.beam, c.line)) if suffix != ".ply" else np.arange(len(c))
    assert np.allclose(r.points, c.points[order], atol=1e-6)          # float32 on disk
    if normals:
        assert np.allclose(r.normals, c.normals[order], atol=1e-6)
    else:
        assert r.normals is None
    # Every format keeps the organization (PCD: WIDTH x HEIGHT with NaN points; NPY: (H, W, 3|6)).
    assert r.organized and r.shape == (10, 10)
    assert (r.line == c.line[order]).all() and (r.beam == c.beam[order]).all()


def test_big_endian_ply_and_extra_elements(tmp_path):
    pts = np.arange(12, dtype=">f8").reshape(4, 3)
    rec = np.zeros(4, dtype=[("x", ">f8"), ("y", ">f8"), ("z", ">f8"), ("intensity", ">u2")])
    rec["x"], rec["y"], rec["z"] = pts.T
    head = ("ply\nformat binary_big_endian 1.0\ncomment test\nelement camera 1\nproperty float a\n"
            "element vertex 4\nproperty double x\nproperty double y\nproperty double z\nproperty ushort intensity\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n").encode()
    f = tmp_path / "be.ply"
    f.write_bytes(head + np.array([1.5], ">f4").tobytes() + rec.tobytes() + b"\x03" + np.arange(3, dtype=">i4").tobytes())
    c = read_cloud(f)
    assert np.array_equal(c.points, pts.astype(float)) and not c.organized


def test_organized_pcd_and_npy(tmp_path):
    grid = np.random.default_rng(0).normal(size=(4, 5, 3))
    grid[1, 2] = np.nan
    np.save(tmp_path / "g.npy", grid)
    c = read_cloud(tmp_path / "g.npy")
    assert c.organized and c.shape == (4, 5) and len(c) == 19 and c.n_nonfinite == 1
    assert not ((c.line == 1) & (c.beam == 2)).any()
    body = "\n".join(" ".join(f"{v:.9g}" for v in p) for p in grid.reshape(-1, 3))
    head = ("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 5\nHEIGHT 4\n"
            "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 20\nDATA ascii\n")
    (tmp_path / "g.pcd").write_text(head + body.replace("nan", "nan") + "\n")
    p = read_cloud(tmp_path / "g.pcd")
    assert p.shape == (4, 5) and len(p) == 19
    assert np.allclose(p.points, c.points)


def test_nan_inf_and_duplicates(tmp_path):
    pts = np.array([[0, 0, 0], [np.nan, 0, 0], [np.inf, 1, 1], [1, 1, 1], [1, 1, 1]], float)
    np.save(tmp_path / "a.npy", pts)
    c = read_cloud(tmp_path / "a.npy")
    assert len(c) == 3 and c.n_nonfinite == 2               # non-finite points are dropouts
    c = Cloud(np.zeros((2, 3)), line=np.array([0, 0], np.int32), beam=np.array([1, 1], np.int32))
    write_cloud(tmp_path / "d.ply", Cloud(np.zeros((2, 3))))
    f = tmp_path / "dup.ply"
    f.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
                  b"property int line\nproperty int beam\nend_header\n0 0 0 0 1\n1 1 1 0 1\n")
    with pytest.raises(InputError, match="same"):
        read_cloud(f)


@pytest.mark.parametrize("data,needle", [
    (b"", "empty file"),
    (b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n", "end_header"),
    (b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nend_header\n1 2\n3 4\n", "'z'"),
    (b"ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty float x\nproperty float y\n"
     b"property float z\nend_header\n" + bytes(12 * 3), "truncated"),
    (b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
     b"end_header\n1 2 3\n4 5\n", "row 2"),
    (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
     b"end_header\n1 2 q\n", "not a number"),
    (b"ply\nformat nonsense 1.0\nend_header\n", "format"),
    (b"ply\nformat ascii 1.0\nelement vertex 99999999999999\nproperty float x\nproperty float y\n"
     b"property float z\nend_header\n1 2 3\n", "truncated"),
    (b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nHEIGHT 1\nPOINTS 3\nDATA binary\n" + bytes(8),
     "truncated"),
    (b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nHEIGHT 1\nPOINTS 3\nDATA binary_compressed\n",
     "not supported"),
    (b"\x93NUMPY garbage", "npy"),
])
def test_bad_files(tmp_path, data, needle):
    f = tmp_path / "bad.ply"
    f.write_bytes(data)
    with pytest.raises(InputError, match=needle):
        read_cloud(f)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_cloud(tmp_path / "none.ply")
    with pytest.raises(InputError, match="folder"):
        read_cloud(tmp_path)


def _valid_files():
    c = _cloud(20, normals=True)
    import tempfile
    from pathlib import Path

    out = []
    with tempfile.TemporaryDirectory() as d:
        for suf, b in ((".ply", True), (".ply", False), (".pcd", True), (".pcd", False), (".npy", True)):
            cc = c if suf == ".ply" else Cloud(c.points, c.normals)
            p = write_cloud(Path(d) / f"v{suf}", cc, binary=b)
            out.append((suf, p.read_bytes()))
    return out


VALID = _valid_files()


@settings(max_examples=150, deadline=2000, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=600), suffix=st.sampled_from([".ply", ".pcd", ".npy", ".xyz"]))
def test_fuzz_random_bytes(data, suffix):
    # Random bytes, with and without a plausible magic: only InputError (or a cloud), never another exception.
    for blob in (data, b"ply\n" + data, b"ply\nformat ascii 1.0\n" + data, b"VERSION 0.7\n" + data):
        try:
            read_cloud(f"fuzz{suffix}", data=blob)
        except InputError:
            pass


@settings(max_examples=150, deadline=2000)
@given(which=st.integers(0, len(VALID) - 1), cut=st.floats(0, 1), flip=st.integers(0, 10 ** 6),
       byte=st.integers(0, 255))
def test_fuzz_truncations_and_flips(which, cut, flip, byte):
    suf, blob = VALID[which]
    n = int(cut * len(blob))
    for b in (blob[:n], blob[:flip % len(blob)] + bytes([byte]) + blob[flip % len(blob) + 1:]):
        try:
            c = read_cloud(f"fuzz{suf}", data=b)
        except InputError:
            continue
        assert c.points.shape[1] == 3 and np.isfinite(c.points).all()


def test_crlf_ascii_ply(tmp_path):
    f = tmp_path / "crlf.ply"
    f.write_bytes(b"ply\r\nformat ascii 1.0\r\ncomment end_header is not this\r\nelement vertex 2\r\nproperty float x\r\n"
                  b"property float y\r\nproperty float z\r\nend_header\r\n1 2 3\r\n4 5 6\r\n")
    assert read_cloud(f).points.tolist() == [[1, 2, 3], [4, 5, 6]]
