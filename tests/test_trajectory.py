"""Trajectory planning through the Python API, against independent references:
numpy polynomial evaluation of the degree-9 shape, finite differences
(numpy.gradient), the closed-form time scaling, a hand CSV parser."""

from __future__ import annotations

import csv
import io
import math
import pickle
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import Polynomial

import rackfeeder as rf

S = Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])
PAPER = dict(v_y=2.0, a_y=6.0, j_y=60.0, v_x=1.5, a_x=6.0, j_x=60.0)


def shape_peaks_reference() -> list[float]:
    """c_k = max |s^(k)| from the real roots of s^(k+1) in [0, 1] and the ends."""
    out = []
    for k in range(1, 6):
        d = S.deriv(k)
        r = d.deriv().roots()
        r = r[np.abs(r.imag) < 1e-9].real
        cand = np.concatenate([r[(r >= 0) & (r <= 1)], [0.0, 1.0]])
        out.append(float(np.max(np.abs(d(cand)))))
    return out


def reference_eval(move: rf.Move, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position and derivatives of one move from the numpy polynomial."""
    T = move.duration
    tau = np.clip((t - move.t_start) / T, 0.0, 1.0)
    (y0, x0), (y1, x1) = move.start, move.end
    y = np.stack(
        [y0 + (y1 - y0) * S(tau)] + [(y1 - y0) * S.deriv(k)(tau) / T**k for k in range(1, 6)],
        axis=-1,
    )
    x = np.stack(
        [x0 + (x1 - x0) * S(tau)] + [(x1 - x0) * S.deriv(k)(tau) / T**k for k in range(1, 3)],
        axis=-1,
    )
    return y, x


def min_time_reference(d: float, v: float, a: float, j: float) -> float:
    c1, c2, c3 = shape_peaks_reference()[:3]
    d = abs(d)
    return max(c1 * d / v, math.sqrt(c2 * d / a), (c3 * d / j) ** (1 / 3))


@pytest.fixture(scope="module")
def paper() -> rf.Trajectory:
    return rf.scenarios.paper(rf.Params.lab_rig())


@pytest.fixture(scope="module")
def mixed() -> rf.Trajectory:
    lim = rf.Limits(v_y=2.0, a_y=6.0, j_y=60.0, v_x=1.5, a_x=4.0, j_x=30.0)
    wp = [(0.0, 0.3), (2.0, 0.4), (2.05, 0.41), (2.05, 1.6), (0.3, 0.2), (0.3, 0.2), (-0.5, 0.2)]
    return rf.plan_moves(wp, limits=lim, dwell=[0.2, 0.5, 0.0, 0.3, 1.0, 0.4, 0.25], ts=0.002)


def test_shape_constants():
    ref = shape_peaks_reference()
    np.testing.assert_allclose(rf.trajectory.SHAPE_PEAKS, ref, rtol=1e-12)
    assert rf.trajectory.SHAPE_PEAKS[0] == 315 / 128
    assert rf.trajectory.SHAPE_PEAKS[2] == 315 / 4
    assert rf.trajectory.SHAPE_PEAKS[1] == pytest.approx(1215 * math.sqrt(7) / 343, rel=1e-15)
    grid = np.linspace(0, 1, 1_000_001)
    for k in range(1, 6):
        assert np.max(np.abs(S.deriv(k)(grid))) == pytest.approx(ref[k - 1], rel=1e-9)
    for tau in np.linspace(0, 1, 101):
        got = rf.trajectory.shape_eval(float(tau))
        want = [S.deriv(k)(tau) for k in range(6)]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-10)
    assert list(rf.trajectory.SHAPE_COEFFS) == list(S.coef)


def test_shapes_and_dtypes(paper):
    n = len(paper)
    assert paper.t.shape == (n,) and paper.y.shape == (n, 6) and paper.x.shape == (n, 3)
    assert paper.t.dtype == np.float64
    np.testing.assert_array_equal(paper.t, np.arange(n) * 0.003)
    assert paper.ts == 0.003
    assert paper.t[-1] >= paper.duration > paper.t[-2]
    # The cached arrays are read-only.
    with pytest.raises(ValueError):
        paper.y[0, 0] = 1.0


def test_samples_match_the_numpy_polynomial(paper, mixed):
    for traj in (paper, mixed):
        t, y, x = traj.t, traj.y, traj.x
        active = np.zeros(len(t), dtype=bool)
        for m in traj.moves:
            if m.duration == 0:
                continue
            inside = (t >= m.t_start) & (t < m.t_end)
            active |= inside
            ry, rx = reference_eval(m, t[inside])
            scale_y = np.maximum(np.max(np.abs(ry), axis=0), 1.0)
            scale_x = np.maximum(np.max(np.abs(rx), axis=0), 1.0)
            assert np.all(np.abs(y[inside] - ry) <= 1e-10 * scale_y)
            assert np.all(np.abs(x[inside] - rx) <= 1e-10 * scale_x)
        # At rest elsewhere.
        assert np.all(y[~active, 1:] == 0) and np.all(x[~active, 1:] == 0)


def test_derivative_channels_against_numpy_gradient(paper, mixed):
    for traj in (paper, mixed):
        ts = traj.ts
        # Exclude samples whose stencil straddles a move boundary (5th derivative jumps).
        edges = np.array([tm for m in traj.moves for tm in (m.t_start, m.t_end)])
        near = np.any(np.abs(traj.t[:, None] - edges[None, :]) <= 2 * ts, axis=1)
        for cols, arr in (((0, 1, 2, 3, 4), traj.y), ((0, 1), traj.x)):
            for i in cols:
                g = np.gradient(arr[:, i], ts)
                err = np.abs(g - arr[:, i + 1])[1:-1][~near[1:-1]]
                assert np.max(err) <= 2e-3 * np.max(np.abs(arr[:, i + 1])), (i, np.max(err))


def test_boundary_derivatives_vanish(paper, mixed):
    for traj in (paper, mixed):
        for m in traj.moves:
            if m.duration == 0:
                continue
            for t in (m.t_start, m.t_end):
                assert np.all(traj.eval_y(t)[1:5] == 0.0)
                assert np.all(traj.eval_x(t)[1:] == 0.0)
                # Continuity: just beside the end, |y_k| <= h * max|y_(k+1)|.
                h = 1e-9
                # (The neighbour may be the next move when the dwell is 0.)
                bound = h * np.max(np.abs(traj.y), axis=0)
                for s in (t - h, t + h):
                    assert np.all(np.abs(traj.eval_y(s)[1:5]) <= 1.1 * bound[2:6])
            np.testing.assert_array_equal(traj.eval_y(m.t_end)[0], m.end[0])
            np.testing.assert_array_equal(traj.eval_x(m.t_end)[0], m.end[1])


def test_limits_respected_and_tight(mixed):
    lim = mixed.limits
    assert lim == rf.Limits(v_y=2.0, a_y=6.0, j_y=60.0, v_x=1.5, a_x=4.0, j_x=30.0)
    bound = lim.to_dict()
    bindings = set()
    for m in mixed.moves:
        if m.duration == 0:
            assert m.binding is None
            continue
        tt = np.linspace(m.t_start, m.t_end, 20001)
        ry, rx = reference_eval(m, tt)
        peaks = {
            "v_y": np.max(np.abs(ry[:, 1])),
            "a_y": np.max(np.abs(ry[:, 2])),
            "j_y": np.max(np.abs(ry[:, 3])),
            "v_x": np.max(np.abs(rx[:, 1])),
            "a_x": np.max(np.abs(rx[:, 2])),
        }
        for k, v in peaks.items():
            assert v <= bound[k] * (1 + 1e-12), (m, k, v)
        # Tight: the binding limit is attained (analytic peak; the dense grid to 1e-6).
        assert m.peaks()[m.binding] == pytest.approx(bound[m.binding], rel=1e-6)
        if m.binding in peaks:
            assert peaks[m.binding] == pytest.approx(bound[m.binding], rel=1e-6)
        bindings.add(m.binding)
        # The duration is the closed-form minimum of the slower axis.
        (y0, x0), (y1, x1) = m.start, m.end
        want = max(
            min_time_reference(y1 - y0, lim.v_y, lim.a_y, lim.j_y),
            min_time_reference(x1 - x0, lim.v_x, lim.a_x, lim.j_x),
        )
        assert m.duration == pytest.approx(want, rel=1e-12)
    assert len(bindings) >= 3, bindings
    # Sampled channels respect the limits too.
    assert np.max(np.abs(mixed.y[:, 1])) <= lim.v_y * (1 + 1e-12)
    assert np.max(np.abs(mixed.y[:, 2])) <= lim.a_y * (1 + 1e-12)
    assert np.max(np.abs(mixed.y[:, 3])) <= lim.j_y * (1 + 1e-12)
    assert np.max(np.abs(mixed.x[:, 1])) <= lim.v_x * (1 + 1e-12)
    assert np.max(np.abs(mixed.x[:, 2])) <= lim.a_x * (1 + 1e-12)


def test_synchronous_start_and_end(paper):
    t, y, x = paper.t, paper.y, paper.x
    moving_y = np.abs(y[:, 1]) > 0
    moving_x = np.abs(x[:, 1]) > 0
    np.testing.assert_array_equal(moving_y, moving_x)
    for m in paper.moves:
        inside = (t > m.t_start) & (t < m.t_end)
        assert np.all(moving_y[inside])
        # Same normalised progress on both axes.
        (y0, x0), (y1, x1) = m.start, m.end
        np.testing.assert_allclose(
            (y[inside, 0] - y0) / (y1 - y0), (x[inside, 0] - x0) / (x1 - x0), atol=1e-12
        )


def test_paper_scenario_figures(paper):
    moves = paper.moves
    assert len(moves) == 4
    T = 315 / 128 * 1.5 / 2.0
    for m in moves:
        assert m.duration == T == pytest.approx(1.85, abs=0.01)
        assert m.binding == "v_y"
        assert m.peak_speed == pytest.approx(math.hypot(2.0, 315 / 128 * 1.08 / T), rel=1e-12)
    assert [m.t_start for m in moves] == pytest.approx([1.0, 2.0 + T, 3.0 + 2 * T, 4.0 + 3 * T])
    assert paper.duration == pytest.approx(5.0 + 4 * T)
    assert paper.peak_speed() == pytest.approx(2.4645, abs=1e-4)
    assert paper.peak_speed() == pytest.approx(2.5, abs=0.05)
    assert paper.y[0, 0] == 0.0 and paper.x[0, 0] == pytest.approx(0.45)
    assert moves[0].end == pytest.approx((1.5, 0.85 * 1.8))
    # scenarios.paper accepts anything with .l, a number, or None (lab beam).
    other = rf.scenarios.paper(SimpleNamespace(l=2.0))
    assert other.moves[0].end == pytest.approx((1.5, 1.7))
    assert other.moves[0].binding == "v_x"  # l > 1.875 m: the vertical axis is slower
    np.testing.assert_array_equal(rf.scenarios.paper(1.8).y, paper.y)
    np.testing.assert_array_equal(rf.scenarios.paper().x, paper.x)
    assert len(rf.scenarios.paper(ts=0.001)) > 3 * len(paper) - 5
    with pytest.raises(TypeError):
        rf.scenarios.paper("1.8")
    with pytest.raises(rf.ParameterError, match="beam length"):
        rf.scenarios.paper(SimpleNamespace(l=-1.0))


def test_eval_and_rest(paper):
    end = paper.moves[-1].end
    beyond = paper.eval_y(paper.duration + 35 * paper.ts)
    np.testing.assert_array_equal(beyond, [end[0], 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(paper.eval_x(1e3), [end[1], 0, 0])
    many = paper.eval_y(paper.t[:50])
    assert many.shape == (50, 6)
    np.testing.assert_array_equal(many, paper.y[:50])
    assert paper.eval_x(np.array([0.1, 0.2])).shape == (2, 3)
    with pytest.raises(ValueError, match="finite"):
        paper.eval_y(float("nan"))
    mask = paper.rest_mask()
    assert mask.dtype == bool and mask.shape == paper.t.shape
    m0, m1 = paper.moves[0], paper.moves[1]
    t = paper.t
    assert np.all(mask[t < m0.t_start])
    assert not np.any(mask[(t >= m0.t_start) & (t < m0.t_end + 0.5)])
    assert np.all(mask[(t >= m0.t_end + 0.5) & (t < m1.t_start)])
    assert np.count_nonzero(paper.rest_mask(0.0)) > np.count_nonzero(mask)


def test_moves_unpack_like_tuples(paper):
    m = paper.moves[0]
    a, b = m
    assert (a, b) == (m.t_start, m.t_end) == (m[0], m[1]) == (m[-2], m[-1])
    assert len(m) == 2
    with pytest.raises(IndexError):
        m[2]
    assert "binding='v_y'" in repr(m)


def test_dwells_and_zero_moves():
    lim = rf.Limits.paper()
    traj = rf.plan_moves([(0.0, 0.5)], limits=lim, dwell=0.5, ts=0.003)
    assert traj.moves == [] and len(traj) == math.ceil(0.5 / 0.003) + 1
    assert np.all(traj.y[:, 0] == 0.0) and np.all(traj.x[:, 0] == 0.5)
    traj = rf.plan_moves([(0.0, 0.5), (0.0, 0.5), (1.0, 0.5)], limits=lim, dwell=[0.1, 0.2, 0.3])
    m0, m1 = traj.moves
    assert m0.duration == 0 and m0.binding is None and m0.t_start == 0.1
    assert m1.t_start == pytest.approx(0.3) and traj.duration == pytest.approx(m1.t_end + 0.3)
    assert np.all(traj.x[:, 1:] == 0)  # Δx = 0: the vertical axis rests
    t, b = rf.trajectory.min_move_time((0.0, 0.0), (1.5, 1.8))
    assert b == "v_x" and t == pytest.approx(315 / 128 * 1.8 / 1.5)
    assert rf.trajectory.min_move_time((1.0, 1.0), (1.0, 1.0)) == (0.0, None)
    # Default limits and dwell are the paper's.
    d = rf.plan_moves([(0.0, 0.45), (1.5, 1.53)])
    assert d.limits == rf.Limits() == rf.Limits.paper() and d.moves[0].t_start == 1.0


def test_csv_round_trip_bit_exact(tmp_path, mixed, paper):
    for traj in (paper, mixed):
        path = tmp_path / "traj.csv"
        traj.to_csv(path)
        back = rf.read_trajectory_csv(path)
        for a, b in ((traj.t, back.t), (traj.y, back.y), (traj.x, back.x)):
            np.testing.assert_array_equal(a.view(np.int64), b.view(np.int64))
        assert [tuple(m) for m in back.moves] == [tuple(m) for m in traj.moves]
        assert back.moves == traj.moves and back.limits == traj.limits and back.has_plan
        assert back.to_csv_string() == traj.to_csv_string() == path.read_text()
        # Independent parse of the same file with the csv module.
        rows = [
            r for r in csv.reader(io.StringIO(path.read_text())) if r and not r[0].startswith("#")
        ]
        assert rows[0] == ["t", "y", "y1", "y2", "y3", "y4", "y5", "x", "x1", "x2"]
        data = np.array([[float(v) for v in r] for r in rows[1:]])
        np.testing.assert_array_equal(data[:, 0], traj.t)
        np.testing.assert_array_equal(data[:, 1:7], traj.y)
        np.testing.assert_array_equal(data[:, 7:], traj.x)
        # Pickle goes through the CSV text.
        again = pickle.loads(pickle.dumps(traj))
        np.testing.assert_array_equal(again.y, traj.y)
    assert pickle.loads(pickle.dumps(rf.Limits(v_y=1.0))) == rf.Limits(v_y=1.0)


def test_csv_without_metadata_and_from_arrays(mixed):
    lines = mixed.to_csv_string().splitlines()
    plain = "\n".join(line for line in lines if not line.startswith("#"))
    back = rf.trajectory_from_csv_string(plain)
    assert not back.has_plan and back.moves == []
    np.testing.assert_array_equal(back.y, mixed.y)
    mid = 0.5 * (back.t[10] + back.t[11])
    np.testing.assert_allclose(back.eval_x(mid), 0.5 * (mixed.x[10] + mixed.x[11]))
    arr = rf.Trajectory.from_arrays(mixed.t, mixed.y, mixed.x)
    np.testing.assert_array_equal(arr.x, mixed.x)
    assert arr.ts == mixed.t[1] - mixed.t[0]
    with pytest.raises(ValueError, match=r"shape \(\d+, 6\)"):
        rf.Trajectory.from_arrays(mixed.t, mixed.x, mixed.x)
    bad_t = mixed.t.copy()
    bad_t[5] += 1e-4
    with pytest.raises(ValueError, match="non-uniform"):
        rf.Trajectory.from_arrays(bad_t, mixed.y, mixed.x)


HEADER = "t,y,y1,y2,y3,y4,y5,x,x1,x2\n"
ROW0 = "0.0,0,0,0,0,0,0,0,0,0\n"


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("", r"line 1: no header"),
        ("t,y,y1\n" + ROW0, r"line 1: header has 3 columns"),
        ("t,y,y1,y2,y3,y4,y5,x,x1,x3\n" + ROW0, r"line 1, column x2"),
        (HEADER + ROW0 + "0.1,0,0,0,abc,0,0,0,0,0\n", r"line 3, column y3: cannot parse \"abc\""),
        (HEADER + ROW0 + "0.1,0,0,0,0,0,0,nan,0,0\n", r"line 3, column x: non-finite"),
        (HEADER + ROW0 + "0.1,0,0,0,0,0,0,0,0\n", r"line 3: 9 fields"),
        (
            HEADER + ROW0 + "0.1,0,0,0,0,0,0,0,0,0\n0.3,0,0,0,0,0,0,0,0,0\n",
            r"line 4, column t: non-uniform",
        ),
        (HEADER, r"no data rows"),
        (
            "# limits v_y=0 a_y=6 j_y=60 v_x=1.5 a_x=6 j_x=60\n" + HEADER + ROW0,
            r"line 1, column v_y",
        ),
        ("# rackfeeder-trajectory version=7\n" + HEADER + ROW0, r"line 1, column version"),
    ],
)
def test_malformed_csv_names_line_and_column(tmp_path, text, pattern):
    with pytest.raises(ValueError, match=pattern):
        rf.trajectory_from_csv_string(text)
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=pattern):
        rf.read_trajectory_csv(path)


def test_csv_sample_edits_are_caught(paper):
    lines = paper.to_csv_string().splitlines()
    header = lines.index("t,y,y1,y2,y3,y4,y5,x,x1,x2")
    k = 600
    fields = lines[header + 1 + k].split(",")
    fields[8] = repr(float(fields[8]) + 1e-3)  # the x1 column
    lines[header + 1 + k] = ",".join(fields)
    with pytest.raises(ValueError, match=rf"line {header + 2 + k}, column x1: .*disagrees"):
        rf.trajectory_from_csv_string("\n".join(lines))


def test_file_errors(tmp_path, paper):
    with pytest.raises(OSError):
        rf.read_trajectory_csv(tmp_path / "missing.csv")
    with pytest.raises(OSError):
        paper.to_csv(tmp_path / "no" / "such" / "dir.csv")


@pytest.mark.parametrize("field", ["v_y", "a_y", "j_y", "v_x", "a_x", "j_x"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_limits_name_the_field(field, value):
    with pytest.raises(rf.ParameterError, match=field):
        rf.Limits(**{**PAPER, field: value})
    assert issubclass(rf.ParameterError, ValueError)


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        (dict(waypoints=[]), "at least one waypoint"),
        (dict(waypoints=[(0.0, 0.0), (1.0, float("nan"))]), r"waypoint 1: x = NaN"),
        (dict(waypoints=[(0.0, 0.0, 0.0)]), r"shape \(N, 2\)"),
        (dict(waypoints=[(0.0, 0.0), (1.0, 1.0)], dwell=-1.0), r"dwell 0 = -1"),
        (
            dict(waypoints=[(0.0, 0.0), (1.0, 1.0)], dwell=[1.0, 2.0, 3.0]),
            r"3 dwell times given for 1 moves",
        ),
        (dict(waypoints=[(0.0, 0.0), (1.0, 1.0)], dwell="long"), r"dwell must be a number"),
        (dict(waypoints=[(0.0, 0.0), (1.0, 1.0)], ts=0.0), r"ts = 0"),
        (dict(waypoints=[(0.0, 0.0), (1.0, 1.0)], ts=float("nan")), r"ts = NaN"),
    ],
)
def test_bad_plan_arguments(kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        rf.plan_moves(**kwargs)


# Coordinates on a nanometre grid: moves below ~1e-300 m would make T^k
# underflow into subnormals, where the limit check loses its precision.
coord = st.integers(-3_000_000_000, 3_000_000_000).map(lambda n: n * 1e-9)
lim_v = st.floats(0.1, 5.0)
lim_a = st.floats(0.5, 20.0)
lim_j = st.floats(5.0, 500.0)


@settings(max_examples=40, deadline=None)
@given(
    wp=st.lists(st.tuples(coord, coord), min_size=2, max_size=4),
    lim=st.tuples(lim_v, lim_a, lim_j, lim_v, lim_a, lim_j),
    dwell=st.floats(0.0, 0.5),
)
def test_property_limits_and_endpoints(wp, lim, dwell):
    limits = rf.Limits(v_y=lim[0], a_y=lim[1], j_y=lim[2], v_x=lim[3], a_x=lim[4], j_x=lim[5])
    traj = rf.plan_moves(wp, limits=limits, dwell=dwell, ts=0.01)
    bound = limits.to_dict()
    for m, (a, b) in zip(traj.moves, zip(wp, wp[1:], strict=False), strict=True):
        assert m.start == a and m.end == b
        if m.duration == 0:
            continue
        peaks = m.peaks()
        for k, v in peaks.items():
            assert v <= bound[k] * (1 + 1e-12)
        assert peaks[m.binding] == pytest.approx(bound[m.binding], rel=1e-9)
        np.testing.assert_array_equal(traj.eval_y(m.t_end)[0], b[0])
    assert traj.y[-1, 0] == wp[-1][0] and traj.x[-1, 0] == wp[-1][1]
