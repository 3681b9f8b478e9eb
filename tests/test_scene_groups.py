"""Group detector on arrays, the F-formation metric, and the dataset reader on the real files."""

import math
import os
from pathlib import Path

import numpy as np
import pytest

from documented import GROUPS_DEFAULT_F1, GROUPS_F1, GROUPS_FLICKER
from egodist.eval.fformation import DatasetError, read_annotations, sequence_dirs
from egodist.eval.group_metrics import Counts, match_frame
from egodist.scene.groups import (
    detect_groups,
    distance_groups,
    gcff,
    join_spot,
    normalise_scale,
    orientation_weight,
    visibility_cost,
)

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("EGODIST_DATA", ROOT.parent / "shared" / "data"))
FFORMATION = DATA / "fformation"
needs_data = pytest.mark.skipif(not (FFORMATION / "CoffeeBreak").is_dir(), reason=f"{FFORMATION} not present")


def partition(res):
    return sorted(sorted(m.tolist()) for m in res.members)


def circle(n, centre=(0.0, 0.0), radius=0.7, phase=0.0):
    a = phase + 2 * math.pi * np.arange(n) / n
    xy = np.array(centre) + radius * np.stack([np.cos(a), np.sin(a)], 1)
    return xy, a + math.pi


def test_circle_and_pair_and_loner():
    xy1, th1 = circle(5, (0, 0), 0.8)
    xy = np.vstack([xy1, [[4.0, 0.0], [5.2, 0.0], [2.0, 4.0]]])
    th = np.concatenate([th1, [0.0, math.pi, 1.0]])
    res = gcff(xy, th)
    assert partition(res) == [[0, 1, 2, 3, 4], [5, 6]]
    assert res.labels[7] == -1
    c = res.centres[res.labels[0]]
    assert np.linalg.norm(c) < 0.15 and res.radii[res.labels[0]] == pytest.approx(0.8, abs=0.1)


def test_exact_orientations_reduce_to_gcff_cost():
    # With orientation SD 0 the weight is 1: GCFF's squared distance to the proposal.
    assert orientation_weight(0.6, 0.0) == pytest.approx(1.0)
    assert orientation_weight(0.6, math.radians(26)) < 0.35
    # Back to back at 1 m: never a group with exact orientations.
    res = gcff(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([math.pi, 0.0]), orientation_sd=0.0)
    assert res.members == []


def test_invariant_to_rigid_motion_and_order():
    rng = np.random.default_rng(3)
    xy1, th1 = circle(4, (0, 0), 0.7)
    xy2, th2 = circle(3, (3.5, 1.0), 0.6, 0.4)
    xy = np.vstack([xy1, xy2, [[-3.0, 3.0]]])
    th = np.concatenate([th1, th2, [0.2]])
    base = partition(gcff(xy, th))
    rot = 1.1
    R = np.array([[math.cos(rot), -math.sin(rot)], [math.sin(rot), math.cos(rot)]])
    assert partition(gcff(xy @ R.T + [10.0, -4.0], th + rot)) == base
    perm = rng.permutation(len(xy))
    moved = gcff(xy[perm], th[perm])
    assert sorted(sorted(perm[m].tolist()) for m in moved.members) == base
    assert base == [[0, 1, 2, 3], [4, 5, 6]]


def test_visibility_someone_in_between():
    # A and B face each other 2 m apart; C stands right between them, facing sideways.
    xy = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 0.02]])
    cost = visibility_cost(xy, np.array([[1.5, 0.0]]), 0.15, 1e3)
    assert cost[0, 0] == 1e3 and cost[1, 0] == 0.0
    res = gcff(xy, np.array([0.0, math.pi, math.pi / 2]), stride=1.0, mdl=2.0)
    assert [0, 1] not in partition(res)


def test_distance_baseline_connected_components():
    xy = np.array([[0, 0], [0.8, 0], [1.6, 0], [5, 5], [5.5, 5], [9, 9]], dtype=float)
    assert partition(distance_groups(xy, 1.0)) == [[0, 1, 2], [3, 4]]
    assert partition(distance_groups(xy, 0.6)) == [[3, 4]]


def test_normalised_scale_is_unit_free():
    xy1, th1 = circle(4, (0, 0), 0.7)
    xy2, th2 = circle(3, (3.5, 1.0), 0.6)
    xy = np.vstack([xy1, xy2])
    th = np.concatenate([th1, th2])
    # Scaling the whole scene by the clip band's limits leaves the partition unchanged.
    s = normalise_scale(xy)
    assert 0.6 <= s <= 1.2
    assert partition(detect_groups(xy * 1.15, th, normalise=True)) == partition(detect_groups(xy, th))


def test_join_spot_in_widest_gap_towards_robot():
    # Three people on a circle around (3, 0) leaving the side towards the robot (-x) open.
    ang = np.radians([0, 90, -90])
    centre = np.array([3.0, 0.0])
    xy = centre + 0.8 * np.stack([np.cos(ang), np.sin(ang)], 1)
    spot, gap = join_spot(xy, centre, 0.8, robot_xy=(0, 0))
    np.testing.assert_allclose(spot, [2.2, 0.0], atol=1e-9)
    assert math.degrees(gap) == pytest.approx(180)
    # Equal gaps: the one facing the robot wins.
    ang = np.radians([45, 135, 225, 315])
    spot, _ = join_spot(centre + 0.8 * np.stack([np.cos(ang), np.sin(ang)], 1), centre, 0.8)
    np.testing.assert_allclose(spot, [2.2, 0.0], atol=1e-9)


def test_metric():
    assert match_frame([(1, 2, 3)], [(1, 2, 3, 4)]) == Counts(1, 0, 0)  # 3/4 >= 2/3
    assert match_frame([(1, 2, 3)], [(1, 2, 3, 4)], 1.0) == Counts(0, 1, 1)
    assert match_frame([(1, 2)], [(1, 2, 3)]) == Counts(1, 0, 0)  # 2/3
    assert match_frame([(1, 2)], [(1, 2, 3, 4)]) == Counts(0, 1, 1)  # 2/4
    # Singletons are dropped on both sides (GCFF convention).
    assert match_frame([(1, 2), (3,)], [(1, 2), (4,)]) == Counts(1, 0, 0)
    c = Counts()
    c.add(Counts(3, 1, 0))
    c.add(Counts(1, 0, 2))
    assert (c.precision, c.recall) == (0.8, pytest.approx(4 / 6))
    assert c.f1 == pytest.approx(2 * 0.8 * (4 / 6) / (0.8 + 4 / 6))


def test_reader_errors_name_the_file(tmp_path):
    with pytest.raises(DatasetError, match="not found"):
        read_annotations(tmp_path / "nope")
    bad = tmp_path / "annotations.csv"
    bad.write_text("gt_frame,timestamp,person_id,x,y,orientation_rad,group\n1,1,1,2.0,x,0,0\n")
    with pytest.raises(DatasetError, match=r"annotations.csv:2: malformed"):
        read_annotations(tmp_path)


@needs_data
def test_reader_on_coffeebreak():
    seqs = {d.name: d for d in sequence_dirs(FFORMATION / "CoffeeBreak")}
    assert sorted(seqs) == ["Seq1", "Seq2"]
    frames = read_annotations(seqs["Seq1"])
    assert len(frames) == 45
    f = frames[0]
    assert f.xy.shape == (len(f.ids), 2) and len(f.theta) == len(f.ids)
    assert sorted(map(sorted, f.groups)) == [[1, 2], [4, 5]]
    # Orientations are quantised to 4 directions; the file's positions in about centimetres, read in metres.
    assert set(np.round(np.concatenate([fr.theta for fr in frames]), 2)) <= {0.0, 1.57, 3.14, 4.71}
    assert 20 < np.abs(np.vstack([fr.xy_raw for fr in frames])).max() < 2000
    np.testing.assert_allclose(f.xy, f.xy_raw / 100)
    assert f.dataset == "CoffeeBreak" and [fr.timestamp for fr in frames[:3]] == [1.0, 2.0, 3.0]
    labels = f.labels()
    assert labels[list(f.ids).index(6)] < 0


# Per dataset: the seconds between annotated frames and the median nearest-neighbour distance (m)
# once read (egodist.eval.fformation's table; ConfLab's scale sets its median to 0.76 m).
READ_UNITS = {"CoffeeBreak/Seq2": (1.0, 0.80), "GDet/S1": (1.2, 0.84), "GDet/S2": (2.4, 0.93),
              "SALSA/PosterSession": (3.0, 0.60), "ConfLab_cam6_sample": (1.0, 0.76)}


@pytest.mark.parametrize("seq", sorted(READ_UNITS))
def test_every_dataset_is_read_in_metres_and_seconds(seq):
    from egodist.eval.fformation import median_nn

    if not (FFORMATION / seq).is_dir():
        pytest.skip(f"{FFORMATION / seq} not present")
    frames = read_annotations(FFORMATION / seq)
    gap, nn = READ_UNITS[seq]
    assert np.median(np.diff([f.timestamp for f in frames])) == pytest.approx(gap, abs=0.01)
    assert median_nn([f.xy for f in frames]) == pytest.approx(nn, abs=0.01)
    assert all(np.all(np.isfinite(f.xy)) for f in frames)


@needs_data
@pytest.mark.parametrize("seq", sorted(GROUPS_F1))
def test_gcff_reproduces_the_documented_f1(seq):
    # Counted as benchmarks/groups.py counts them: positions read in metres, singletons out, T = 2/3.
    if not (FFORMATION / seq).is_dir():
        pytest.skip(f"{FFORMATION / seq} not present")
    frames = read_annotations(FFORMATION / seq)
    g, b = Counts(), Counts()
    for f in frames:
        xy = f.xy
        members = gcff(xy, f.theta, stride=0.6, mdl=0.6).members  # the old single setting (the floor)
        g.add(match_frame([tuple(f.ids[m].tolist()) for m in members], f.groups, 2 / 3))
        b.add(match_frame([tuple(f.ids[m].tolist()) for m in distance_groups(xy, 0.9).members], f.groups, 2 / 3))
    gcff_f1, baseline_f1 = GROUPS_F1[seq]
    # The README rounds to 3 digits; +-0.01 is about one group in a sequence.
    assert g.f1 == pytest.approx(gcff_f1, abs=0.01), (seq, g.f1)
    if baseline_f1 is not None:
        assert b.f1 == pytest.approx(baseline_f1, abs=0.01), (seq, b.f1)
    assert g.f1 > b.f1


@needs_data
@pytest.mark.parametrize("seq", sorted(GROUPS_DEFAULT_F1))
def test_default_detector_and_temporal_state_reproduce_the_documented_f1(seq):
    # The shipped detector over the sequence in order, then the temporal state fed the frames' real
    # timestamps (seconds), as benchmarks/groups.py.
    from egodist.eval.group_metrics import flicker
    from egodist.scene.groups import GroupDetector
    from egodist.scene.temporal import GroupTracker

    if not (FFORMATION / seq).is_dir():
        pytest.skip(f"{FFORMATION / seq} not present")
    frames = read_annotations(FFORMATION / seq)
    det, tr = GroupDetector(), GroupTracker()
    per_frame, tracked = Counts(), Counts()
    found_all, held_all = [], []
    for f in frames:
        found = [tuple(f.ids[m].tolist()) for m in det(f.xy, f.theta).members]
        held = list(tr.update(f.timestamp, f.ids.tolist(), found).values())
        per_frame.add(match_frame(found, f.groups, 2 / 3))
        tracked.add(match_frame(held, f.groups, 2 / 3))
        found_all.append(found)
        held_all.append(held)
    doc_frame, doc_tracked = GROUPS_DEFAULT_F1[seq]
    assert per_frame.f1 == pytest.approx(doc_frame, abs=0.01), (seq, per_frame.f1)
    assert tracked.f1 == pytest.approx(doc_tracked, abs=0.01), (seq, tracked.f1)
    # The shipped detector is the old setting (GROUPS_F1), and the temporal state never loses to it.
    assert per_frame.f1 == pytest.approx(GROUPS_F1[seq][0], abs=0.01)
    assert tracked.f1 >= per_frame.f1 - 1e-9, (seq, tracked.f1, per_frame.f1)  # never worse (the goal)
    present = [f.ids.tolist() for f in frames]
    ts = [f.timestamp for f in frames]
    rates = [flicker(present, g, timestamps=ts)["per_person_minute"]
             for g in ([f.groups for f in frames], found_all, held_all)]
    assert rates == pytest.approx(list(GROUPS_FLICKER[seq]), abs=0.01), (seq, rates)
    assert rates[2] <= rates[1] + 1e-9  # the temporal state flickers no more than the frame-by-frame detector


def test_the_expansion_screen_gives_the_labels_of_trying_every_expansion(monkeypatch):
    # GCFF's label assignment skips the alpha-expansions its screen rules out; on random problems shaped
    # like GCFF's (people x (centres + proposals)), some with tied costs, it must end at the same labels
    # as trying every expansion, with fewer expansions tried.
    from egodist.scene import groups

    calls = {"n": 0}
    expand = groups._expand

    def counted(*args, **kwargs):
        calls["n"] += 1
        return expand(*args, **kwargs)

    monkeypatch.setattr(groups, "_expand", counted)
    rng = np.random.default_rng(5)
    tried = {True: 0, False: 0}
    for trial in range(400):
        n = int(rng.integers(1, 21))
        k = n + int(rng.integers(1, n + 1))
        unary = rng.gamma(2.0, 0.5, (n, k))
        if trial % 3 == 0:
            unary = np.round(unary * 4) / 4  # ties
        mdl = float(rng.choice([0.05, 0.6, 2.0]))
        start = rng.integers(0, k, n) if trial % 2 else np.arange(n) % k
        out = {}
        for screen in (True, False):
            calls["n"] = 0
            out[screen] = groups._assign(unary, mdl, start, screen=screen)
            tried[screen] += calls["n"]
        assert np.array_equal(out[True], out[False]), trial
    assert tried[True] < 0.6 * tried[False], tried
