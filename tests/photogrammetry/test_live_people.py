"""Stable person numbers across the live association's windows (``live.session._People``)."""

from __future__ import annotations

from photogrammetry.live.session import _People


def _cut(track: int, t_s: float, new: int, camera: str = "left") -> dict:
    return {"camera": camera, "track": track, "t_s": t_s, "new_track": new}


def test_a_person_keeps_its_number_while_the_windows_renumber_the_pieces():
    people = _People()
    # window 1: tracker tracks 1 and 2; track 1 cut at 2.0 s (a jump): its piece from then on is numbered 3
    one = people.of_window({"jumps": {"cuts": [_cut(1, 2.0, 3)]}, "switch_cuts": []}, "left", {1, 2, 3})
    a, b, a_after = one(1, 1.5), one(2, 1.5), one(3, 2.5)
    assert len({a, b, a_after}) == 3  # before and after the cut are two people
    # window 2: the same cut, now numbered 4 (track 3 appeared), and the right camera's own cut is not the reference's
    two = people.of_window({"jumps": {"cuts": [_cut(1, 2.0, 4), _cut(7, 2.2, 8, "right")]}, "switch_cuts": []},
                           "left", {1, 2, 3, 4})
    assert two(4, 2.6) == a_after and two(1, 1.9) == a and two(2, 2.6) == b
    new = two(3, 2.6)
    assert new not in {a, b, a_after}  # a new tracker track is a new person
    # window 3: the cut has left the window: track 1's rows after 2.0 s are still the same person as its piece was
    three = people.of_window({"jumps": {"cuts": []}, "switch_cuts": []}, "left", {1, 2, 3})
    assert three(1, 4.0) == a_after and three(3, 4.0) == new
    # a chain of cuts (a switch cut of a piece) goes back to the tracker's track
    four = people.of_window({"jumps": {"cuts": [_cut(1, 2.0, 5)]}, "switch_cuts": [_cut(5, 5.0, 6)]}, "left",
                            {1, 5, 6})
    assert four(5, 4.5) == a_after and four(6, 5.5) not in {a, b, a_after, new}


def test_an_id_without_reference_rows_is_no_person():
    people = _People()
    f = people.of_window({"jumps": {"cuts": []}, "switch_cuts": []}, "left", {1, 2})
    assert f(9, 1.0) is None  # another camera's unmatched track, numbered above the reference's pieces
    assert f(1, 1.0) == 1


def test_a_cut_the_window_no_longer_makes_is_taken_back_one_out_of_sight_is_kept():
    import numpy as np

    from photogrammetry.association import CameraTracks

    def rows(t0: float, t1: float) -> CameraTracks:
        t = np.arange(t0, t1, 0.1)
        n = len(t)
        return CameraTracks("left", np.arange(n), t, np.ones(n, int), np.zeros((n, 2)),
                            np.broadcast_to(np.eye(2), (n, 2, 2)))

    people = _People()
    one = people.of_window({"jumps": {"cuts": [_cut(1, 0.5, 3), _cut(3, 2.0, 4)]}}, "left", {1, 3, 4}, rows(0.0, 3.0))
    before, middle, after = one(1, 0.2), one(3, 1.0), one(4, 2.5)
    assert len({before, middle, after}) == 3
    # the next window starts at 1.0 s: the cut at 0.5 s is out of sight (kept), the one at 2.0 s is not made any more
    two = people.of_window({"jumps": {"cuts": []}}, "left", {1}, rows(1.0, 4.0))
    assert two(1, 1.5) == middle and two(1, 3.5) == middle
