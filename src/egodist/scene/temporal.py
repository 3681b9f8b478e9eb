"""Groups as a state of the scene over time: hysteresis on the per-frame detections, keyed by
person ids (track ids in ``egodist run --scene``, annotation ids in the benchmark).

The per-frame detector (``egodist.scene.groups``) decides afresh every frame, so a group whose
members' positions or orientations wobble comes and goes. ``GroupTracker`` keeps tracked groups
with stable ids and changes them only on evidence that lasts:

- a detected group is matched to a tracked group sharing at least two people with it (largest
  overlap first);
- a **new group** is confirmed once it has been detected in ``join_frames`` consecutive frames
  spanning at least ``join_s`` seconds; a **new member** of a tracked group likewise;
- a **member leaves** after ``leave_frames`` consecutive frames (and ``leave_s`` seconds) in which
  they were seen but not detected with the group; a person **not seen** at all (out of view, track
  lost) is dropped after ``missing_frames`` frames and ``missing_s`` seconds;
- a person in a tracked group moves to another (new or tracked) group only once they may leave
  their own (the leave delay), then leaves it at once (one group per person); a new group is
  confirmed with the people free to join it, when two or more are;
- a group with fewer than two members left is dissolved.

Both conditions (frames and seconds) must hold, so the delays mean the same at 30 fps as on a
benchmark's annotated frames a second or so apart (see docs/scene.md for the defaults' timing).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Hysteresis:
    """Delays of ``GroupTracker`` (each: consecutive frames AND seconds)."""

    join_frames: int = 2
    join_s: float = 0.3
    leave_frames: int = 4
    leave_s: float = 1.5
    missing_frames: int = 3
    missing_s: float = 1.0


@dataclass
class _Run:
    """A run of consecutive frames with some evidence: how many, and since when."""

    count: int = 0
    since: float = 0.0

    def step(self, t: float) -> None:
        if self.count == 0:
            self.since = t
        self.count += 1

    def held(self, t: float, frames: int, seconds: float) -> bool:
        return self.count >= frames and t - self.since >= seconds - 1e-9


@dataclass
class TrackedGroup:
    """A tracked group: stable ``id``, members (ids) with the evidence against each one."""

    id: int
    members: dict[int, _Run] = field(default_factory=dict)  # person -> frames detected apart
    missing: dict[int, _Run] = field(default_factory=dict)  # person -> frames not seen
    joining: dict[int, _Run] = field(default_factory=dict)  # candidate members -> frames detected with
    born: float = 0.0


@dataclass
class _Pending:
    members: frozenset[int]
    run: _Run


class GroupTracker:
    """Stable groups over frames. ``update(t, present_ids, detected_groups)`` each frame returns
    {group id: member ids present in this frame} for the confirmed groups with two or more people
    present; ``group_of(pid)`` the id of a person's group (None: in none)."""

    def __init__(self, hysteresis: Hysteresis | None = None):
        self.h = hysteresis or Hysteresis()
        self.groups: dict[int, TrackedGroup] = {}
        self.pending: list[_Pending] = []
        self._next_id = 0

    def group_of(self, pid: int) -> int | None:
        for g in self.groups.values():
            if pid in g.members:
                return g.id
        return None

    def _free(self, pid: int, t: float, keep: int | None = None) -> bool:
        """Whether ``pid`` may join another group now: in no other group, or detected apart from it
        long enough to leave (moving between groups takes the leave delay, not the join delay)."""
        h = self.h
        return all(pid not in g.members or g.members[pid].held(t, h.leave_frames, h.leave_s)
                   for g in self.groups.values() if g.id != keep)

    def _remove_everywhere(self, pid: int, keep: int | None = None) -> None:
        for g in self.groups.values():
            if g.id != keep:
                g.members.pop(pid, None)
                g.missing.pop(pid, None)
                g.joining.pop(pid, None)

    def update(self, t: float, present: Iterable[int], detected: Iterable[Iterable[int]]) -> dict[int, list[int]]:
        h = self.h
        present_set = {int(p) for p in present}
        dets = [frozenset(int(p) for p in d) & present_set for d in detected]
        dets = [d for d in dets if len(d) >= 2]
        # Match detections to tracked groups: overlap >= 2, largest first (older group on ties).
        pairs = sorted(((len(d & set(g.members)), -g.born, -g.id, k, g.id)
                        for k, d in enumerate(dets) for g in self.groups.values()
                        if len(d & set(g.members)) >= 2), reverse=True)
        det_of: dict[int, int] = {}
        used: set[int] = set()
        for _, _, _, k, gid in pairs:
            if k in used or gid in det_of:
                continue
            det_of[gid] = k
            used.add(k)
        for gid, g in list(self.groups.items()):
            d = dets[det_of[gid]] if gid in det_of else frozenset()
            for pid in list(g.members):
                if pid not in present_set:
                    g.missing.setdefault(pid, _Run()).step(t)
                    g.members[pid] = _Run()
                    if g.missing[pid].held(t, h.missing_frames, h.missing_s):
                        del g.members[pid], g.missing[pid]
                    continue
                g.missing.pop(pid, None)
                if pid in d:
                    g.members[pid] = _Run()
                else:
                    g.members[pid].step(t)
                    if g.members[pid].held(t, h.leave_frames, h.leave_s):
                        del g.members[pid]
            # Candidate members: detected with the group in consecutive frames.
            for pid in list(g.joining):
                if pid not in d or pid in g.members:
                    del g.joining[pid]
            for pid in d - set(g.members):
                g.joining.setdefault(pid, _Run()).step(t)
                if g.joining[pid].held(t, h.join_frames, h.join_s) and self._free(pid, t, keep=gid):
                    del g.joining[pid]
                    self._remove_everywhere(pid, keep=gid)
                    g.members[pid] = _Run()
        # New groups: unmatched detections, confirmed after consecutive frames.
        pending: list[_Pending] = []
        for k, d in enumerate(dets):
            if k in used:
                continue
            prev = max((p for p in self.pending if len(p.members & d) >= 2),
                       key=lambda p: len(p.members & d), default=None)
            run = prev.run if prev is not None else _Run()
            if prev is not None:
                self.pending.remove(prev)
            run.step(t)
            free = [pid for pid in d if self._free(pid, t)]
            if run.held(t, h.join_frames, h.join_s) and len(free) >= 2:
                g = TrackedGroup(self._next_id, born=t)
                self._next_id += 1
                for pid in free:
                    self._remove_everywhere(pid)
                    g.members[pid] = _Run()
                self.groups[g.id] = g
            else:
                pending.append(_Pending(d, run))
        self.pending = pending
        for gid in [gid for gid, g in self.groups.items() if len(g.members) < 2]:
            del self.groups[gid]
        return self.current(present_set)

    def current(self, present: set[int]) -> dict[int, list[int]]:
        """Confirmed groups with two or more members in ``present``: id -> sorted member ids."""
        out = {}
        for gid in sorted(self.groups):
            m = sorted(p for p in self.groups[gid].members if p in present)
            if len(m) >= 2:
                out[gid] = m
        return out


__all__ = ["GroupTracker", "Hysteresis", "TrackedGroup"]
