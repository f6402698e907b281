"""Layout files (node, channel -> x, y) and the pupil they give Zernike modes."""
import numpy as np
import pytest

from remnant import layout, shapes


def test_one_node_grid_is_the_per_node_grid_of_shapes():
    lay = layout.grid([3], 256)
    assert len(lay) == 256 and lay.nodes() == [3]
    u, v = lay.pupil()
    x, y = shapes.actuator_coords(16, 16)
    assert np.allclose(u, x) and np.allclose(v, y)
    lay = layout.grid([0], 64, rows=4)  # 4 x 16
    x, y = shapes.actuator_coords(4, 16)
    assert np.allclose(lay.pupil()[0], x) and np.allclose(lay.pupil()[1], y)


def test_four_nodes_tile_a_32_by_32_mirror():
    lay = layout.grid([0, 1, 2, 3], 256)
    assert len(lay) == 1024
    pos = set(zip(lay.x.astype(int), lay.y.astype(int)))
    assert len(pos) == 1024 and {p[0] for p in pos} == set(range(32))
    # node 1 sits right of node 0, node 2 below it; channel 0 is each block's top left
    first = {int(n): (lay.x[i], lay.y[i]) for i, (n, c) in enumerate(zip(lay.node, lay.channel)) if c == 0}
    assert first == {0: (0, 0), 1: (16, 0), 2: (0, -16), 3: (16, -16)}
    u, v = lay.pupil()
    assert np.hypot(u, v).max() == pytest.approx(np.hypot(31 / 32, 31 / 32))


def test_mirror_wide_defocus_is_one_shape_not_four():
    lay = layout.grid([0, 1, 2, 3], 256)
    t = shapes.zernike_at(2, 0, *lay.pupil(), amplitude=0.1)
    node0 = t[lay.of_node(0)].reshape(16, 16)
    # the mirror's centre is node 0's bottom-right corner: lowest there, not in node 0's middle
    assert node0[15, 15] == t.min() and node0[8, 8] > node0[15, 15]
    per_node = shapes.zernike_map(2, 0, 16, 16, amplitude=0.1)
    assert not np.allclose(node0.ravel(), per_node)


def test_file_round_trip_and_order(tmp_path):
    lay = layout.grid([1, 4], 12)
    layout.write(tmp_path / "l.csv", lay)
    back = layout.read(tmp_path / "l.csv")
    for k in ("node", "channel", "x", "y"):
        assert np.array_equal(getattr(back, k), getattr(lay, k))
    (tmp_path / "m.csv").write_text("# a comment\ny,x,channel,node,name\n1.5,2,0,7,a\n-1,0.25,3,7,b\n")
    m = layout.read(tmp_path / "m.csv")
    assert list(m.node) == [7, 7] and list(m.x) == [2, 0.25] and list(m.of_node(7)) == [0, 1]


@pytest.mark.parametrize("text, err", [
    ("node,channel,x\n0,0,1\n", "missing y"),
    ("node,channel,x,y\n", "no actuator"),
    ("node,channel,x,y\n0,0,1,1\n0,0,2,2\n", "node 0 channel 0 appears 2 times"),
    ("node,channel,x,y\n16,0,1,1\n", "node numbers must be 0..15"),
    ("node,channel,x,y\n0,1024,1,1\n", "channel numbers must be 0..1023"),
    ("node,channel,x,y\n0,0,inf,1\n", "positions must be finite"),
    ("node,channel,x,y\n0,0,a,1\n", "line 2 of the data is not node,channel,x,y numbers"),
])
def test_bad_layout_files(tmp_path, text, err):
    (tmp_path / "l.csv").write_text(text)
    with pytest.raises(ValueError, match=err):
        layout.read(tmp_path / "l.csv")


def test_grid_rows_must_divide():
    with pytest.raises(ValueError, match="256 channels do not fill 3 rows"):
        layout.grid([0], 256, rows=3)
