"""Every command through the real CLI, on an SQLite file and on a PostgreSQL database.

One module-scoped run per engine drives ``labeltool --db URL`` (click's CliRunner, as
tests/test_cli.py does) through the whole pipeline on the same synthetic dataset:
``db upgrade``, ``ingest``, ``status``, ``users``, ``propose``, ``sample``, ``assign``,
residents' edits through the UI's own save functions, ``progress`` (JSON, CSV, charts),
``export yolo|coco`` and ``evaluate``. The per-engine tests check real results; the last
tests check that both engines give the same answers wherever the answer is deterministic.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from labeltool.cli import cli
from labeltool.store import Store

ENGINES = ("sqlite", "postgresql")
PASSWORD = "s3cret-pass"
N_VIDEOS, DURATION_S, FRAMES_PER_VIDEO = 2, 2.0, 30  # 2 s at the stored 15 fps
SELECTED = 10  # frames per video the sampler picks for annotation


@dataclass
class Pipeline:
    """What one engine's run printed and wrote."""

    engine: str
    url: str
    out: Path
    json: dict[str, Any] = field(default_factory=dict)
    text: dict[str, str] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)
    edits: dict[str, int] = field(default_factory=dict)

    @property
    def total_s(self) -> float:
        return sum(self.seconds.values())


def invoke(p: Pipeline, name: str, *args: str, input: str | None = None, as_json: bool = False) -> str:
    t0 = time.perf_counter()
    result = CliRunner().invoke(cli, ["--db", p.url, *args], input=input, catch_exceptions=False)
    p.seconds[name] = time.perf_counter() - t0
    assert result.exit_code == 0, f"{p.engine}: labeltool {' '.join(args)}\n{result.output[-3000:]}"
    p.text[name] = result.stdout
    if as_json:
        p.json[name] = json.loads(result.stdout)
    return result.stdout


def resident_edits(store: Store, resident: str, lane: int) -> int:
    """Corrections through the UI's save functions on the frames the sampler selected.

    Per selected frame, by its position k: accept both tools; move the right tip and accept
    the left; mark the left absent and reject the right; shrink the left mask. Lane 1 only
    accepts both tools (a second annotator for agreement). Returns the revisions written.
    """
    from scipy.ndimage import binary_erosion
    from sqlalchemy import func, select

    from labeltool.curate import actions
    from labeltool.curate.users import SessionUser
    from labeltool.store.models import Assignment, Frame, FrameSelection, Revision, User

    def _work(s):
        user = s.scalar(select(User).where(User.name == resident))
        vids = sorted(s.scalars(select(Assignment.video_id).where(Assignment.user_id == user.id,
                                                                   Assignment.lane == lane, Assignment.active)))
        frames = {v: sorted(s.scalars(select(Frame.index).join(FrameSelection, FrameSelection.frame_id == Frame.id)
                                      .where(Frame.video_id == v).distinct())) for v in vids}
        return SessionUser(id=user.id, name=user.name, role=user.role), frames

    user, frames = store.read(_work)
    for vid, indices in frames.items():
        for k, idx in enumerate(indices):
            view = actions.load_view(store, user, vid, idx)
            v, labels = view.versions, view.labels
            if lane or k % 4 == 0:
                results = [actions.set_frame_status(store, user, vid, idx, v, "accepted")]
            elif k % 4 == 1:
                tip = labels["right"].tip_xy or (320.0, 240.0)
                (h, w), (dx, dy) = labels["right"].size_hw, (3, 2)  # nudge the tip, inwards at a border
                moved = (tip[0] + dx if tip[0] + dx < w else tip[0] - dx, tip[1] + dy if tip[1] + dy < h else tip[1] - dy)
                results = [actions.set_tip(store, user, vid, idx, "right", v["right"], moved),
                           actions.set_status(store, user, vid, idx, "left", v["left"], "accepted")]
            elif k % 4 == 2:
                results = [actions.mark_absent(store, user, vid, idx, "left", v["left"]),
                           actions.set_status(store, user, vid, idx, "right", v["right"], "rejected")]
            else:
                smaller = binary_erosion(labels["left"].mask, iterations=2)
                results = [actions.save_mask(store, user, vid, idx, "left", v["left"], smaller)]
            assert all(r.changed for r in results), [r.message for r in results]
    return store.read(lambda s: s.scalar(select(func.count()).select_from(Revision).where(Revision.user_id == user.id)))


def run_pipeline(p: Pipeline, dataset: Path) -> Pipeline:
    invoke(p, "db upgrade", "db", "upgrade")
    invoke(p, "ingest", "ingest", str(dataset))
    invoke(p, "status", "status", "--json", as_json=True)
    for name, role in (("ana", "resident"), ("bea", "resident"), ("leo", "lead")):
        invoke(p, f"users add {name}", "users", "add", name, "--role", role, input=PASSWORD + "\n")
    invoke(p, "users list", "users", "list")
    invoke(p, "propose", "propose", "--proposer", "classical")
    invoke(p, "sample", "sample", "--n", str(N_VIDEOS), "--val", "1", "--frames-per-video", str(SELECTED),
           "--seed", "3", "--json", as_json=True)
    invoke(p, "assign", "assign", "--residents", "ana")
    invoke(p, "assign lane 1", "assign", "--residents", "bea", "--lane", "1")
    store = Store.open(p.url)
    try:
        t0 = time.perf_counter()
        p.edits = {"ana": resident_edits(store, "ana", 0), "bea": resident_edits(store, "bea", 1)}
        p.seconds["edits"] = time.perf_counter() - t0
    finally:
        store.close()
    invoke(p, "progress", "progress", "--json", as_json=True)
    invoke(p, "progress files", "progress", "--csv", str(p.out / "csv"), "--charts", str(p.out / "charts"))
    invoke(p, "export yolo", "export", "yolo", str(p.out / "yolo"), "--status", "accepted", "--status", "corrected",
           "--json", as_json=True)
    invoke(p, "export coco", "export", "coco", str(p.out / "coco"), "--include-proposed", "--json", as_json=True)
    invoke(p, "evaluate", "evaluate", "--out", str(p.out / "eval"), "--labels", "gt", "--labels", "run:1",
           "--depth", "gt-tip", "--gt-dir", str(dataset), "--fit-frames", "40", "--no-plots")
    invoke(p, "status after", "status", "--json", as_json=True)
    return p


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`labeltool synth`: a small dataset both engines ingest."""
    out = tmp_path_factory.mktemp("pg-cmd") / "synth"
    result = CliRunner().invoke(cli, ["synth", str(out), "--videos", str(N_VIDEOS), "--duration", str(DURATION_S),
                                      "--seed", "11"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (out / "Suturing" / "video").iterdir()) == [
        "Suturing_B001_capture1.avi", "Suturing_C001_capture1.avi"]
    return out


@pytest.fixture(scope="module")
def pipelines(pg_server, dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Pipeline]:
    """The pipeline run once per engine, in this order, in the same process (for timing)."""
    runs = {}
    for engine in ENGINES:
        out = tmp_path_factory.mktemp(f"pipeline-{engine}")
        url = f"sqlite:///{out / 'store.db'}" if engine == "sqlite" else pg_server.new_database()
        runs[engine] = run_pipeline(Pipeline(engine=engine, url=url, out=out), dataset)
    return runs


@pytest.mark.parametrize("engine", ENGINES)
def test_every_command_runs_and_writes_real_results(pipelines, engine):
    p = pipelines[engine]
    assert "database at revision" in p.text["db upgrade"]
    assert f"added {N_VIDEOS}, already present 0, failed 0" in p.text["ingest"]
    st = p.json["status"]
    assert (st["videos"], st["frames"], st["labels"]) == (N_VIDEOS, N_VIDEOS * FRAMES_PER_VIDEO, {})
    assert p.text["users list"].split() == ["ana", "resident", "active", "bea", "resident", "active",
                                            "leo", "lead", "active"]
    assert f"{N_VIDEOS * FRAMES_PER_VIDEO} frames proposed" in p.text["propose"]
    sample = p.json["sample"]
    assert sorted(v["decision"] for v in sample["videos"]) == ["train", "val"]
    assert all(v["frames"] == SELECTED for v in sample["videos"])
    assert f"frames per resident: ana {N_VIDEOS * SELECTED}" in p.text["assign"]
    assert f"frames per resident: bea {N_VIDEOS * SELECTED}" in p.text["assign lane 1"]
    # label revisions per video: k%4 == 0, 1, 2 write two each (k = 0,4,8 / 1,5,9 / 2,6), k%4 == 3 one (k = 3,7)
    assert p.edits["ana"] == N_VIDEOS * (2 * 3 + 2 * 3 + 2 * 2 + 1 * 2) and p.edits["bea"] == 2 * N_VIDEOS * SELECTED

    after = p.json["status after"]["labels"]
    assert sum(after.values()) == 2 * N_VIDEOS * FRAMES_PER_VIDEO  # lane 0 only, one per frame and tool
    assert after["accepted"] > 0 and after["corrected"] > 0 and after["absent"] > 0 and after["rejected"] > 0

    prog = p.json["progress"]
    assert prog["totals"]["videos"] == N_VIDEOS and prog["totals"]["labels"] == 2 * N_VIDEOS * SELECTED
    # not done: both tools of "shrink" frames (a correction nobody accepted, and the untouched right tool) and
    # the corrected right tip of k%4 == 1 frames
    assert prog["totals"]["to_do"] == N_VIDEOS * (2 * len(range(3, SELECTED, 4)) + len(range(1, SELECTED, 4)))
    by_resident = {r["resident"]: r for r in prog["residents"]}
    assert by_resident["ana"]["corrected"] > 0 and by_resident["bea"]["accepted"] == 2 * N_VIDEOS * SELECTED
    assert prog["quality"]["overall"][0]["n"] > 0 and prog["agreement"]["overall"][0]["n"] > 0
    assert sum(r["edits"] for r in prog["throughput"]) == p.edits["ana"] + p.edits["bea"]

    with (p.out / "csv" / "videos.csv").open() as f:
        assert sorted(r["video"] for r in csv.DictReader(f)) == ["Suturing_B001", "Suturing_C001"]
    for chart in ("progress", "corrections", "throughput"):
        assert (p.out / "charts" / f"{chart}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    yolo = p.json["export yolo"]
    n_yolo = yolo["counts"]["images"]
    assert n_yolo == len(list((p.out / "yolo" / "images").rglob("*.jpg"))) > 0
    assert len(list((p.out / "yolo" / "labels").rglob("*.txt"))) == n_yolo
    coco = p.json["export coco"]
    # accepted + proposed only: frames with a corrected or rejected tool (k%4 == 1, 2, 3: 7 per video) are left out
    assert coco["counts"]["images"] == N_VIDEOS * (FRAMES_PER_VIDEO - 7)
    assert coco["counts"]["per_status"]["accepted"] > 0 and coco["counts"]["per_status"]["proposed"] > 0
    for split, info in coco["counts"]["per_split"].items():
        ann = json.loads((p.out / "coco" / "annotations" / f"instances_{split}.json").read_text())
        assert len(ann["images"]) == info["images"] and len(ann["annotations"]) == info["instances"]

    metrics = json.loads((p.out / "eval" / "metrics.json").read_text())
    assert "run 1 (classical)" in p.text["evaluate"]
    assert len(metrics) > 0


def _stable(value: Any) -> Any:
    """Drop what differs between two runs by design: times, paths, URLs, run durations."""
    volatile = {"generated_at", "created_at", "hour", "active_hours", "frames_per_hour", "out", "path", "store",
                "db", "url", "started_at", "finished_at", "seconds", "elapsed_s", "date_created",
                "batch", "timing_s", "active_s", "active_s_per_frame"}  # active_s: wall time between edits
    if isinstance(value, dict):
        return {k: _stable(v) for k, v in value.items() if k not in volatile}
    if isinstance(value, list):
        return [_stable(v) for v in value]
    return value


@pytest.mark.parametrize("name", ["status", "sample", "status after", "progress", "export yolo", "export coco"])
def test_both_engines_print_the_same_json(pipelines, name):
    sq, pg = (_stable(pipelines[e].json[name]) for e in ENGINES)
    assert sq == pg
    if name.startswith("status"):  # nothing volatile in it: the very same text, keys in the same order
        assert pipelines["sqlite"].text[name] == pipelines["postgresql"].text[name]


@pytest.mark.parametrize("name", ["users list", "assign", "assign lane 1", "evaluate"])
def test_both_engines_print_the_same_tables(pipelines, name):
    sq, pg = (pipelines[e].text[name].replace(str(pipelines[e].out), "<out>") for e in ENGINES)
    assert sq == pg


def test_both_engines_write_the_same_exports_and_evaluation(pipelines):
    sq, pg = (pipelines[e].out for e in ENGINES)
    for rel in ("yolo/data.yaml", "eval/per_frame.csv", "eval/table.md"):
        assert (sq / rel).read_text() == (pg / rel).read_text(), rel
    for tree in ("yolo/labels", "coco/annotations"):
        files = sorted(f.relative_to(sq) for f in (sq / tree).rglob("*") if f.is_file())
        assert files and files == sorted(f.relative_to(pg) for f in (pg / tree).rglob("*") if f.is_file())
        for f in files:
            a, b = (sq / f).read_text(), (pg / f).read_text()
            if f.suffix == ".json":
                a, b = _stable(json.loads(a)), _stable(json.loads(b))
            assert a == b, f
    assert _stable(json.loads((sq / "eval/metrics.json").read_text())) == \
        _stable(json.loads((pg / "eval/metrics.json").read_text()))


def test_pipeline_time_on_postgresql_vs_sqlite(pipelines, record_property):
    sq, pg = (pipelines[e] for e in ENGINES)
    for engine in ENGINES:
        record_property(f"pipeline_s_{engine}", round(pipelines[engine].total_s, 2))
    print(f"\npipeline seconds: sqlite {sq.total_s:.2f}, postgresql {pg.total_s:.2f} "
          f"(ratio {pg.total_s / sq.total_s:.2f}); per step: " +
          ", ".join(f"{k} {sq.seconds[k]:.2f}/{pg.seconds[k]:.2f}" for k in sq.seconds))
    assert set(sq.seconds) == set(pg.seconds)
    assert pg.total_s < 10 * sq.total_s  # a server round trip per query, not a pathological plan
