"""The dataset generator: EPIC-style manifest, determinism over workers, resume after SIGKILL,
and a validator that finds what is wrong."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from mcenv.dataset import (
    EPIC_COLUMNS,
    DatasetError,
    GenerateConfig,
    Holdouts,
    draw_heldout_codes,
    draw_heldout_pairs,
    generate,
    growth_problem,
    plan_clips,
    resolve_holdouts,
    resolve_workers,
    route_split,
    usable_cores,
    validate,
)
from mcenv.lerobot_export import LeRobotExportError, plan_export
from mcenv.scene import VIEW_RANGES
from mcenv.tasks import TASKS, get_task, task_variants
from mcenv.taxonomy import MotionCode
from predictor.data import read_annotations

TASKS_SMALL = ("press", "cut", "stir", "pick_place")


def _cfg(out: Path, clips: int = 6, **kw) -> GenerateConfig:
    return GenerateConfig(out=str(out), clips=clips, seed=3, size=32, tasks=TASKS_SMALL, **kw)


def _files(root: Path) -> dict[str, bytes]:
    skip = {"request.json"}
    return {
        str(p.relative_to(root)): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name not in skip and "rows" not in p.parts
    }


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("w1")
    generate(_cfg(out, flow=True), workers=1, show_progress=False)
    return out


def test_manifest_is_epic_style_and_reads_with_the_predictor_loader(one_worker):
    with (one_worker / "manifest.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6
    assert list(rows[0])[: len(EPIC_COLUMNS)] == list(EPIC_COLUMNS)
    records = read_annotations(one_worker / "manifest.csv")
    assert {r.task for r in records} <= set(TASKS_SMALL)
    assert all(r.motion_code is not None and r.nouns for r in records)
    card = json.loads((one_worker / "dataset_card.json").read_text())
    assert card["clips"] == 6 and sum(card["code_histogram"].values()) == 6
    assert card["parameters"]["flow"] is True and card["generator_version"]
    assert len(list((one_worker / "flow").glob("*.npz"))) == 6
    assert validate(one_worker) == []
    for row in rows:
        task = get_task(
            row["task"],
            next(v.variant for v in task_variants(row["task"]) if v.objects == row["objects"]),
        )
        assert json.loads(row["all_nouns"].replace("'", '"')) == list(task.nouns)
    assert sum(card["objects"].values()) == 6


def test_same_arguments_same_bytes_whatever_the_workers(one_worker, tmp_path):
    generate(_cfg(tmp_path, flow=True), workers=2, show_progress=False)
    assert _files(tmp_path) == _files(one_worker)


def test_plan_is_balanced_and_split_by_seed():
    plans = plan_clips(GenerateConfig(out="", clips=2 * len(TASKS), seed=1), TASKS)
    counts = {t: sum(p.task == t for p in plans) for t in TASKS}
    assert set(counts.values()) == {2}
    assert {p.split for p in plans} <= {"train", "val", "test"}
    again = plan_clips(GenerateConfig(out="", clips=2 * len(TASKS), seed=1), TASKS)
    assert plans == again
    held = plan_clips(GenerateConfig(out="", clips=40, seed=1, split_appearance=True), TASKS)
    assert all((p.appearance == "heldout") == (p.seed % 10 == 2) for p in held)
    assert all((p.split == "heldout_appearance") == (p.seed % 10 == 2) for p in held)
    assert {p.split for p in held} == {"train", "val", "test", "heldout_appearance"}


def test_workers_zero_means_one_per_core_and_never_more_than_the_clips():
    assert resolve_workers(0, 10_000) == usable_cores()
    assert resolve_workers(0, 1) == 1
    assert resolve_workers(3, 2) == 2
    assert resolve_workers(1, 0) == 1
    with pytest.raises(ValueError, match="workers must be 0"):
        resolve_workers(-2, 5)


def test_sigkill_then_rerun_finishes_exactly_once(one_worker, tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "mcenv",
        "generate",
        "--out",
        str(tmp_path),
        "--clips",
        "6",
        "--seed",
        "3",
        "--size",
        "32",
        "--tasks",
        ",".join(TASKS_SMALL),
        "--flow",
        "--workers",
        "1",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list((tmp_path / "rows").glob("*.json"))) < 2:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / "manifest.csv").exists()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert _files(tmp_path) == _files(one_worker)
    assert not list(tmp_path.rglob("*.tmp"))


def test_validate_names_what_is_wrong(one_worker, tmp_path):
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(one_worker, broken)
    video = sorted((broken / "videos").glob("*.mp4"))[0]
    video.write_bytes(b"truncated")
    flow = sorted((broken / "flow").glob("*.npz"))[1]
    flow.write_bytes(flow.read_bytes()[:-100])
    problems = validate(broken)
    assert any(video.name in p for p in problems)
    assert any(f"{flow.name}: unreadable" in p for p in problems), problems
    (broken / "manifest.csv").write_text((broken / "manifest.csv").read_text() + "x\n")
    assert any("checksum" in p for p in validate(broken))
    r = subprocess.run(
        [sys.executable, "-m", "mcenv", "validate", str(broken)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 1 and "problem" in r.stderr


def test_validate_re_measures_every_clip_and_names_the_one_whose_physics_changed(
    one_worker, tmp_path
):
    """The label is re-derived from the stored trajectory, not read back from what the generator
    wrote beside it: a trajectory edited so that the active unit never touches the passive object
    measures a non-contact code, and validate names that clip; one padded with rest does not."""
    import shutil

    import numpy as np

    from mcenv.labeller import measure_code
    from mcenv.trajectory import Trajectory

    broken = tmp_path / "edited"
    shutil.copytree(one_worker, broken)
    with (broken / "manifest.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    contact_rows = [r for r in rows if r["motion_code"][0] == "1"]
    assert len(contact_rows) >= 2
    clips = [r["video_id"][: -len(r["camera"]) - 1] for r in contact_rows[:2]]
    edited, padded = (broken / "trajectories" / f"{clip}.npz" for clip in clips)
    traj = Trajectory.load(edited)
    traj.contact = np.zeros_like(traj.contact)
    traj.penetration = np.zeros_like(traj.penetration)
    traj.save(edited)
    assert str(measure_code(traj)[0])[:3] == "000"
    rest = Trajectory.load(padded)
    keep = np.concatenate([np.arange(len(rest)), np.full(40, len(rest) - 1)])
    for name in ("active_pos", "active_quat", "passive_pos", "passive_quat", "contact",
                 "penetration", "deformation", "pieces", "force", "joint_pos", "joint_vel",
                 "touched"):  # fmt: skip
        setattr(rest, name, getattr(rest, name)[keep])
    rest.save(padded)
    problems = validate(broken)
    assert len(problems) == 1 and edited.stem in problems[0], problems
    assert f"the manifest says {contact_rows[0]['motion_code']}" in problems[0]


def test_other_arguments_into_the_same_folder_are_refused(one_worker):
    with pytest.raises(ValueError, match="other arguments"):
        generate(_cfg(one_worker, clips=7, flow=True, fps=5.0), show_progress=False)
    with pytest.raises(ValueError, match="cannot grow from 6 to 5 clips: it holds 6"):
        generate(_cfg(one_worker, clips=5, flow=True), show_progress=False)
    with pytest.raises(ValueError, match="unknown task"):
        plan_clips(GenerateConfig(out="", clips=1, tasks=("juggle",)), TASKS)


def test_a_folder_started_by_another_generator_version_is_refused(tmp_path):
    cfg = _cfg(tmp_path, clips=1)
    old = {**cfg.identity(), "tasks": list(cfg.tasks), "cameras": list(cfg.cameras)}
    (tmp_path / "request.json").write_text(json.dumps(old, sort_keys=True))
    with pytest.raises(ValueError, match="generator version 1, this is version"):
        generate(cfg, show_progress=False)
    assert not (tmp_path / "manifest.csv").exists()


def _values(codes) -> set[tuple[int, int]]:
    return {(i, v) for c in codes for i, v in enumerate(MotionCode.parse(c).components)}


def test_heldout_codes_leave_every_component_value_in_train():
    table = sorted({str(get_task(t).code) for t in TASKS})
    held = draw_heldout_codes(table, 6, seed=4)
    assert len(held) == 6 and set(held) <= set(table)
    assert _values([c for c in table if c not in held]) == _values(table)
    assert draw_heldout_codes(table, 6, seed=4) == held != draw_heldout_codes(table, 6, seed=5)
    with pytest.raises(DatasetError, match="K must be in 1"):
        draw_heldout_codes(table, len(table), seed=0)
    with pytest.raises(DatasetError, match="can be held out while the rest still show"):
        draw_heldout_codes(table, len(table) - 1, seed=0)
    cfg = GenerateConfig(out="", clips=1, holdout_codes="101-0-01-01-0, 000-0-00-01-0")
    assert resolve_holdouts(cfg).codes == ("000-0-00-01-0", "101-0-01-01-0")
    with pytest.raises(DatasetError, match="no chosen task declares code 110-0-00-00-0"):
        resolve_holdouts(GenerateConfig(out="", clips=1, holdout_codes="110-0-00-00-0"))
    with pytest.raises(DatasetError, match="interaction"):
        resolve_holdouts(GenerateConfig(out="", clips=1, holdout_codes="010-0-00-00-0"))


def test_heldout_pairs_keep_their_code_and_their_objects_in_train():
    pairs = {(v.objects, str(v.code)) for t in TASKS for v in task_variants(t)}
    held = draw_heldout_pairs(pairs, seed=2)
    assert held and len({c for _, c in held}) == len(held)
    train = pairs - set(held)
    seen = {part for o, _ in train for part in o.split(">")}
    for objects, code in held:
        assert any(c == code for _, c in train), code
        assert set(objects.split(">")) <= seen, objects
    h = Holdouts(codes=("100-0-01-00-1",), pairs=(("cup>bowl", "000-0-00-01-0"),))
    assert route_split("train", h, "100-0-01-00-1", "100-0-01-00-1", "hand>button") == (
        "heldout_codes"
    )
    assert route_split("val", h, "101-0-01-00-0", "100-0-01-00-1", "hand>patty") == (
        "heldout_codes"
    )
    assert route_split("test", h, "000-0-00-01-0", "000-0-00-01-0", "cup>bowl") == (
        "heldout_objects"
    )
    assert route_split("test", h, "000-0-00-01-0", "000-0-00-01-0", "cup>plate") == "test"


HELD_TASKS = ("pour", "press", "cut")


def _held_cfg(out: Path) -> GenerateConfig:
    return GenerateConfig(
        out=str(out),
        clips=6,
        seed=6,
        size=32,
        tasks=HELD_TASKS,
        cameras=("ego", "ego-third-50"),
        split_appearance=True,
        holdout_codes="100-0-01-00-1",
        holdout_objects=True,
        holdout_views=True,
    )


def test_heldout_splits_are_written_and_named_in_the_card(tmp_path):
    out = tmp_path / "held"
    generate(_held_cfg(out), show_progress=False)
    with (out / "manifest.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    by_split: dict[str, list[dict]] = {}
    for r in rows:
        by_split.setdefault(r["split"], []).append(r)
    trained = by_split.get("train", []) + by_split.get("val", [])
    assert trained and all(r["motion_code"] != "100-0-01-00-1" for r in trained)
    assert by_split["heldout_codes"] and all(
        r["declared_code"] == "100-0-01-00-1" for r in by_split["heldout_codes"]
    )
    assert not any(
        (r["objects"], r["declared_code"]) == ("cup>bowl", "000-0-00-01-0") for r in trained
    )
    test_clips = {r["uid"][: -len("_ego")] for r in by_split["test"] if r["camera"] == "ego"}
    views = by_split["heldout_views"]
    assert views and {r["camera"] for r in views} == {"ego-heldout"}
    assert {r["uid"][: -len("_ego-heldout")] for r in views} == test_clips
    assert {r["camera"] for r in rows if r["split"] != "heldout_views"} == {"ego", "ego-third-50"}
    card = json.loads((out / "dataset_card.json").read_text())
    holds = card["holdouts"]
    assert holds["heldout_codes"]["codes"] == ["100-0-01-00-1"]
    assert holds["heldout_objects"]["pairs"] == ["cup>bowl 000-0-00-01-0"]
    assert holds["heldout_views"]["range"]["distance"] == list(VIEW_RANGES["heldout"].distance)
    assert "heldout_appearance" in holds and holds["test"]["rows"] == len(by_split["test"])
    assert card["rows_per_split"] == {k: len(v) for k, v in sorted(by_split.items())}
    assert validate(out) == []
    # resume: a clip's row file gone, the same command finishes it to the same bytes
    before = _files(out)
    sorted((out / "rows").glob("*.json"))[-1].unlink()
    (out / "manifest.csv").unlink()
    generate(_held_cfg(out), show_progress=False)
    assert _files(out) == before


def test_bad_views_and_holdout_requests_are_refused():
    with pytest.raises(DatasetError, match="--cameras: camera must be one of"):
        plan_clips(GenerateConfig(out="", clips=1, cameras=("side",)), TASKS)
    with pytest.raises(DatasetError, match="ego-heldout cannot also be a training camera"):
        plan_clips(
            GenerateConfig(out="", clips=1, cameras=("ego-heldout",), holdout_views=True), TASKS
        )


def test_a_held_out_view_asked_for_by_name_shows_every_clip(tmp_path):
    """``mcenv score --camera ego-heldout`` asks for it alone, without --holdout-views: every
    fresh demo is rendered from it, not only the test episodes."""
    out = tmp_path / "far"
    cfg = GenerateConfig(out=str(out), clips=5, seed=4, size=32, codes=CODE_LIST[0],
                         cameras=("ego-heldout",))  # fmt: skip
    generate(cfg, show_progress=False)
    with (out / "manifest.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 5 and {r["camera"] for r in rows} == {"ego-heldout"}
    assert {r["split"] for r in rows} - {"test"}, "clips of other splits are shown too"


def test_camera_draw_gives_each_episode_one_view_and_changes_nothing_else(tmp_path):
    draw = ("ego", "third", "top")
    cfg = GenerateConfig(out="", clips=60, seed=5, codes="all", camera_draw=draw)
    plans = plan_clips(cfg, TASKS)
    plain = plan_clips(dataclasses.replace(cfg, camera_draw=()), TASKS)
    assert plans == plan_clips(cfg, TASKS)
    assert all(len(p.views) == 1 and p.views[0] in draw for p in plans)
    counts = Counter(p.views[0] for p in plans)
    assert set(counts) == set(draw) and min(counts.values()) >= 10  # 20 each expected
    strip = [dataclasses.replace(p, views=()) for p in plans]
    assert strip == [dataclasses.replace(p, views=()) for p in plain]
    held = plan_clips(dataclasses.replace(cfg, holdout_views=True), TASKS)
    assert all(p.views[1:] == ("ego-heldout",) for p in held if p.split == "test")
    with pytest.raises(DatasetError, match="--camera-draw: camera must be one of"):
        plan_clips(dataclasses.replace(cfg, camera_draw=("ego", "side")), TASKS)
    with pytest.raises(DatasetError, match="leave --cameras out"):
        plan_clips(dataclasses.replace(cfg, cameras=("third",)), TASKS)
    out = tmp_path / "drawn"
    small = dataclasses.replace(cfg, out=str(out), clips=4, size=32, seed=2, codes=CODE_LIST[0])
    generate(small, show_progress=False)
    with (out / "manifest.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    wanted = {p.uid: p.views[0] for p in plan_clips(small, TASKS)}
    assert {r["uid"][: -len(r["camera"]) - 1]: r["camera"] for r in rows} == wanted
    card = json.loads((out / "dataset_card.json").read_text())
    assert card["clips"] == 4 and sum(card["splits"].values()) == 4
    assert card["parameters"]["camera_draw"] == list(draw)
    assert validate(out) == []
    with pytest.raises(LeRobotExportError, match="same cameras in every episode"):
        plan_export(out)


# ----- code-first ---------------------------------------------------------------------------

CODE_LIST = ("000-0-01-00-0", "100-0-00-01-0", "101-1-01-00-0", "111-0-01-00-1")
"""Four codes from four contexts (hover, tap, carry, cut)."""


def _code_cfg(out: Path, clips: int = 6, **kw) -> GenerateConfig:
    return GenerateConfig(
        out=str(out), clips=clips, seed=8, size=32, codes=",".join(CODE_LIST), **kw
    )


@pytest.fixture(scope="module")
def code_first(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("codes1")
    generate(_code_cfg(out, flow=True, holdout_codes="100-0-00-01-0"), show_progress=False)
    return out


def test_code_first_plan_draws_codes_uniformly_then_a_scene_for_each():
    import mcenv

    reachable = [str(c) for c in mcenv.reachable_codes()]
    cfg = GenerateConfig(out="", clips=3 * len(reachable), seed=2, codes="all")
    plans = plan_clips(cfg, TASKS)
    assert plans == plan_clips(cfg, TASKS)
    assert {p.code: sum(q.code == p.code for q in plans) for p in plans} == dict.fromkeys(
        reachable, 3
    )
    for p in plans[:20]:
        assert p.task == mcenv.context_for(p.code, p.seed).task
    assert {p.split for p in plans} == {"train", "val", "test"}
    table = {str(r.code) for r in mcenv.VERB_TABLE}
    chosen = {p.code for p in plan_clips(GenerateConfig(out="", clips=60, codes="table"), TASKS)}
    assert chosen and chosen <= table & set(reachable)


def test_balance_components_makes_each_components_values_about_equally_frequent():
    from mcenv.taxonomy import COMPONENTS

    def shares(balance: str) -> list[np.ndarray]:
        cfg = GenerateConfig(out="", clips=600, seed=1, codes="all", balance=balance)
        comps = np.array([MotionCode.parse(p.code).components for p in plan_clips(cfg, TASKS)])
        return [np.unique(comps[:, j], return_counts=True)[1] / len(comps) for j in range(5)]

    uniform, balanced = shares("none"), shares("components")
    for name, b in zip(COMPONENTS, balanced, strict=True):
        assert b.max() - b.min() <= 0.02, (name, b)
    # uniform codes are not balanced per component (passive: most codes have a still object)
    assert uniform[4].max() - uniform[4].min() > 0.3


def test_code_first_holds_out_codes_drawn_from_the_chosen_codes():
    import mcenv

    cfg = GenerateConfig(out="", clips=400, seed=5, codes="all", holdout_codes="12")
    held = resolve_holdouts(cfg).codes
    reachable = {str(c) for c in mcenv.reachable_codes()}
    assert len(held) == 12 and set(held) <= reachable
    assert not set(held) <= {str(get_task(t).code) for t in TASKS}  # not the tasks' codes
    plans = plan_clips(cfg, TASKS)
    assert all((p.split == "heldout_codes") == (p.code in held) for p in plans)
    listed = GenerateConfig(out="", clips=4, codes=",".join(CODE_LIST), holdout_codes="12")
    with pytest.raises(DatasetError, match="K must be in 1..3"):
        resolve_holdouts(listed)
    other = dataclasses.replace(listed, holdout_codes="000-0-00-01-0")
    with pytest.raises(DatasetError, match="do not include code 000-0-00-01-0"):
        resolve_holdouts(other)


def test_bad_code_first_requests_are_refused():
    chop = r"--codes: no composed motion for 110-0-00-00-1: the contexts for 110-\*-\*-\*-1 \(chop"
    with pytest.raises(DatasetError, match=chop):
        plan_clips(GenerateConfig(out="", clips=1, codes="110-0-00-00-1"), TASKS)
    with pytest.raises(DatasetError, match="--codes: .*or give one of tasks, all, table"):
        plan_clips(GenerateConfig(out="", clips=1, codes="everything"), TASKS)
    with pytest.raises(DatasetError, match="--tasks chooses task-first clips"):
        plan_clips(GenerateConfig(out="", clips=1, codes="all", tasks=("pour",)), TASKS)
    with pytest.raises(DatasetError, match="--balance components draws codes"):
        plan_clips(GenerateConfig(out="", clips=1, balance="components"), TASKS)
    with pytest.raises(DatasetError, match="--balance must be one of"):
        plan_clips(GenerateConfig(out="", clips=1, codes="all", balance="codes"), TASKS)


def test_code_first_clips_are_labelled_by_the_labeller_with_their_scenes_nouns(code_first):
    import mcenv

    with (code_first / "manifest.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6 and {r["declared_code"] for r in rows} <= set(CODE_LIST)
    assert validate(code_first) == []  # every label re-measured from the stored physics
    for r in rows:
        comp = mcenv.context_for(r["declared_code"], int(r["seed"]))
        scene = get_task(comp.task, comp.variant)
        assert (r["task"], r["objects"]) == (scene.name, scene.objects)
        assert json.loads(r["all_nouns"].replace("'", '"')) == list(scene.nouns)
        assert (r["split"] == "heldout_codes") == (
            "100-0-00-01-0" in (r["declared_code"], r["motion_code"])
        )
    assert read_annotations(code_first / "manifest.csv")
    card = json.loads((code_first / "dataset_card.json").read_text())
    assert card["parameters"]["codes"] == ",".join(CODE_LIST)
    assert card["code_first"]["chosen_codes"] == 4
    variety = card["variety"]
    assert sum(variety["codes_per_object_set"].values()) >= len(variety["contexts_per_code"])
    assert set(variety["contexts_per_code"]) == {r["motion_code"] for r in rows}
    assert card["holdouts"]["heldout_codes"]["codes"] == ["100-0-00-01-0"]


def test_code_first_same_bytes_over_workers_and_after_a_resume(code_first, tmp_path):
    cfg = _code_cfg(tmp_path, flow=True, holdout_codes="100-0-00-01-0")
    generate(cfg, workers=2, show_progress=False)
    assert _files(tmp_path) == _files(code_first)
    sorted((tmp_path / "rows").glob("*.json"))[2].unlink()
    (tmp_path / "manifest.csv").unlink()
    generate(cfg, show_progress=False)
    assert _files(tmp_path) == _files(code_first)
    with pytest.raises(ValueError, match="other arguments"):
        generate(dataclasses.replace(cfg, balance="components"), show_progress=False)


def test_a_folder_grown_to_more_clips_is_the_folder_made_with_them(code_first, tmp_path):
    cfg = _code_cfg(tmp_path, flow=True, holdout_codes="100-0-00-01-0")
    generate(dataclasses.replace(cfg, clips=4), show_progress=False)
    first = _files(tmp_path)
    assert len(read_annotations(tmp_path / "manifest.csv")) == 4
    generate(cfg, show_progress=False)
    grown = _files(tmp_path)
    assert grown == _files(code_first)
    assert all(grown[name] == data for name, data in first.items() if name.startswith("videos"))
    assert json.loads((tmp_path / "request.json").read_text())["clips"] == 6


def test_growth_is_refused_where_the_first_clips_or_held_out_sets_would_change():
    base = GenerateConfig(out="", clips=40, seed=3, codes="all")
    assert growth_problem(base, dataclasses.replace(base, clips=80)) == ""
    assert "other than --clips" in growth_problem(base, dataclasses.replace(base, seed=4))
    assert "more than --clips" in growth_problem(base, dataclasses.replace(base, clips=20))
    objects = dataclasses.replace(base, holdout_objects=True)
    more = dataclasses.replace(objects, clips=400)
    assert resolve_holdouts(objects).pairs != resolve_holdouts(more).pairs
    assert "held-out sets" in growth_problem(objects, more)
    tasks = _cfg(Path(""), clips=5, holdout_objects=True)
    assert growth_problem(tasks, dataclasses.replace(tasks, clips=50)) == ""


def test_code_first_heldout_objects_keep_the_code_and_the_objects_in_train():
    cfg = GenerateConfig(out="", clips=200, seed=3, codes="all", holdout_objects=True)
    pairs = resolve_holdouts(cfg).pairs
    assert pairs
    from mcenv.dataset import code_draws, context_objects

    seen = {(context_objects(c, s)[1], c) for c, s in code_draws(cfg)}
    train = seen - set(pairs)
    for objects, code in pairs:
        assert (objects, code) in seen and any(c == code for _, c in train)


def test_code_first_clips_replay_their_composed_episode_for_the_exporters(code_first):
    from mcenv.clip_replay import EpisodeRecorder, clip_episodes, replay_clip
    from mcenv.env import MotionCodeKitchenEnv

    clips = clip_episodes(code_first)
    assert [c.code for c in clips] == [
        p.code
        for p in plan_clips(_code_cfg(code_first, flow=True, holdout_codes="100-0-00-01-0"), TASKS)
    ]
    recorder = EpisodeRecorder(MotionCodeKitchenEnv())
    try:
        for clip in clips[:3]:
            assert replay_clip(recorder, clip)["executed_code"] == clip.motion_code
    finally:
        recorder.close()


def test_generate_cli_refuses_a_code_no_composed_motion_performs_in_one_line(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "mcenv", "generate", "--out", str(tmp_path), "--clips", "1",
         "--codes", "110-0-00-00-1"],
        capture_output=True,
        text=True,
        timeout=120,
    )  # fmt: skip
    assert r.returncode != 0
    assert r.stderr.strip().count("\n") == 0, r.stderr
    assert "--codes: no composed motion for 110-0-00-00-1" in r.stderr
