"""The collection loop: sampled RGB-D frames -> pose -> D_et and torso depth -> sample rows.

Crash safety: rows go out frame by frame through ``SampleWriter`` (one write and an fsync per
frame). If a write fails (disk full), the file is cut back to the end of the last whole frame
before the error is raised, so the rows already there stay whole. ``resume_point`` tells a new
run where the previous one stopped.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
import re
import sys
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from egodist.calibration.samples import COLUMNS, Sample, SampleWriter
from egodist.distance.measure import DEFAULT_MIN_SCORE, measure_ear_torso
from egodist.errors import OutputError
from egodist.pose.base import KP, Pose
from egodist.pose.undistort import undistort_pose
from egodist.sources.base import SourceError
from egodist.sources.rgbd.depth import depth_at
from egodist.sources.rgbd.frames import FrameError, RGBDFrame, Skip
from egodist.sources.rgbd.timing import Sampler

FACE_POINTS = tuple(KP[n] for n in ("nose", "left_eye", "right_eye", "left_ear", "right_ear"))


@dataclass
class CollectOptions:
    interval: float = 2.0  # seconds between sampled frames; 0 = every frame
    max_depth: float = 5.99  # m: rows whose depth reading is at or beyond this are dropped
    min_score: float = DEFAULT_MIN_SCORE
    true_distance: float = math.nan
    snapshots: Path | None = None
    blur_faces: bool = False
    resume: bool = False


@dataclass
class CollectStats:
    frames_read: int = 0
    already_collected: int = 0  # frames passed over on --resume
    sampled: int = 0
    frames_with_rows: int = 0
    rows: int = 0
    rows_kept: int = 0  # rows of this source already in the file on --resume
    skipped: Counter = field(default_factory=Counter)  # kind -> frames skipped as bad
    skipped_names: list[str] = field(default_factory=list)
    no_person: int = 0  # sampled frames where the model found nobody
    not_measured: int = 0  # people without an ear or torso point
    too_far: int = 0  # rows dropped at --max-depth
    no_depth: int = 0  # rows written without a valid depth reading
    resumed_at: float | None = None

    @property
    def bad_frames(self) -> int:
        return sum(self.skipped.values())

    def postfix(self) -> dict:
        d: dict[str, int | str] = {"read": self.frames_read, "sampled": self.sampled, "rows": self.rows}
        if self.skipped:
            d["skipped"] = ",".join(f"{k}:{v}" for k, v in sorted(self.skipped.items()))
        if self.too_far:
            d["too far"] = self.too_far
        return d

    def to_dict(self) -> dict:
        return {
            "frames_read": self.frames_read, "already_collected": self.already_collected,
            "sampled": self.sampled, "frames_with_rows": self.frames_with_rows, "rows": self.rows,
            "rows_kept": self.rows_kept, "skipped": dict(self.skipped), "no_person": self.no_person,
            "not_measured": self.not_measured, "too_far": self.too_far, "no_depth": self.no_depth,
            "resumed_at": self.resumed_at,
        }

    def summary(self) -> str:
        parts = [f"{self.frames_read} frames read", f"{self.sampled} sampled", f"{self.rows} rows written"]
        if self.rows_kept:
            parts.append(f"{self.rows_kept} rows kept from the earlier run")
        if self.already_collected:
            parts.append(f"{self.already_collected} frames already collected")
        if self.too_far:
            parts.append(f"{self.too_far} rows dropped at max depth")
        if self.no_depth:
            parts.append(f"{self.no_depth} rows without a depth reading")
        if self.not_measured:
            parts.append(f"{self.not_measured} people without ear or torso point")
        if self.no_person:
            parts.append(f"{self.no_person} sampled frames with nobody found")
        if self.skipped:
            parts.append("skipped: " + ", ".join(f"{v} {k}" for k, v in sorted(self.skipped.items())))
        return "; ".join(parts)


# -- resuming ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class ResumePoint:
    timestamp: float | None  # the last frame of this source in the file; None = none there
    redo: bool  # that frame ends the file and is collected again (it may be incomplete)
    cut_at: int | None  # byte offset to cut the file to before redoing it
    rows_kept: int


def existing_rows(path: Path) -> int:
    """Data rows in a samples file (0 when missing or empty); OutputError if it is not one."""
    if not path.exists() or path.stat().st_size == 0:
        return 0
    return sum(1 for _ in _rows(path))


def _rows(path: Path):
    """(byte offset of the line, row) for every whole data row; checks the header."""
    with open(path, "rb") as fh:  # the header first: a big file that is no samples file is not read whole
        head = fh.readline(65536)
    header = next(csv.reader(io.StringIO(head.decode("utf-8", errors="replace"))), [])
    if tuple(header) != COLUMNS:
        raise OutputError(f"{path}: not an egodist samples file (header {','.join(header)[:80]!r})")
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1  # a torn last line (no newline) is not a row
    offset = 0
    first = True
    for line in data[:end].split(b"\n")[:-1]:
        text = line.decode("utf-8", errors="replace")
        row = next(csv.reader(io.StringIO(text)), [])
        if first:
            if tuple(row) != COLUMNS:
                raise OutputError(f"{path}: not an egodist samples file (header {','.join(row)[:80]!r})")
            first = False
        elif row:
            yield offset, row
        offset += len(line) + 1


def resume_point(path: Path, source_name: str) -> ResumePoint:
    last = None  # (offset of the first row of the last frame, timestamp, key, rows of this source)
    kept = 0
    last_key_in_file = None
    for offset, row in _rows(path):
        key = (row[0], row[1], row[2])  # timestamp, source, frame
        last_key_in_file = key
        if row[1] != source_name:
            continue
        kept += 1
        if last is None or key != last[2]:
            last = (offset, float(row[0]), key, 0)
        last = (last[0], last[1], last[2], last[3] + 1)
    if last is None:
        return ResumePoint(None, False, None, 0)
    if last_key_in_file == last[2]:
        # This source's last frame ends the file: it may have been cut short (a frame's rows are
        # one write, but a full disk can take part of it), so it is dropped and collected again.
        return ResumePoint(last[1], True, last[0], kept - last[3])
    return ResumePoint(last[1], False, None, kept)


# -- per-frame work ------------------------------------------------------------------------------
def frame_samples(frame: RGBDFrame, poses: list[Pose], source: str, opts: CollectOptions, stats: CollectStats):
    """(rows to write, annotation people) for one frame."""
    from egodist.results import PersonDistance

    depth = frame.depth_m
    if depth is None:  # the collect sources are opened with depth required
        raise SourceError(f"{frame.name}: no depth image; calibration samples need the depth at the torso")
    h, w = frame.color_bgr.shape[:2]
    limit = float(np.float32(opts.max_depth))  # depths are float32: compare in that precision
    rows, people = [], []
    # D_et as estimate measures it: on keypoints undistorted with the lens the source knows; the
    # depth is still read at the torso point as captured (the depth image is registered to it).
    lens = frame.intrinsics.to_camera() if frame.intrinsics is not None and frame.intrinsics.distortion else None
    for i, pose in enumerate(poses):
        m = measure_ear_torso(pose, opts.min_score)
        et = m.value
        d_et = et.d_et_px if et is not None else None
        if et is not None and lens is not None:
            pinhole = measure_ear_torso(undistort_pose(pose, lens.for_image(w, h)), opts.min_score).value
            d_et = pinhole.d_et_px if pinhole is not None else d_et
        if et is None or d_et is None:
            stats.not_measured += 1
            people.append(PersonDistance(i, pose.box, pose.score, pose, reason=m.reason))
            continue
        pixel, patch = depth_at(depth, *et.torso_xy)
        person = PersonDistance(i, pose.box, pose.score, pose, ear_side=et.ear_side, ear_xy=et.ear_xy,
                                torso_xy=et.torso_xy, torso_source=et.torso_source, d_et_px=d_et,
                                depth_m=patch if math.isfinite(patch) else (pixel if math.isfinite(pixel) else None))
        people.append(person)
        if pixel >= limit or patch >= limit:
            stats.too_far += 1
            person.reason = f"depth at or beyond --max-depth {opts.max_depth} m: dropped"
            continue
        if math.isnan(pixel) and math.isnan(patch):
            stats.no_depth += 1
        rows.append(Sample(frame.timestamp, source, frame.name, i, et.ear_side, d_et, w, h,
                           pixel, patch, opts.true_distance))
    return rows, people


def blur_heads(image: np.ndarray, poses: list[Pose], min_score: float = DEFAULT_MIN_SCORE) -> np.ndarray:
    """A copy with each person's head blurred: a disc around the face keypoints (nose, eyes, ears)
    big enough for a whole head, sized from the spread of those points and from D_et."""
    out = image.copy()
    h, w = out.shape[:2]
    for pose in poses:
        vis = [i for i in FACE_POINTS if pose.scores[i] >= min_score and np.isfinite(pose.keypoints[i]).all()]
        if not vis:
            continue
        pts = pose.keypoints[vis]
        centre = pts.mean(axis=0)
        spread = float(np.max(np.linalg.norm(pts[:, None] - pts[None], axis=2))) if len(pts) > 1 else 0.0
        et = measure_ear_torso(pose, min_score).value
        d_et = et.d_et_px if et is not None else 0.0
        box_h = (pose.box[3] - pose.box[1]) if pose.box else 0.0
        # A head is ~0.23 m tall; ear-to-ear ~0.15 m; ear-torso (D_et) ~0.18 m.
        r = max(0.9 * spread, 0.7 * d_et, 0.08 * box_h, 10.0)
        x0, y0 = int(max(0, centre[0] - r)), int(max(0, centre[1] - 1.2 * r))
        x1, y1 = int(min(w, centre[0] + r + 1)), int(min(h, centre[1] + 1.2 * r + 1))
        if x1 <= x0 or y1 <= y0:
            continue
        roi = out[y0:y1, x0:x1]
        k = int(r) | 1
        blurred = cv2.GaussianBlur(roi, (k, k), r / 2)
        mask = np.zeros(roi.shape[:2], np.uint8)
        cv2.ellipse(mask, (int(centre[0]) - x0, int(centre[1]) - y0), (int(r), int(1.2 * r)), 0, 0, 360, 255, -1)
        roi[mask > 0] = blurred[mask > 0]
    return out


def snapshot_name(source: str, frame: RGBDFrame) -> str:
    """SOURCE_FRAME.jpg, one flat folder for any number of sources."""
    from egodist.sources.images import IMAGE_SUFFIXES

    name = frame.name
    stem, dot, ext = name.rpartition(".")
    if dot and f".{ext.lower()}" in IMAGE_SUFFIXES:
        name = stem
    return re.sub(r"[^A-Za-z0-9._-]+", "_", f"{source}_{name}").strip("_") + ".jpg"


def write_snapshot(folder: Path, source: str, frame: RGBDFrame, poses, people, opts: CollectOptions) -> None:
    from egodist.output.annotate import annotate, write_image
    from egodist.results import ImageResult

    h, w = frame.color_bgr.shape[:2]
    img = blur_heads(frame.color_bgr, poses, opts.min_score) if opts.blur_faces else frame.color_bgr
    result = ImageResult(frame.name, w, h, people)
    write_image(folder / snapshot_name(source, frame), annotate(img, result, opts.min_score))


# -- the loop ----------------------------------------------------------------------------------
def collect(source, out: str | os.PathLike, backend, opts: CollectOptions, *, progress: bool = True,
            log=None, stats: CollectStats | None = None) -> CollectStats:
    """Collect samples from ``source`` into the samples CSV ``out``.

    ``stats`` (optional) is filled in as the run goes, so a caller still has the counts when the
    run is interrupted. Raises SourceError (source unusable), OutputError (cannot write; the rows
    written are whole)."""
    from tqdm import tqdm

    log = log or sys.stderr
    out = Path(out)
    stats = CollectStats() if stats is None else stats
    if not getattr(source, "timed", True) and opts.interval > 0:
        raise SourceError(
            f"{source.name}: the frames have no timestamps (file names are not times): pass --fps N "
            "(the rate they were recorded at), or --interval 0 to take every frame"
        )
    skip_until, redo = None, False
    if opts.resume and not source.live and out.is_file() and out.stat().st_size > 0:
        try:
            rp = resume_point(out, source.name)
        except OSError as exc:
            raise OutputError(f"{out}: cannot read for --resume ({exc})") from None
        stats.rows_kept = rp.rows_kept
        skip_until, redo = rp.timestamp, rp.redo
        stats.resumed_at = rp.timestamp
        if rp.cut_at is not None:
            try:
                os.truncate(out, rp.cut_at)
            except OSError as exc:
                raise OutputError(f"{out}: cannot cut the last frame for --resume ({exc.strerror})") from None
    sampler = Sampler(opts.interval, None if (skip_until is None or redo) else skip_until)
    if opts.snapshots:
        try:
            opts.snapshots.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{opts.snapshots}: cannot make the snapshot folder ({exc.strerror})") from None
    fresh = not out.exists() or out.stat().st_size == 0
    try:
        writer = SampleWriter(out)
    except (OSError, OutputError) as exc:
        raise _output_error(out, exc, stats) from None

    # disable=None: the bar only on a terminal, not in a launcher's log
    bar = tqdm(total=source.total, unit="frame", desc="collect", file=sys.stderr, disable=None if progress else True,
               dynamic_ncols=True, leave=True)

    def say(msg: str) -> None:
        if progress:
            bar.write(msg, file=log)
        else:
            print(msg, file=log, flush=True)

    ok = False
    items = iter(source)
    try:
        for item in items:
            if isinstance(item, Skip):
                stats.skipped[item.kind] += 1
                stats.skipped_names.append(item.name)
                say(f"egodist collect: skipped {item.name}: {item.reason}")
                continue
            stats.frames_read += 1
            bar.update(1)
            t = item.timestamp
            if skip_until is not None and (t < skip_until or (t == skip_until and not redo)):
                stats.already_collected += 1
                continue
            if not sampler.wants(t):
                continue
            try:
                frame = item.load()
            except FrameError as exc:
                stats.skipped[exc.kind] += 1
                stats.skipped_names.append(item.name)
                say(f"egodist collect: skipped {exc}")
                bar.set_postfix(stats.postfix(), refresh=False)
                continue  # the next good frame is taken instead
            sampler.taken(t)
            stats.sampled += 1
            poses = backend(frame.color_bgr)
            if not poses:
                stats.no_person += 1
            rows, people = frame_samples(frame, poses, source.name, opts, stats)
            if rows:
                _write(writer, out, rows, stats)
                stats.rows += len(rows)
                stats.frames_with_rows += 1
                if opts.snapshots:
                    try:
                        write_snapshot(opts.snapshots, source.name, frame, poses, people, opts)
                    except (OSError, OutputError) as exc:
                        raise _output_error(opts.snapshots, exc, stats) from None
            bar.set_postfix(stats.postfix(), refresh=False)
        ok = True
    finally:
        close = getattr(items, "close", None)
        if close:
            close()  # a camera is stopped, a bag closed, also on Ctrl-C
        bar.set_postfix(stats.postfix(), refresh=False)
        bar.close()
        try:
            writer.close()
        except (OSError, OutputError) as exc:
            if ok:
                raise _output_error(out, exc, stats) from None
        if fresh and not stats.rows and sys.exc_info()[0] is SourceError:
            out.unlink(missing_ok=True)  # a refused source leaves no header-only file behind
    return stats


def _write(writer: SampleWriter, out: Path, rows: list[Sample], stats: CollectStats) -> None:
    try:
        writer.write_frame(rows)  # a failed write is cut back by the writer: the file ends on a whole frame
    except OutputError as exc:
        with contextlib.suppress(OSError, OutputError):
            writer.close()
        raise _output_error(out, exc, stats) from None


def _output_error(path: Path, exc: OSError | OutputError, stats: CollectStats) -> OutputError:
    import errno

    kept = f"{stats.rows} rows of {stats.frames_with_rows} frames written this run are on disk whole"
    if exc.errno == errno.ENOSPC:
        msg = f"{path}: disk full (no space left on device); {kept}. Free space, then run again with --resume"
    elif exc.errno == errno.EFBIG:
        msg = f"{path}: file too large for this file system or process limit; {kept}. Run again with --resume"
    elif isinstance(exc, OutputError):  # already names its file and the problem
        msg = f"{exc}; {kept}. Fix that, then run again with --resume"
    else:
        msg = f"{path}: cannot write ({exc.strerror or exc}); {kept}. Fix that, then run again with --resume"
    return OutputError(msg, exc.errno)
