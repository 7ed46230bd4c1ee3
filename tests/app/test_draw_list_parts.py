"""The draw list collects runs of lines (a workspace outline, the ellipsoid) as arrays, in the
order they were added among single lines, and mesh instances per configuration as arrays."""

import numpy as np

from app.view.scene_view import _Parts


def test_single_lines_and_runs_keep_their_order_colour_width_and_layer() -> None:
    p = _Parts()
    p.line(np.zeros(3), np.ones(3), (1.0, 0.0, 0.0, 1.0), 2.0, False)
    run = np.arange(12, dtype=float).reshape(2, 2, 3)
    p.segments(run, (0.0, 1.0, 0.0, 0.5), 1.5, True)
    p.segments(np.zeros((0, 2, 3)), (0.0, 0.0, 1.0, 1.0), 9.0, False)  # nothing
    p.line(np.full(3, 2.0), np.full(3, 3.0), (0.0, 0.0, 1.0, 1.0), 3.0, True)
    seg, rgba, width, top = p.line_arrays()
    assert seg.shape == (4, 2, 3) and seg.dtype == np.float32
    np.testing.assert_array_equal(seg[0], [np.zeros(3), np.ones(3)])
    np.testing.assert_array_equal(seg[1:3], run)
    np.testing.assert_array_equal(seg[3], [np.full(3, 2.0), np.full(3, 3.0)])
    np.testing.assert_array_equal(rgba[:, 1], [0.0, 1.0, 1.0, 0.0])
    np.testing.assert_array_equal(width, [2.0, 1.5, 1.5, 3.0])
    np.testing.assert_array_equal(top, [False, True, True, True])


def test_no_lines_and_no_meshes_give_empty_arrays_of_the_right_shape() -> None:
    seg, rgba, width, top = _Parts().line_arrays()
    assert seg.shape == (0, 2, 3) and rgba.shape == (0, 4) and width.shape == (0,) and top.dtype == bool
    idx, T, c, v = _Parts().mesh_arrays()
    assert idx.shape == (0,) and T.shape == (0, 4, 4) and c.shape == (0, 4) and v.shape == (0,)
