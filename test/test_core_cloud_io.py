"""PCD and .npz cloud files."""
import numpy as np
import pytest

from pr2_perception.cloud import Cloud
from pr2_perception.cloud_io import (CloudFileError, read_cloud, read_cloud_arrays, read_pcd_arrays,
                                     write_cloud, write_pcd)


def _cloud(n=300, seed=0):
    rng = np.random.default_rng(seed)
    return Cloud(rng.normal(size=(n, 3)), rng.integers(0, 256, (n, 3)))


@pytest.mark.parametrize("binary", [True, False])
@pytest.mark.parametrize("colour_field", ["rgb", "rgba"])
def test_pcd_round_trip(tmp_path, binary, colour_field):
    cloud = _cloud()
    path = tmp_path / "c.pcd"
    write_pcd(path, cloud, binary=binary, colour_field=colour_field)
    header = path.read_bytes().split(b"DATA")[0].decode()
    assert f"FIELDS x y z {colour_field}" in header and f"POINTS {len(cloud)}" in header
    back = read_cloud(path)
    assert np.array_equal(back.xyz, cloud.xyz) and np.array_equal(back.rgb, cloud.rgb)


def test_npz_round_trip(tmp_path):
    cloud = _cloud()
    write_cloud(tmp_path / "c.npz", cloud)
    back = read_cloud(tmp_path / "c.npz")
    assert np.array_equal(back.xyz, cloud.xyz) and np.array_equal(back.rgb, cloud.rgb)


def _write(path, header_fields, rows, mode="ascii"):
    fields, sizes, types = header_fields
    path.write_text(
        "# .PCD v0.7\nVERSION 0.7\n"
        f"FIELDS {fields}\nSIZE {sizes}\nTYPE {types}\nCOUNT {' '.join('1' * len(fields.split()))}\n"
        f"WIDTH {len(rows)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(rows)}\nDATA {mode}\n"
        + "".join(row + "\n" for row in rows))
    return path


def test_old_pcl_ascii_float_rgb_and_nan_points(tmp_path):
    packed = np.array([0x00102030, 0x00FF0080], np.uint32).view(np.float32)
    rows = [f"0.1 0.2 0.3 {packed[0]:.9g}", "nan nan nan 0", f"1 2 3 {packed[1]:.9g}"]
    path = _write(tmp_path / "old.pcd", ("x y z rgb", "4 4 4 4", "F F F F"), rows)
    xyz, rgb = read_pcd_arrays(path)
    assert np.allclose(xyz, [[0.1, 0.2, 0.3], [1, 2, 3]])
    assert rgb.tolist() == [[0x10, 0x20, 0x30], [0xFF, 0x00, 0x80]]


def test_xyz_only_pcd_is_grey(tmp_path):
    path = _write(tmp_path / "xyz.pcd", ("x y z", "4 4 4", "F F F"), ["1 2 3", "4 5 6"])
    xyz, rgb = read_pcd_arrays(path)
    assert rgb is None and xyz.tolist() == [[1, 2, 3], [4, 5, 6]]
    assert (read_cloud(path).rgb == 128).all()


def test_extra_fields_are_ignored(tmp_path):
    path = _write(tmp_path / "n.pcd", ("x y z normal_x rgb", "4 4 4 4 4", "F F F F U"),
                  ["1 2 3 0.5 16909060"])
    assert read_cloud(path).rgb.tolist() == [[2, 3, 4]]


@pytest.mark.parametrize("problem,header,rows,match", [
    ("no z", ("x y rgb", "4 4 4", "F F F"), ["1 2 3"], r"no field\(s\) \['z'\]"),
    ("size count", ("x y z", "4 4", "F F F"), ["1 2 3"], "same number of entries"),
    ("type", ("x y z", "4 4 3", "F F F"), ["1 2 3"], "unsupported TYPE F SIZE 3"),
    ("rows", ("x y z", "4 4 4", "F F F"), ["1 2 3 4"], "expected POINTS 1 rows of 3"),
    ("text", ("x y z", "4 4 4", "F F F"), ["1 2 a"], "not numeric"),
])
def test_malformed_pcd_raises_a_clear_error(tmp_path, problem, header, rows, match):
    path = _write(tmp_path / "bad.pcd", header, rows)
    with pytest.raises(CloudFileError, match=match):
        read_cloud(path)


def test_truncated_binary_pcd(tmp_path):
    path = tmp_path / "c.pcd"
    write_pcd(path, _cloud(10), binary=True)
    path.write_bytes(path.read_bytes()[:-5])
    with pytest.raises(CloudFileError, match="expected POINTS"):
        read_cloud(path)


def test_bad_npz_and_missing_and_unknown_files(tmp_path):
    np.savez(tmp_path / "bad.npz", points=np.zeros((3, 3)))
    with pytest.raises(CloudFileError, match="no 'xyz'"):
        read_cloud(tmp_path / "bad.npz")
    np.savez(tmp_path / "shape.npz", xyz=np.zeros((3, 2)))
    with pytest.raises(CloudFileError, match=r"\(N, 3\)"):
        read_cloud(tmp_path / "shape.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(CloudFileError, match="not a readable"):
        read_cloud(tmp_path / "junk.npz")
    with pytest.raises(FileNotFoundError, match="nothing.pcd"):
        read_cloud(tmp_path / "nothing.pcd")
    with pytest.raises(ValueError, match="unsupported cloud file type"):
        read_cloud(tmp_path / "c.xyz")


@pytest.mark.parametrize("binary", [True, False])
def test_ply_round_trip(tmp_path, binary):
    cloud = _cloud()
    write_cloud(tmp_path / "c.ply", cloud, binary=binary)
    back = read_cloud(tmp_path / "c.ply")
    assert np.array_equal(back.xyz, cloud.xyz) and np.array_equal(back.rgb, cloud.rgb)


@pytest.mark.parametrize("encoding", ["binary_little_endian", "binary_big_endian", "ascii"])
def test_ply_with_faces_float_colours_and_nan_vertices(tmp_path, encoding):
    order = ">" if encoding == "binary_big_endian" else "<"
    vertices = np.array([(0.1, 0.2, 0.3, 1.0, 0.0, 0.5), (np.nan, 0, 0, 0, 0, 0), (1, 2, 3, 0.2, 0.4, 0.6)],
                        [(n, order + "f4") for n in ("x", "y", "z", "r", "g", "b")])
    header = ("ply\nformat {} 1.0\ncomment made by hand\nelement vertex 3\n"
              + "".join(f"property float {n}\n" for n in "xyzrgb")
              + "element face 1\nproperty list uchar int vertex_indices\nend_header\n")
    path = tmp_path / "m.ply"
    if encoding != "ascii":
        faces = np.array([3], "u1").tobytes() + np.array([0, 1, 2], order + "i4").tobytes()
        path.write_bytes(header.format(encoding).encode() + vertices.tobytes() + faces)
    else:
        rows = "".join(" ".join(f"{v:.9g}" for v in row) + "\n" for row in vertices.tolist())
        path.write_text(header.format("ascii") + rows + "3 0 1 2\n")
    xyz, rgb = read_cloud_arrays(path)
    assert np.allclose(xyz, [[0.1, 0.2, 0.3], [1, 2, 3]])
    assert rgb.tolist() == [[255, 0, 128], [51, 102, 153]]


def test_separate_rgb_fields_and_a_duplicated_field(tmp_path):
    path = _write(tmp_path / "s.pcd", ("x y z r g b", "4 4 4 1 1 1", "F F F U U U"), ["1 2 3 10 20 30"])
    assert read_cloud(path).rgb.tolist() == [[10, 20, 30]]
    table = np.array([(1, 2, 3, 40, 50, 60)], [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("r", "u1"),
                                              ("g", "u1"), ("b", "u1")])
    binary = tmp_path / "s_bin.pcd"
    binary.write_bytes(path.read_bytes().split(b"DATA")[0] + b"DATA binary\n" + table.tobytes())
    assert read_cloud(binary).rgb.tolist() == [[40, 50, 60]]
    twice = _write(tmp_path / "d.pcd", ("x y z x", "4 4 4 4", "F F F F"), ["1 2 3 4"])
    with pytest.raises(CloudFileError, match="field 'x' appears more than once"):
        read_cloud(twice)


def test_binary_compressed_organised_scan_drops_nan_points_and_keeps_colour():
    from pathlib import Path
    scan = Path(__file__).parent / "data" / "table_scene_mug_stereo_textured.pcd"
    assert b"DATA binary_compressed" in scan.read_bytes()[:400]
    xyz, rgb = read_cloud_arrays(scan)
    assert 0.5 * 640 * 480 < len(xyz) < 640 * 480 and np.isfinite(xyz).all()
    assert rgb is not None and rgb.std() > 10  # real colours, not the grey of a colourless file
