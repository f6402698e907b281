"""Zernike modes, layouts, flat and file maps."""
import numpy as np
import pytest

from remnant import shapes


def test_grid_shape():
    assert shapes.grid_shape(256) == (16, 16)
    assert shapes.grid_shape(1024) == (32, 32)
    assert shapes.grid_shape(12) == (3, 4)
    assert shapes.grid_shape(7) == (1, 7)
    assert shapes.grid_shape(1) == (1, 1)


def test_coords_inscribed_disk_and_order():
    x, y = shapes.actuator_coords(16, 16)
    assert x.shape == (256,)
    assert x[0] < 0 < y[0]  # channel 0 top left
    assert x[15] > 0 and y[15] == y[0]  # row-major
    assert np.max(np.abs(x)) == pytest.approx(15 / 16)


def test_radial_polynomials_known():
    rho = np.linspace(0, 1, 11)
    assert np.allclose(shapes.zernike_radial(2, 0, rho), 2 * rho**2 - 1)
    assert np.allclose(shapes.zernike_radial(4, 0, rho), 6 * rho**4 - 6 * rho**2 + 1)
    assert np.allclose(shapes.zernike_radial(3, 1, rho), 3 * rho**3 - 2 * rho)
    assert np.allclose(shapes.zernike_radial(2, 2, rho), rho**2)
    for n, m in [(0, 0), (1, 1), (2, 0), (3, -3), (4, 2), (6, 0)]:
        assert shapes.zernike_radial(n, m, np.ones(1))[0] == pytest.approx(1.0)


def test_angular_part():
    x = np.array([1.0, 0.0]); y = np.array([0.0, 1.0])
    assert np.allclose(shapes.zernike(1, 1, x, y), [1, 0])  # tilt x
    assert np.allclose(shapes.zernike(1, -1, x, y), [0, 1])  # tilt y
    assert np.allclose(shapes.zernike(2, 2, x, y), [1, -1])  # astigmatism


def test_orthogonality_on_fine_grid():
    n = 400
    x, y = shapes.actuator_coords(n, n)
    inside = np.hypot(x, y) <= 1
    modes = [(1, 1), (1, -1), (2, 0), (2, 2), (3, 1), (4, 0)]
    vals = [shapes.zernike(a, b, x, y)[inside] for a, b in modes]
    for i in range(len(vals)):
        for j in range(i + 1, len(vals)):
            c = np.dot(vals[i], vals[j]) / np.sqrt(np.dot(vals[i], vals[i]) * np.dot(vals[j], vals[j]))
            assert abs(c) < 0.01, (modes[i], modes[j], c)


def test_bad_modes():
    for text in ("2,1", "1,2", "x", "0", "-3", "2,", "9999"):
        with pytest.raises(ValueError):
            shapes.parse_mode(text)
    assert shapes.parse_mode("4,-2") == (4, -2)


# Noll (1976), table 1: j -> (n, m); even j are cos terms (m > 0), odd j sin terms (m < 0)
NOLL = {1: (0, 0), 2: (1, 1), 3: (1, -1), 4: (2, 0), 5: (2, -2), 6: (2, 2), 7: (3, -1), 8: (3, 1),
        9: (3, -3), 10: (3, 3), 11: (4, 0), 12: (4, 2), 13: (4, -2), 14: (4, 4), 15: (4, -4),
        16: (5, 1), 17: (5, -1), 18: (5, 3), 19: (5, -3), 20: (5, 5), 21: (5, -5), 22: (6, 0)}


def test_noll_index():
    for j, nm in NOLL.items():
        assert shapes.noll_to_nm(j) == nm, j
        assert shapes.parse_mode(str(j)) == nm
    # every (n, m) up to n = 12 exactly once, in order of n
    seen = [shapes.noll_to_nm(j) for j in range(1, 92)]
    assert len(set(seen)) == 91 and [n for n, _ in seen] == sorted(n for n, _ in seen)
    assert all((n - abs(m)) % 2 == 0 and abs(m) <= n for n, m in seen)


def test_shape_file_round_trip(tmp_path):
    rows = [{"node": n, "channel": ch, "x": ch * 0.1, "y": -n / 3, "target": 0.1 + ch / 7e3,
             "achieved": 0.1 + ch / 7e3 - 2 ** -20, "state": "HOLD", "stop_reason": "CONVERGED"}
            for n in (0, 2) for ch in range(20)]
    rows[3]["achieved"] = None  # a node that could not say
    for name in ("s.csv", "s.json"):
        shapes.save_shape(tmp_path / name, rows)
        assert shapes.load_shape(tmp_path / name) == rows
    with pytest.raises(ValueError, match="a shape file is .csv or .json"):
        shapes.save_shape(tmp_path / "s.txt", rows)


@pytest.mark.parametrize("text, err", [
    ("node,channel\n0,1\n", "lacks node, channel or target"),
    ("node,channel,target\n0,x,0.1\n", "channel 'x' is not a number"),
    ("node,channel,target\n0,1,nan\n", "target 'nan' is not a number"),
    ("node,channel,target\n", "no channel in it"),
])
def test_shape_file_errors(tmp_path, text, err):
    (tmp_path / "s.csv").write_text(text)
    with pytest.raises(ValueError, match=err):
        shapes.load_shape(tmp_path / "s.csv")
    (tmp_path / "s.json").write_text('{"channels": 5}')
    with pytest.raises(ValueError, match="not a shape file"):
        shapes.load_shape(tmp_path / "s.json")


def test_map_offset_outside_disk():
    t = shapes.zernike_map(2, 0, 16, 16, amplitude=0.1, offset=0.05)
    assert t.shape == (256,)
    assert t[0] == pytest.approx(0.05)  # corner is outside the disk
    centre = t.reshape(16, 16)[7:9, 7:9]
    assert np.all(centre < 0.05 - 0.09)  # Z_2^0 ~ -1 in the middle
    ext = shapes.zernike_map(2, 0, 16, 16, amplitude=0.1, outside="extend")
    assert ext[0] > 0.1


def test_flat_and_file(tmp_path):
    assert np.all(shapes.flat_map(4, 0.2) == 0.2)
    a = np.arange(256).reshape(16, 16) / 1000
    np.save(tmp_path / "m.npy", a)
    assert np.allclose(shapes.file_map(tmp_path / "m.npy", 256), a.ravel())
    (tmp_path / "m.csv").write_text("\n".join(",".join(str(v) for v in row) for row in a))
    assert np.allclose(shapes.file_map(tmp_path / "m.csv", 256), a.ravel())
    with pytest.raises(ValueError):
        shapes.file_map(tmp_path / "m.npy", 100)
