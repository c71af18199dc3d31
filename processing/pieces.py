"""Long encoder records processed piece by piece, in memory that does not grow with the run.

An hour of a 60-tooth wheel at 3000 rpm is eleven million edges; every array
derived from them (angles, teeth, mean rotation, vibration) costs another
90 MB. These functions read the edges in pieces and give the same results as the
whole-record functions:

* :func:`shaft_pieces` turns edge-time chunks into :class:`ShaftAngle` pieces
  that continue one another (one angle and tooth numbering for the record).
  Each piece is counted with the last ``window`` edges of the one before as
  context and the first edges of the next one held back, so double triggers
  and dropouts at a boundary are judged as in one pass; each piece's dropouts
  and removed edges are its own.
* :func:`with_margins` gives each piece joined with the neighbouring edges a
  windowed operation needs on both sides, and which of them are its own.
* :func:`survey_record` estimates the tooth geometry over the whole record
  (:func:`~torsionlab.processing.encoder.pitch_sizes` summed over the pieces)
  and its mean rotation (the speed profile), in one pass.
* :func:`torsional_pieces` gives the mean rotation and the torsional vibration
  of every piece, tooth errors compensated.

The margins are sized for the default smoothing; memory is that of a few
pieces (``piece_edges`` edges each), whatever the record's length.

Examples
--------
>>> import numpy as np
>>> edges = np.arange(60 * 400) / 60 / 25.0  # 400 revolutions at 1500 rpm
>>> chunks = np.array_split(edges, 7)
>>> pieces = list(shaft_pieces(chunks, ppr=60, piece_edges=3000))
>>> angle = np.concatenate([p.angle for p in pieces])
>>> bool(np.allclose(angle, 2 * np.pi / 60 * np.arange(edges.size)))
True
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from torsionlab._validate import positive_int
from torsionlab.errors import ProcessingError
from torsionlab.processing.encoder import (
    ShaftAngle,
    compensate_teeth,
    count_edges,
    pitch_sizes,
    tooth_errors_from_sizes,
)
from torsionlab.processing.torsional import mean_rotation

__all__ = [
    "RecordSurvey",
    "TorsionalPiece",
    "shaft_pieces",
    "survey_record",
    "torsional_pieces",
    "with_margins",
]

#: Edges per piece by default: about 75 s of a 60-tooth wheel at 3500 rpm.
PIECE_EDGES = 1 << 18
#: Fewest revolutions of a piece: more than the margins the default smoothing needs on
#: each side (``2 * 4`` revolutions and two edges, see :func:`torsional_pieces`), so a
#: live view can take pieces this short.
MIN_PIECE_REVOLUTIONS = 10
#: An edge interval this many times as long as both beside it is a pause (a stop, a gap).
PAUSE_FACTOR = 4.0


def _pauses(shaft: ShaftAngle, own: slice) -> np.ndarray:
    """(angle, time) of the edge before each pause among the piece's own intervals."""
    dt = np.diff(shaft.t)
    if dt.size < 3:
        return np.empty((0, 2))
    before = np.concatenate([[np.inf], dt[:-1]])
    after = np.concatenate([dt[1:], [np.inf]])
    long = dt > PAUSE_FACTOR * np.minimum(before, after)
    long[: own.start] = False
    long[max(own.stop - 1, own.start) :] = False
    k = np.flatnonzero(long)
    return np.column_stack([shaft.angle[k], shaft.t[k]])


def shaft_pieces(
    chunks: Iterable[np.ndarray],
    *,
    ppr: int,
    missing_teeth: Sequence[int] = (),
    window: int | None = None,
    piece_edges: int = PIECE_EDGES,
) -> Iterator[ShaftAngle]:
    """Consecutive pieces of a shaft's angle from consecutive chunks of its edge times.

    Parameters
    ----------
    chunks : iterable of numpy.ndarray
        Edge times in s, in order (as :meth:`EncoderReader.iter_chunks` gives them).
    ppr, missing_teeth, window
        As for :func:`~torsionlab.processing.encoder.edge_angles`.
    piece_edges : int
        Edges per piece (all but the last piece have at least this many; at least
        ``MIN_PIECE_REVOLUTIONS`` revolutions).

    Yields
    ------
    ShaftAngle
        Pieces whose ``t``, ``angle`` and ``tooth`` concatenate to what
        :func:`~torsionlab.processing.encoder.edge_angles` gives for the whole record.
    """
    ppr = positive_int("ppr", ppr)
    missing = tuple(sorted(int(m) for m in missing_teeth))
    window = positive_int("window", window) if window is not None else 2 * ppr + 1
    # a piece holds at least the margins the smoothing needs (see torsional_pieces)
    piece_edges = max(
        positive_int("piece_edges", piece_edges), 2 * window, MIN_PIECE_REVOLUTIONS * ppr
    )
    context_t = np.empty(0)
    context_count = np.empty(0, dtype=np.int64)
    tooth_of_first = 0
    referenced = False
    pending: list[np.ndarray] = []
    pending_size = 0
    chunk_iter = iter(chunks)
    final = False
    while not final:
        chunk = next(chunk_iter, None)
        final = chunk is None
        if chunk is not None and chunk.size:
            pending.append(np.asarray(chunk, dtype=np.float64))
            pending_size += chunk.size
        if not final and pending_size < piece_edges + window:
            continue
        if not pending_size:
            break
        raw = np.concatenate(pending)
        if context_t.size == 0 and raw.size < 3:
            raise ProcessingError(f"need at least 3 edge times, got {raw.size}")
        counted = count_edges(
            np.concatenate([context_t, raw]), ppr=ppr, missing_teeth=missing, window=window
        )
        if context_t.size:
            last_known = int(np.searchsorted(counted.t, context_t[-1]))
            if last_known >= counted.t.size or counted.t[last_known] != context_t[-1]:
                raise ProcessingError("edge times go back in time; repair the recording first")
            count = counted.count - counted.count[last_known] + context_count[-1]
        else:
            last_known = -1
            count = counted.count
            tooth_of_first, referenced = counted.tooth_of_first, counted.referenced
        stop = counted.t.size if final else counted.t.size - window
        mine = slice(last_known + 1, stop)
        t, mine_count = counted.t[mine], count[mine]
        if t.size:
            # raw edges up to the last one kept, less those kept: removed in this piece
            seen = int(np.searchsorted(raw, t[-1], side="right"))
            yield ShaftAngle(
                t=t,
                angle=2 * np.pi / ppr * mine_count,
                tooth=(tooth_of_first + mine_count) % ppr,
                ppr=ppr,
                dropouts=int(counted.lost[max(last_known, 0) : stop - 1].sum()),
                double_triggers=seen - t.size,
                referenced=referenced,
            )
            context_t = np.concatenate([context_t, t])[-window:]
            context_count = np.concatenate([context_count, mine_count])[-window:]
            raw = raw[seen:]
        pending, pending_size = ([raw], raw.size) if raw.size else ([], 0)


def _join(pieces: Sequence[ShaftAngle]) -> ShaftAngle:
    """Consecutive pieces as one (counts of the first piece's kind: callers' own)."""
    return replace(
        pieces[0],
        t=np.concatenate([p.t for p in pieces]),
        angle=np.concatenate([p.angle for p in pieces]),
        tooth=np.concatenate([p.tooth for p in pieces]),
    )


def _head(shaft: ShaftAngle, n: int) -> ShaftAngle:
    return replace(shaft, t=shaft.t[:n], angle=shaft.angle[:n], tooth=shaft.tooth[:n])


def _tail(shaft: ShaftAngle, n: int) -> ShaftAngle:
    start = max(0, shaft.t.size - n)
    return replace(shaft, t=shaft.t[start:], angle=shaft.angle[start:], tooth=shaft.tooth[start:])


def with_margins(
    pieces: Iterable[ShaftAngle], margin: int
) -> Iterator[tuple[ShaftAngle, ShaftAngle, slice]]:
    """Each piece with up to ``margin`` edges of its neighbours on both sides.

    Yields
    ------
    (piece, joined, own)
        The piece itself; the piece with its margins (no repair counts of its
        own); the slice of ``joined`` that is the piece.
    """
    margin = positive_int("margin", margin)
    before: ShaftAngle | None = None
    iterator = iter(pieces)
    current = next(iterator, None)
    while current is not None:
        following = next(iterator, None)
        parts = [] if before is None else [_tail(before, margin)]
        parts.append(current)
        if following is not None:
            parts.append(_head(following, margin))
        joined = replace(_join(parts), dropouts=0, double_triggers=0)
        start = 0 if before is None else min(margin, before.t.size)
        yield current, joined, slice(start, start + current.t.size)
        before = current if before is None else _tail(_join([before, current]), margin)
        current = following


def _peek(pieces: Iterable[ShaftAngle]) -> tuple[ShaftAngle | None, Iterator[ShaftAngle]]:
    iterator = iter(pieces)
    first = next(iterator, None)
    return first, iterator if first is None else itertools.chain([first], iterator)


@dataclass(frozen=True)
class RecordSurvey:
    """What one pass over a long record gives: its geometry and its mean rotation.

    Attributes
    ----------
    errors : numpy.ndarray
        Tooth errors, rad (as from
        :func:`~torsionlab.processing.encoder.estimate_tooth_errors`).
    grid, smooth_t : numpy.ndarray
        Mean rotation, every ``keep_every``-th pitch: angle (rad) reached at time
        ``smooth_t`` (s). Tooth errors are integer orders of the shaft, which the
        smoothing over whole revolutions removes, so this is the mean rotation
        of the compensated record too (shifted by the mean correction; equal to
        second order in the tooth errors, and to about 1e-3 of a pitch where a
        dropout was bridged).
    edges : int
        Edges in the record (after repair).
    dropouts : int
        Pulses missing from the record, bridged.
    pauses : numpy.ndarray
        (n, 2) angle (rad) and time (s) of the edge before each pause: an interval
        more than ``PAUSE_FACTOR`` times as long as both intervals beside it (the
        shaft stopped, or the recording has a gap). The mean rotation is left out
        within the smoothing's reach of a pause (it would smear the stop).
    """

    errors: np.ndarray
    grid: np.ndarray
    smooth_t: np.ndarray
    edges: int
    pauses: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    dropouts: int = 0


def survey_record(
    pieces: Iterable[ShaftAngle],
    *,
    exclude_orders: Sequence[int] = (),
    revolutions: int = 4,
    keep_every: int = 1,
    geometry: bool = True,
) -> RecordSurvey:
    """Tooth errors and mean rotation of a whole record, from its pieces.

    Parameters
    ----------
    pieces : iterable of ShaftAngle
        From :func:`shaft_pieces`.
    exclude_orders : sequence of int
        See :func:`~torsionlab.processing.encoder.estimate_tooth_errors`.
    revolutions : int
        Smoothing window of the mean rotation, revolutions.
    keep_every : int
        Keep the mean rotation at every this many pitches (it is smooth over
        ``revolutions``; a few points per revolution describe it).
    geometry : bool
        Estimate the tooth errors; False gives zeros (a wheel too coarse for the
        estimate, see :func:`~torsionlab.processing.encoder.geometry_supported`).

    Raises
    ------
    ProcessingError
        If the record is too short to separate vibration from the mean rotation.
    """
    revolutions = positive_int("revolutions", revolutions)
    keep_every = positive_int("keep_every", keep_every)
    first, iterator = _peek(pieces)
    if first is None:
        raise ProcessingError("no edges to process")
    ppr = first.ppr
    pitch = 2 * np.pi / ppr
    sizes, counts = np.zeros(ppr), np.zeros(ppr)
    edges = 0
    grids: list[np.ndarray] = []
    times: list[np.ndarray] = []
    pauses: list[np.ndarray] = []
    dropouts = 0
    for piece, joined, own in with_margins(iterator, margin=_smoothing_margin(revolutions, ppr)):
        dropouts += piece.dropouts
        if geometry:
            s, c = pitch_sizes(joined, own=own)
            sizes += s
            counts += c
        edges += own.stop - own.start
        pauses.append(_pauses(joined, own))
        mean = _own_mean_rotation(
            joined, _own_span(joined, own), revolutions, first_piece=not grids
        )
        if mean is not None:
            grid, smooth_t, mine = mean
            kept = mine & (np.rint(grid / pitch).astype(np.int64) % keep_every == 0)
            grids.append(grid[kept])
            times.append(smooth_t[kept])
    if edges < 3 * ppr + 1:
        raise ProcessingError(f"need at least 3 revolutions of edges, got {edges}")
    grid, smooth_t = np.concatenate(grids), np.concatenate(times)
    found = np.concatenate(pauses)
    if found.size:
        # the smoothing (twice a triangle of two moving averages over `revolutions`)
        # reaches this far on either side
        reach = 2 * revolutions * 2 * np.pi + pitch
        near = np.zeros(grid.size, dtype=bool)
        for angle in found[:, 0]:
            lo, hi = np.searchsorted(grid, [angle - reach, angle + reach])
            near[lo:hi] = True
        grid, smooth_t = grid[~near], smooth_t[~near]
        if grid.size < 2:
            raise ProcessingError("the record pauses too often to give a speed profile")
    if not geometry:
        return RecordSurvey(
            errors=np.zeros(ppr), grid=grid, smooth_t=smooth_t, edges=edges, pauses=found,
            dropouts=dropouts,
        )  # fmt: skip
    errors = tooth_errors_from_sizes(sizes, counts, exclude_orders=exclude_orders)
    # compensation moves every edge by errors[tooth] - errors[first tooth]: on average
    # over a revolution, the mean rotation by this much
    shift = float(errors.mean() - errors[first.tooth[0]])
    return RecordSurvey(
        errors=errors, grid=grid + shift, smooth_t=smooth_t, edges=edges, pauses=found,
        dropouts=dropouts,
    )  # fmt: skip


def _smoothing_margin(revolutions: int, ppr: int) -> int:
    """Edges on each side the mean rotation needs: it shortens by ``2 * revolutions``
    revolutions of pitches at each end."""
    return 2 * revolutions * ppr + 2


def _own_span(joined: ShaftAngle, own: slice) -> tuple[float, float]:
    """A joined piece's own share of the angle: from its first edge to the next piece's
    (rad). Taken before tooth errors are compensated, the edges' counted angles are
    whole pitches, so neighbouring pieces share each grid point out exactly, whatever
    errors each was compensated with (a live view refines them as it goes)."""
    start = float(joined.angle[own.start])
    stop = float(joined.angle[own.stop]) if own.stop < joined.t.size else np.inf
    return start, stop


def _own_mean_rotation(
    joined: ShaftAngle, span: tuple[float, float], revolutions: int, *, first_piece: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The mean rotation of a joined piece (angle grid, times) and which of its points
    are the piece's own share (``span``, :func:`_own_span`), or None for a last piece
    too short to smooth (the record's end)."""
    try:
        grid, smooth_t = mean_rotation(joined, revolutions=revolutions)
    except ProcessingError:
        if first_piece:
            raise
        return None
    start, stop = span
    keep = (grid >= start - 1e-9) & (grid < stop - 1e-9)
    return grid, smooth_t, keep


@dataclass(frozen=True)
class TorsionalPiece:
    """Mean rotation and torsional vibration of one piece of a shaft's record.

    Attributes
    ----------
    grid, smooth_t : numpy.ndarray
        Mean rotation: angle (rad, whole multiples of the pitch) reached at time
        ``smooth_t`` (s).
    t, theta : numpy.ndarray
        Edge times (s) and torsional angle at them (rad), as from
        :func:`~torsionlab.processing.torsional.torsional_vibration`.
    theta_grid : numpy.ndarray
        The torsional angle at every point of ``grid`` (rad), interpolated between
        edges: even in angle whatever dropouts or missing teeth the wheel has, as
        order analysis needs it.
    dropouts, double_triggers : int
        This piece's repairs.
    """

    grid: np.ndarray
    smooth_t: np.ndarray
    t: np.ndarray
    theta: np.ndarray
    theta_grid: np.ndarray
    dropouts: int
    double_triggers: int


def torsional_pieces(
    pieces: Iterable[ShaftAngle],
    *,
    errors: np.ndarray | None = None,
    revolutions: int = 4,
) -> Iterator[TorsionalPiece]:
    """Mean rotation and torsional vibration of a long record, piece by piece.

    Parameters
    ----------
    pieces : iterable of ShaftAngle
        The record's pieces (from :func:`shaft_pieces`).
    errors : numpy.ndarray, optional
        Tooth errors to compensate (from :func:`survey_record`).
    revolutions : int
        Smoothing window of the mean rotation, revolutions.

    Yields
    ------
    TorsionalPiece
        Consecutive pieces; concatenated, they are what the whole-record
        functions give (a last piece too short to smooth on its own is left out,
        as the whole-record functions leave out the record's last revolutions).

    Raises
    ------
    ProcessingError
        If the record is too short to separate vibration from the mean rotation.
    """
    revolutions = positive_int("revolutions", revolutions)
    first, iterator = _peek(pieces)
    if first is None:
        raise ProcessingError("no edges to process")
    zero_tooth = int(first.tooth[0])
    produced = False
    margin = _smoothing_margin(revolutions, first.ppr)
    for piece, joined, own in with_margins(iterator, margin=margin):
        span = _own_span(joined, own)
        if errors is not None:
            joined = compensate_teeth(joined, errors, zero_tooth=zero_tooth)
        mean = _own_mean_rotation(joined, span, revolutions, first_piece=not produced)
        if mean is None:  # a short last piece: only its repairs are left to count
            empty = np.empty(0)
            yield TorsionalPiece(
                empty, empty, empty, empty, empty, piece.dropouts, piece.double_triggers
            )
            continue
        grid, smooth_t, mine = mean
        # the vibration at every edge the smoothing covers, margins included
        covered = (joined.t >= smooth_t[0]) & (joined.t <= smooth_t[-1])
        edge_t, edge_angle = joined.t[covered], joined.angle[covered]
        edge_theta = edge_angle - np.interp(edge_t, smooth_t, grid)
        inside = np.zeros(joined.t.size, dtype=bool)
        inside[own] = True
        inside = inside[covered]
        produced = True
        yield TorsionalPiece(
            grid=grid[mine],
            smooth_t=smooth_t[mine],
            t=edge_t[inside],
            theta=edge_theta[inside],
            theta_grid=np.interp(grid[mine], edge_angle, edge_theta),
            dropouts=piece.dropouts,
            double_triggers=piece.double_triggers,
        )
