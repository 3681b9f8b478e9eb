"""Camera profiles (``--profile FILE``, ``CameraModel.load``): every field's type and finiteness is
checked, and a bad profile is a CameraError naming the file and the field, before any model runs."""

from __future__ import annotations

import json
import math

import pytest

from egodist.camera import CameraError
from egodist.distance.profiles import load_profile

GOOD = {"schema": "egodist.camera-profile/1", "k": 250.0, "a": 0.0, "b": 0.0, "image_size": [640, 480],
        "fx": 570.3, "fy": 570.3, "cx": 319.5, "cy": 239.5, "alignment": {"scale": 1.0, "offset": 0.0},
        "name": "robot", "source": {"samples": 12}}


def _with(**changes) -> bytes:
    d = dict(GOOD)
    for key, value in changes.items():
        if key.startswith("alignment_"):
            d["alignment"] = {**d["alignment"], key.removeprefix("alignment_"): value}
        else:
            d[key] = value
    return json.dumps(d).encode()  # NaN and Infinity come out as the literals json.dumps writes


BAD = [
    # (case, file bytes, words the message must hold)
    ("deeply nested", b"[" * 100_000 + b"]" * 100_000, ["nested too deeply"]),
    ("Latin-1 bytes", '{"k": 250, "name": "Kamera vorne rechts, Gerät 1"}'.encode("latin-1"), ["not UTF-8", "0xe4"]),
    ("a list", b"[1, 2, 3]", ["JSON object", "a list"]),
    ("a string", b'"k"', ["JSON object"]),
    ("a number", b"250", ["JSON object"]),
    ("empty", b"", ["not valid JSON"]),
    ("a huge integer", b'{"k": ' + b"9" * 5000 + b"}", ["not valid JSON"]),
    ("k NaN", _with(k=math.nan), ["k", "NaN"]),
    ("k Infinity", _with(k=math.inf), ["k", "finite"]),
    ("k 1e400", b'{"k": 1e400}', ["k", "finite"]),
    ("k negative", _with(k=-1.0), ["k must be a positive"]),
    ("k zero", _with(k=0), ["k must be a positive"]),
    ("k a string", _with(k="250"), ["k must be a number", "string"]),
    ("k a boolean", _with(k=True), ["k must be a number", "boolean"]),
    ("k null", _with(k=None), ["k must be a number", "null"]),
    ("k a list", _with(k=[250.0]), ["k must be a number", "list"]),
    ("a NaN", _with(a=math.nan), ["a must be a finite"]),
    ("b -Infinity", _with(b=-math.inf), ["b must be a finite"]),
    ("a a boolean", _with(a=False), ["a must be a number", "boolean"]),
    ("cx NaN", _with(cx=math.nan), ["cx must be a finite"]),
    ("cy a string", _with(cy="239.5"), ["cy must be a number"]),
    ("fx zero", _with(fx=0), ["fx must be a positive"]),
    ("fx negative", _with(fx=-570.3), ["fx must be a positive"]),
    ("fy NaN", _with(fy=math.nan), ["fy must be a finite"]),
    ("fx a boolean", _with(fx=True), ["fx must be a number"]),
    ("alignment offset NaN", _with(alignment_offset=math.nan), ["alignment.offset", "finite"]),
    ("alignment scale NaN", _with(alignment_scale=math.nan), ["alignment.scale", "finite"]),
    ("alignment scale zero", _with(alignment_scale=0), ["alignment.scale", "positive"]),
    ("alignment scale a string", _with(alignment_scale="0.96"), ["alignment.scale", "number"]),
    ("alignment a list", _with(alignment=[1.0, 0.0]), ["alignment must be an object"]),
    ("image_size a string", _with(image_size="512x512"), ["image_size", "[W, H]", "'512x512'"]),
    ("image_size of 3", _with(image_size=[640, 480, 3]), ["image_size", "list of 3"]),
    ("image_size of 1", _with(image_size=[640]), ["image_size", "list of 1"]),
    ("image_size negative", _with(image_size=[-640, 480]), ["image_size", "positive"]),
    ("image_size zero", _with(image_size=[0, 0]), ["image_size", "positive"]),
    ("image_size fractional", _with(image_size=[640.5, 480]), ["image_size", "whole"]),
    ("image_size NaN", _with(image_size=[math.nan, 480]), ["image_size"]),
    ("image_size booleans", _with(image_size=[True, True]), ["image_size"]),
    ("image_size strings", _with(image_size=["640", "480"]), ["image_size"]),
    ("image_size an object", _with(image_size={"w": 640, "h": 480}), ["image_size", "object"]),
    ("name a number", _with(name=7), ["name must be a string"]),
    ("source a list", _with(source=[1]), ["source must be an object"]),
    ("another schema", _with(schema="egodist.camera-profile/9"), ["schema"]),
]


@pytest.mark.parametrize("case, data, words", BAD, ids=[c for c, _, _ in BAD])
def test_a_bad_profile_is_named_with_its_field(tmp_path, case, data, words):
    path = tmp_path / "bad.json"
    path.write_bytes(data)
    with pytest.raises(CameraError) as err:
        load_profile(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: "), msg
    for w in words:
        assert w in msg, (w, msg)


def test_the_good_profile_loads_and_nan_in_the_free_form_source_is_kept(tmp_path):
    path = tmp_path / "good.json"
    path.write_bytes(_with(source={"fit": {"sd": math.nan}}))
    profile = load_profile(path)
    cam = profile.camera
    assert (profile.equation1.k, cam.image_size, cam.cx, cam.name) == (250.0, (640, 480), 319.5, "robot")
    assert math.isnan(cam.source["fit"]["sd"])
    path.write_text(json.dumps({"k": 250, "image_size": [640.0, 480.0], "fx": None, "alignment": None}))
    profile = load_profile(path)
    cam = profile.camera
    assert cam.image_size == (640, 480) and isinstance(cam.image_size[0], int) and cam.fx is None
    assert profile.equation1.alignment.identity and profile.equation1.image_size == (640, 480)


def test_a_folder_or_a_huge_file_is_not_a_profile(tmp_path):
    with pytest.raises(CameraError, match="cannot read camera profile"):
        load_profile(tmp_path)
    big = tmp_path / "big.json"
    big.write_bytes(b" " * (2 << 20) + b'{"k": 1}')
    with pytest.raises(CameraError, match="larger than 1 MiB"):
        load_profile(big)


@pytest.mark.parametrize("case", ["k NaN", "image_size a string", "Latin-1 bytes", "deeply nested",
                                  "alignment offset NaN", "fx a boolean"])
def test_estimate_refuses_a_bad_profile_before_any_model_runs(cli, tmp_path, astronaut_path, case):
    data = next(d for c, d, _ in BAD if c == case)
    prof = tmp_path / "bad.json"
    prof.write_bytes(data)
    out = tmp_path / "o.jsonl"
    # a model file that does not exist: had the model been loaded first, that would be the message
    r = cli("estimate", astronaut_path, "--profile", prof, "--out", out, "--model", tmp_path / "none.tflite",
            "--quiet").check(2)
    assert r.err.startswith(f"egodist estimate: {prof}: "), r.err
    assert "none.tflite" not in r.err and not out.exists()
    assert len(r.err.strip().splitlines()) == 1
