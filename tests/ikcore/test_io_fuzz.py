"""Property-based fuzzing of the loaders: random mutations of valid files (byte flips, deletions,
insertions, truncations; type swaps and deletions in the JSON tree) never escape as anything but
an :class:`~ikcore.errors.IkError` — no crash, no traceback for the user."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ikcore.errors import IkError
from ikcore.fuzz_cases import INSERTS
from ikcore.io import dh_from_dict, dh_from_text, import_urdf, scene_from_dict
from ikcore.io._reading import decode_text, parse_json

ROOT = Path(__file__).parents[2]
SCENES = ROOT / "assets" / "scenes"
ROBOTS = ROOT / "assets" / "robots"
DATA = ROOT / "tests" / "data"
SHARED = ROOT.parent / "shared" / "urdf"

SCENE_FILES = [*sorted(SCENES.glob("*.json")), DATA / "scene_urdf.json", DATA / "scene_v0.json"]
URDF_FILES = sorted(DATA.glob("*.urdf")) + sorted((DATA / "bad").glob("*.urdf"))
if SHARED.is_dir():
    URDF_FILES += [SHARED / "panda.urdf"]
SCENE_BYTES = {p: p.read_bytes() for p in SCENE_FILES}
URDF_BYTES = {p: p.read_bytes() for p in URDF_FILES}
DH_JSON = json.loads((ROBOTS / "panda.dh.json").read_text())
DH_TEXT = (ROBOTS / "ur5.dh").read_bytes()

FUZZ = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@st.composite
def mutated_bytes(draw: st.DrawFn, data: bytes) -> bytes:
    b = bytearray(data)
    for _ in range(draw(st.integers(1, 6))):
        if not b:
            break
        i = draw(st.integers(0, len(b) - 1))
        op = draw(st.sampled_from(["flip", "delete", "insert", "truncate", "dup", "byte"]))
        if op == "flip":
            b[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "delete":
            del b[i : i + draw(st.integers(1, 40))]
        elif op == "insert":
            b[i:i] = draw(st.sampled_from(INSERTS))  # the fuzzer's own insertions (ikcore.fuzz)
        elif op == "truncate":
            del b[i:]
        elif op == "dup":
            j = draw(st.integers(i, min(len(b), i + 200)))
            b[j:j] = b[i:j]
        else:
            b[i] = draw(st.integers(0, 255))
    return bytes(b)


def load_scene_bytes(data: bytes, base: Path) -> None:
    """What load_scene does after reading the file."""
    scene_from_dict(
        parse_json(decode_text(data, "fuzz.json"), "fuzz.json"), location="fuzz.json", base_dir=base
    )


JSON_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**6), 10**6)
    | st.sampled_from([0, -1, 10**30, 10**6, 2**63])
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=6)
    | st.sampled_from(["revolute", "free", "ball", "tip", "pose", "loop", "com", "flange", "", "panda"]),
    lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=6), c, max_size=3),
    max_leaves=6,
)


def _paths(obj: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.extend(_paths(v, (*prefix, k)))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out.extend(_paths(v, (*prefix, i)))
    return out


@st.composite
def mutated_tree(draw: st.DrawFn, data: Any) -> Any:
    d = copy.deepcopy(data)
    for _ in range(draw(st.integers(1, 4))):
        paths = _paths(d)
        path = draw(st.sampled_from(paths))
        if not path:
            continue
        parent = d
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        op = draw(st.sampled_from(["replace", "replace", "delete", "wrap", "extra_key", "duplicate"]))
        if op == "replace":
            parent[key] = draw(JSON_VALUES)
        elif op == "delete":
            del parent[key]
        elif op == "wrap":
            parent[key] = [parent[key]] if draw(st.booleans()) else {"x": parent[key]}
        elif op == "extra_key" and isinstance(parent, dict):
            parent[draw(st.text(max_size=6))] = draw(JSON_VALUES)
        elif op == "duplicate" and isinstance(parent, list):
            parent.insert(key, copy.deepcopy(parent[key]))
    return d


def _ok_or_ikerror(fn, *args, **kw) -> None:
    try:
        fn(*args, **kw)
    except IkError:
        pass


@pytest.mark.parametrize("path", SCENE_FILES, ids=lambda p: p.stem)
@FUZZ
@given(data=st.data())
def test_scene_byte_mutations(path: Path, data: st.DataObject) -> None:
    blob = data.draw(mutated_bytes(SCENE_BYTES[path]))
    _ok_or_ikerror(load_scene_bytes, blob, path.parent)


@pytest.mark.parametrize("path", SCENE_FILES, ids=lambda p: p.stem)
@FUZZ
@given(data=st.data())
def test_scene_tree_mutations(path: Path, data: st.DataObject) -> None:
    tree = data.draw(mutated_tree(json.loads(SCENE_BYTES[path])))
    _ok_or_ikerror(scene_from_dict, tree, location="fuzz.json", base_dir=path.parent)


@pytest.mark.parametrize("path", URDF_FILES, ids=lambda p: p.name)
@FUZZ
@given(data=st.data())
def test_urdf_byte_mutations(path: Path, data: st.DataObject) -> None:
    blob = data.draw(mutated_bytes(URDF_BYTES[path]))
    _ok_or_ikerror(import_urdf, blob, root_free=data.draw(st.booleans()))


@FUZZ
@given(data=st.data())
def test_dh_mutations(data: st.DataObject) -> None:
    _ok_or_ikerror(dh_from_dict, data.draw(mutated_tree(DH_JSON)), location="fuzz.dh.json")
    blob = data.draw(mutated_bytes(DH_TEXT))

    def text_table(b: bytes) -> None:
        dh_from_text(decode_text(b, "fuzz.dh"), location="fuzz.dh")

    _ok_or_ikerror(text_table, blob)


# -- the seeded fuzzer (ikcore.fuzz), CI size, with a headless render of every accepted case -----------
# Before (issue 13): scene_from_dict let mutated dicts out as RecursionError / TypeError, lone
# surrogates were accepted (then check crashed printing the name and Save raised
# UnicodeEncodeError), and out-of-range numbers were accepted and broke the first solve / render.


class _Render:
    """on_accepted hook: draw one frame of the accepted scene in the viewer, headless, as the
    window would (live Playground: the solve, the panels, the overlays). The workspace overlay
    samples 200,000 configurations, so it is drawn for every 10th accepted scene of <= 12 DOF."""

    def __init__(self, host) -> None:
        self.host = host
        self.count = 0
        self.workspace = 0

    def __call__(self, scene, case) -> None:
        from app.features.scenes import state_from_scene
        from app.playground import Playground

        state = state_from_scene(scene)
        state.ui.show_workspace = self.count % 10 == 0 and scene.model.nq <= 12
        self.workspace += state.ui.show_workspace
        app = Playground(state, live=True)
        self.host.run(app.build, frames=1)
        img = self.host.read_pixels(3)
        self.count += 1
        assert img.shape == (72, 128, 3) and img.std() > 0, "blank frame"
        assert not state.error, state.error
        if scene.goals:  # without goals the viewer says so ("a problem needs at least one goal")
            assert not state.message.startswith(f"solver {state.solver}:"), state.message


def test_seeded_fuzzer_ci_run() -> None:
    """2,000 seeded cases over every seed kind: each refused with a located IkError, or loaded,
    solved, saved, reopened and drawn without an exception."""
    from app.hosts.headless import HeadlessHost
    from ikcore import fuzz

    with HeadlessHost(128, 72, msaa=0) as host:
        render = _Render(host)
        report = fuzz.run(2000, seed=0, on_accepted=render)
    print(report.summary(), f"rendered {render.count} (workspace overlay on {render.workspace})")
    failures = [fuzz.describe(c, d) for c, d in (report.untyped + report.broken)[:5]]
    assert report.cases == 2000
    assert not report.untyped and not report.broken, "\n\n".join(failures)
    assert render.count == report.accepted
    # both outcomes are exercised, and every kind of seed
    assert report.accepted >= 150 and report.refused >= 1000
    assert set(report.by_kind) >= {"dict", "scene", "urdf", "dh", "dh_json", "special"}


def test_fuzzer_is_reproducible_and_mutates() -> None:
    from ikcore import fuzz_cases

    a = [(c.kind, c.seed, c.mutations) for c in fuzz_cases.cases(60, seed=7)]
    b = [(c.kind, c.seed, c.mutations) for c in fuzz_cases.cases(60, seed=7)]
    c = [(c.kind, c.seed, c.mutations) for c in fuzz_cases.cases(60, seed=8)]
    assert a == b and a != c
    assert all(m for _, _, m in a)
    seeds = fuzz_cases.seeds()
    assert len(seeds["scene"]) >= 10 and seeds["urdf"] and seeds["dh"] and seeds["dh_json"]


def test_fuzzer_counts_escapes_and_broken_scenes(monkeypatch: pytest.MonkeyPatch) -> None:
    """The fuzzer itself can fail: an untyped exception and an accepted scene that breaks are
    counted (and the command exits 1)."""
    from ikcore import fuzz, fuzz_cases
    from ikcore.io import scene as scene_mod

    files = fuzz_cases.seeds()  # before the patch: the seeds are checked to load
    calls = {"n": 0}
    real = scene_mod.scene_from_dict

    def flaky(data, **kw):
        calls["n"] += 1
        if calls["n"] % 3 == 0:
            raise KeyError("escaped")
        return real(data, **kw)

    monkeypatch.setattr(scene_mod, "scene_from_dict", flaky)

    def breaks(scene, case):
        raise RuntimeError("render failed")

    report = fuzz.run(60, seed=1, on_accepted=breaks, seed_files=files)
    assert report.untyped and "KeyError" in report.untyped[0][1]
    assert any("render failed" in detail for _, detail in report.broken)
    monkeypatch.undo()
    assert fuzz.main(["--cases", "12", "--seed", "3"]) == 0


def test_mutator_survives_its_own_hostile_values() -> None:
    """Mutating already-mutated trees (a 400-digit int, NaN, nesting) never breaks the fuzzer
    itself (before: OverflowError multiplying 10**400 by 1e6 stopped a --long run)."""
    import random

    from ikcore import fuzz_cases

    rng = random.Random(3)
    tree: object = {"a": [10**400, 2, 1.5, "x"], "b": {"c": None}}
    for _ in range(2000):
        out, done = fuzz_cases.mutate_tree(tree, rng)
        assert done
        if isinstance(out, dict) and out and not any("nested" in d for d in done):
            tree = out  # mutate the mutant next (deep ones are left: they only get deeper)
