"""The package's layout follows the data flow: no import cycles, and no stage imports a later one.

Every import of every module under src/egodist is read with ``ast`` (those inside functions too),
so a lazy import cannot hide an upward dependency.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PKG = SRC / "egodist"

# Stages in data-flow order: a module may import its own stage and earlier ones only.
STAGES = [
    {"errors", "safe_output", "atomic", "jsonfile"},  # shared ground: error classes, safe file writing, JSON files
    # the camera package (model, lens, frames, TF, camera files, profiles, EXIF); the old module names of its parts
    {"camera", "intrinsics", "exif", "extrinsics", "geometry"},
    {"pose", "sources"},  # frames in, keypoints out
    # keypoints -> cues -> depth (with Equation (1) and the profiles that hold a camera's fit); the typed
    # results; ``profile`` is the old name of egodist.distance.profiles
    {"distance", "results", "profile"},
    {"estimator"},  # the whole per-image path
    {"stream", "scene"},  # over time (tracking, smoothing); over people (positions, groups)
    {"output", "calibration", "ros", "web"},  # files, images, video, plots; samples -> fit -> profile; the ROS 2
    # adapter; the live web view (reads records and outputs' drawings)
    {"batch"},  # whole corpora: per-input work, the resumable journal, worker pools, Ray
    {"eval", "testing"},  # dataset readers and metrics; synthetic people for tests and benchmarks
    {"cli", "__main__", "__init__"},  # the command line and the public API
]
STAGE_OF = {name: i for i, names in enumerate(STAGES) for name in names}
# The package's __init__ re-exports the public API; it may import anything but cli.


def module_name(path: Path) -> str:
    rel = path.relative_to(SRC).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("egodist"))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("egodist"):
                found.add(mod)
                found.update(f"{mod}.{a.name}" for a in node.names if _is_module(f"{mod}.{a.name}"))
    return found


def _is_module(dotted: str) -> bool:
    p = SRC.joinpath(*dotted.split("."))
    return p.with_suffix(".py").is_file() or (p / "__init__.py").is_file()


@functools.cache  # the sources do not change during a run: read them once for all the tests here
def graph() -> dict[str, set[str]]:
    return {module_name(p): {m for m in imports_of(p) if _is_module(m)} for p in PKG.rglob("*.py")}


def top(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_every_top_level_part_has_a_stage():
    assert {top(m) for m in graph()} <= set(STAGE_OF), {top(m) for m in graph()} - set(STAGE_OF)


def test_no_stage_imports_a_later_one():
    upward = []
    for mod, deps in graph().items():
        if mod == "egodist":
            bad = [d for d in deps if top(d) == "cli"]
        else:
            bad = [d for d in deps if STAGE_OF[top(d)] > STAGE_OF[top(mod)]]
        upward += [f"{mod} -> {d}" for d in bad]
    assert upward == []


def test_nothing_outside_cli_imports_cli():
    assert [f"{m} -> {d}" for m, deps in graph().items() for d in deps
            if top(d) == "cli" and top(m) not in ("cli", "__main__")] == []


def test_only_the_command_line_imports_the_web_view():
    # The web view is one more output of a run: the pipeline, the distance model and the ROS node know
    # nothing of it (the node takes it as a sink).
    assert [f"{m} -> {d}" for m, deps in graph().items() for d in deps
            if top(d) == "web" and top(m) not in ("web", "cli")] == []


def test_no_import_cycles():
    g = graph()
    edges = {m: deps - {m} for m, deps in g.items()}
    cycles = []
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt] if nxt in stack else [node, nxt])
            elif state.get(nxt) is None:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for n in sorted(edges):
        if state.get(n) is None:
            visit(n, [n])
    assert cycles == []


def test_the_camera_package_knows_nothing_of_people():
    """egodist.camera is below the pose model and the distance model: a camera, its lens, its frames and
    its files, never a keypoint or a body."""
    bad = [f"{m} -> {d}" for m, deps in graph().items() if m.startswith("egodist.camera")
           for d in deps if top(d) not in ("camera", "errors", "safe_output", "jsonfile")]
    assert bad == []


def test_equation1_lives_with_the_distance_model():
    """Equation (1)'s k, a, b and the alignment are the distance model's (egodist.distance.equation1), not
    the camera's: CameraModel has no such field nor the equation's maths, and no module of the camera
    package names D_et, Equation1 or an alignment (a profile file's numbers are read there as numbers)."""
    from dataclasses import fields

    from egodist.camera import CameraModel

    assert {f.name for f in fields(CameraModel)} & {"k", "a", "b", "alignment"} == set()
    assert [n for n in ("k", "a", "b", "alignment", "depth", "d_et") if hasattr(CameraModel, n)] == []
    banned = {"d_et", "d_et_px", "Equation1", "Alignment", "alignment", "depth_from_d_et"}
    found = []
    for path in sorted((PKG / "camera").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = {getattr(node, "id", None), getattr(node, "attr", None), getattr(node, "arg", None)}
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                names.add(node.name)
            found += [f"{module_name(path)}: {n}" for n in names & banned]
    assert found == []


def test_the_outputs_never_import_the_distance_model():
    """The outputs translate the pipeline's records (files, images, video, ROS messages, the web view):
    none computes a distance of its own, so none imports egodist.distance or the estimator."""
    outputs = ("output", "ros", "web")
    bad = [f"{m} -> {d}" for m, deps in graph().items() if top(m) in outputs
           for d in deps if top(d) in ("distance", "estimator")]
    assert bad == []


def test_the_batch_package_knows_nothing_of_the_command_line():
    """egodist.batch takes a list of inputs and its settings (egodist.batch.settings), never flags: no
    module of it imports argparse or egodist.cli, or names an argparse Namespace."""
    bad = []
    for path in sorted((PKG / "batch").rglob("*.py")):
        me = module_name(path)
        bad += [f"{me} -> {d}" for d in imports_of(path) if top(d) == "cli"]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                bad += [f"{me} -> {a.name}" for a in node.names if a.name.split(".")[0] == "argparse"]
            elif isinstance(node, ast.ImportFrom) and not node.level and (node.module or "") == "argparse":
                bad.append(f"{me} -> {node.module}")
            elif getattr(node, "id", None) == "Namespace" or getattr(node, "attr", None) == "Namespace":
                bad.append(f"{me}: Namespace at line {getattr(node, 'lineno', '?')}")
    assert bad == []


def test_importing_egodist_loads_no_heavy_library_a_command_may_not_need():
    # `egodist --help`, a refusal and every worker start pay for what `import egodist` loads: the libraries
    # below are imported where they are used (scipy.special alone was 0.4 s of every command's start).
    import subprocess
    import sys

    heavy = ["scipy", "ai_edge_litert", "onnxruntime", "supervision", "trackers", "matplotlib", "pandas",
             "pyarrow", "ray", "rclpy", "skimage"]
    code = ("import sys, egodist, egodist.cli.main; "
            f"print(' '.join(sorted({{m.split('.')[0] for m in sys.modules}} & set({heavy!r}))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == []
