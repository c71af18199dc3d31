"""Piece-by-piece processing of a long encoder record gives what the whole-record functions give."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.processing.encoder import compensate_teeth, edge_angles, estimate_tooth_errors
from torsionlab.processing.pieces import shaft_pieces, survey_record, torsional_pieces
from torsionlab.processing.torsional import mean_rotation, torsional_vibration


def runup_edges(*, ppr: int, missing: tuple[int, ...] = (), defects: bool, seed: int = 3):
    """Edges of a wheel with tooth errors accelerating 1000 -> 3000 rpm with a 2nd-order
    vibration; optionally with dropouts and double triggers."""
    rng = np.random.default_rng(seed)
    revolutions = 300
    position = np.arange(revolutions * ppr)
    geometry = rng.normal(0, 2e-3, ppr)
    geometry[ppr // 3] += np.deg2rad(0.5)  # a butt joint
    angle = 2 * np.pi * position / ppr + geometry[position % ppr] - geometry[0]
    # angle(t) = w0 t + a t^2 / 2 + vibration: solve for t at each tooth angle
    w0, a = 1000 * np.pi / 30, 40.0
    nominal = 2 * np.pi * position / ppr
    t = (-w0 + np.sqrt(w0**2 + 2 * a * angle)) / a
    t -= 1e-3 * np.sin(2 * nominal) / (w0 + a * t)  # vibration: teeth early or late
    keep = ~np.isin(position % ppr, missing)
    t = t[keep]
    if defects:
        t = np.delete(t, rng.choice(t.size, 30, replace=False))
        extra = rng.choice(t.size - 1, 15, replace=False)
        t = np.sort(np.concatenate([t, t[extra] + 0.1 * (t[extra + 1] - t[extra])]))
    return t


@pytest.mark.parametrize(
    ("ppr", "missing", "defects"),
    [(60, (), False), (60, (), True), (60, (58, 59), True), (36, (34, 35), False)],
)
def test_pieces_match_the_whole_record(ppr, missing, defects):
    edges = runup_edges(ppr=ppr, missing=missing, defects=defects)
    whole = edge_angles(edges, ppr=ppr, missing_teeth=missing)

    def pieces():
        chunks = np.array_split(edges, 23)  # uneven chunks, not aligned with anything
        return shaft_pieces(chunks, ppr=ppr, missing_teeth=missing, piece_edges=2500)

    parts = list(pieces())
    assert len(parts) >= 4
    for name in ("t", "angle", "tooth"):
        np.testing.assert_array_equal(
            np.concatenate([getattr(p, name) for p in parts]), getattr(whole, name), err_msg=name
        )
    assert sum(p.dropouts for p in parts) == whole.dropouts
    assert sum(p.double_triggers for p in parts) == whole.double_triggers
    if defects:
        assert whole.dropouts >= 30 and whole.double_triggers >= 15

    exclude = (2, 4)
    survey = survey_record(pieces(), exclude_orders=exclude, keep_every=7)
    errors = survey.errors
    np.testing.assert_allclose(
        errors, estimate_tooth_errors(whole, exclude_orders=exclude), rtol=0, atol=1e-12
    )

    compensated = compensate_teeth(whole, errors)
    grid, smooth_t = mean_rotation(compensated)
    t, theta = torsional_vibration(compensated)
    torsional = list(torsional_pieces(pieces(), errors=errors))
    got_grid = np.concatenate([p.grid for p in torsional])
    got_smooth = np.concatenate([p.smooth_t for p in torsional])
    got_t = np.concatenate([p.t for p in torsional])
    got_theta = np.concatenate([p.theta for p in torsional])
    # the whole record keeps a little more at its very end (a short last piece is left out)
    n = got_grid.size
    assert n > grid.size - 3 * ppr
    np.testing.assert_allclose(got_grid, grid[:n], rtol=0, atol=1e-9)
    np.testing.assert_allclose(got_smooth, smooth_t[:n], rtol=0, atol=1e-10)
    m = got_t.size
    np.testing.assert_array_equal(got_t, t[:m])
    np.testing.assert_allclose(got_theta, theta[:m], rtol=0, atol=1e-9)
    assert np.all(np.diff(got_grid) > 0) and np.all(np.diff(got_t) > 0)
    # the survey's mean rotation: every 7th pitch of the uncompensated record's, which the
    # smoothing over whole revolutions makes the compensated one's
    every = np.rint(grid[:n] / (2 * np.pi / ppr)).astype(int) % 7 == 0
    k = every.sum()
    speed = np.interp(survey.smooth_t[:k], smooth_t, grid)  # compensated angle at those times
    # equal to second order in the tooth errors; a dropout's bridge differs a little
    np.testing.assert_allclose(speed, survey.grid[:k], rtol=0, atol=2e-4)  # rad: 0.01 degree
    omega = np.gradient(survey.grid[:k], survey.smooth_t[:k])
    true_omega = np.interp(survey.smooth_t[:k], smooth_t, np.gradient(grid, smooth_t))
    np.testing.assert_allclose(omega[1:-1], true_omega[1:-1], rtol=1e-5)


def test_too_few_edges_is_an_error():
    from torsionlab.errors import ProcessingError

    with pytest.raises(ProcessingError, match="3 edge times"):
        list(shaft_pieces([np.array([0.0, 1.0])], ppr=60))
    with pytest.raises(ProcessingError, match="revolutions"):
        list(torsional_pieces(shaft_pieces([np.arange(200) / 1000.0], ppr=60)))


def test_repairs_of_a_short_last_piece_are_counted():
    """A last piece too short to smooth still reports its dropouts (review finding)."""
    edges = np.arange(60 * 100) / 60 / 25.0
    edges = np.delete(edges, [100, edges.size - 20])  # a dropout early and one in the last piece
    pieces = list(torsional_pieces(shaft_pieces([edges], ppr=60, piece_edges=60 * 90)))
    assert sum(p.dropouts for p in pieces) == 2


def test_pieces_share_the_grid_out_whatever_errors_each_was_compensated_with():
    """A live view estimates the tooth errors again with every piece (in place): the pieces'
    own grid points still follow one another, each pitch once."""
    ppr = 60
    edges = runup_edges(ppr=ppr, defects=False)
    errors = np.zeros(ppr)
    rng = np.random.default_rng(0)

    def refining(pieces):
        for piece in pieces:
            errors[:] = rng.normal(0.0, 2e-3, ppr)  # a new estimate before each piece
            yield piece

    chunks = np.array_split(edges, 40)
    pieces = torsional_pieces(
        refining(shaft_pieces(chunks, ppr=ppr, piece_edges=10 * ppr)), errors=errors
    )
    grid = np.concatenate([p.grid for p in pieces])
    steps = np.rint(np.diff(grid) / (2 * np.pi / ppr))
    assert grid.size > 200 * ppr and np.all(steps == 1)
