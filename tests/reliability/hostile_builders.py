"""Builders for the hostile-input table (tests/reliability/test_hostile_input.py): each case's world
(:class:`Env`), the case record (:class:`Case`) and the functions that make hostile inputs and call
the entry points the way a user reaches them."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner
from sqlalchemy import delete, select, update

from labeltool.cli import cli
from labeltool.curate import actions, login as auth
from labeltool.curate.users import SessionUser
from labeltool.record import LabelRecord
from labeltool.store import Store
from labeltool.store.labels import apply_proposal, save_label
from labeltool.store.models import Run, User
from labeltool.store.users import add_user
from labeltool.store.videos import get_frame, list_videos
from labeltool.ui.auth import SESSION_COOKIE
from tests.curate.builders import PASSWORD
from tests.ingest.builders import kinematics_text, make_jigsaws, write_video
from tests.ui.requests import gradio_request

B, D = "Suturing_B001", "Suturing_D001"  # in every base store (B assigned to rita, D to remy)
F = "Suturing_F001"  # a trial no base store holds
FRAME = 7  # the frame of B the UI cases edit


@dataclass
class Env:
    """One case's world: a private store copy and an empty working folder."""

    store: Store
    work: Path
    monkeypatch: pytest.MonkeyPatch

    def cli(self, *args: Any, input: str | None = None, db: str | None = None):
        return CliRunner().invoke(cli, ["--db", db or self.store.url, *map(str, args)], input=input)

    @property
    def users(self) -> dict[str, SessionUser]:
        rows = self.store.read(lambda s: list(s.scalars(select(User))))
        return {u.name: SessionUser(id=u.id, name=u.name, role=u.role) for u in rows}

    def video_id(self, name: str = B) -> int:
        return {v.name: v.id for v in self.store.read(list_videos)}[name]

    def frame_id(self, name: str = B, index: int = FRAME) -> int:
        return self.store.read(lambda s: get_frame(s, self.video_id(name), index).id)

    def versions(self, who: str = "rita", index: int = FRAME, name: str = B) -> dict[str, int]:
        return actions.load_view(self.store, self.users[who], self.video_id(name), index).versions

    def token(self, who: str, **kw: Any) -> str:
        return auth.login(self.store, who, PASSWORD, **kw)[0]

    def client(self):
        from starlette.testclient import TestClient

        from labeltool.ui.server import create_app

        return TestClient(create_app(self.store), follow_redirects=False)


@dataclass(frozen=True)
class Case:
    kind: str  # the test id
    base: str  # the store it starts from: "ingested", "accepted" (labels accepted) or "ui" (users, proposals)
    build: Callable[[Env], Any]  # makes the hostile input; runs before the snapshots
    call: Callable[[Env, Any], Any]  # the entry point, given what build returned
    via: str  # "cli" | "library" | "ui" (a UI action or callback) | "http"
    error: type[BaseException] | int  # exception type, CLI exit code or HTTP status
    problem: str  # regex: the message says what is wrong
    fix: str | None  # regex: the message says what to do
    changes: dict[str, int] = field(default_factory=dict)  # rows the refusal itself records
    watch: Callable[[], Path] | None = None  # another folder that must stay as it was


# -- builders ---------------------------------------------------------------------------------
def _nothing(env: Env) -> None:
    return None


def _task(env: Env, trials: dict[str, int] | None = None, **kw: Any) -> Path:
    return make_jigsaws(env.work / "in", trials or {F: 20}, **kw)


def _video_of(task: Path, name: str = F) -> Path:
    return task / "video" / f"{name}_capture1.avi"


def _kinematics_of(task: Path) -> Path:
    return task / "kinematics" / "AllGestures" / f"{F}.txt"


def dataset(breaker: Callable[[Path], None] | None = None, **kw: Any) -> Callable[[Env], Path]:
    """A one-trial JIGSAWS folder (trial F, 20 frames) broken by ``breaker(task folder)``."""

    def build(env: Env) -> Path:
        task = _task(env, **kw)
        if breaker is not None:
            breaker(task)
        return task.parent

    return build


def plain_folder(*videos: tuple[str, int, tuple[int, int]]) -> Callable[[Env], Path]:
    """A folder of videos ``(file name, frames, size_wh)`` without JIGSAWS side files."""

    def build(env: Env) -> Path:
        for name, n, size_wh in videos:
            write_video(env.work / "in" / name, n, size_wh=size_wh)
        return env.work / "in"

    return build


def _rewrite_video(fn: Callable[[bytes], bytes]) -> Callable[[Path], None]:
    def breaker(task: Path) -> None:
        path = _video_of(task)
        path.write_bytes(fn(path.read_bytes()))

    return breaker


def _kinematics(n_rows: int = 20, n_cols: int = 76, cell: str | None = None) -> Callable[[Path], None]:
    """Replace the trial's kinematics; ``cell`` goes into row 5, column 11."""

    def breaker(task: Path) -> None:
        rows = [line.split() for line in kinematics_text(n_rows, n_cols).splitlines()]
        if cell is not None:
            rows[4][10] = cell
        _kinematics_of(task).write_text("".join(" ".join(r) + "\n" for r in rows))

    return breaker


def _meta(*fields: str) -> list[str]:
    return ["\t\t".join((F, *fields))]


def ingest_cli(env: Env, root: Path, *options: str):
    return env.cli("ingest", root, *options)


def export_cli(fmt: str = "yolo", *options: str) -> Callable[[Env, Path], Any]:
    return lambda env, out: env.cli("export", fmt, out, *options)


def export_root(env: Env) -> Path:
    """Confine exports to ``work/exports`` (LABELTOOL_EXPORT_ROOT) with ``work/outside`` beside it."""
    root = env.work / "exports"
    root.mkdir()
    (env.work / "outside").mkdir()
    (env.work / "outside" / "keep.txt").write_text("not yours")
    env.monkeypatch.setenv("LABELTOOL_EXPORT_ROOT", str(root))
    return root


def _in_root(make_out: Callable[[Env, Path], Path]) -> Callable[[Env], Path]:
    return lambda env: make_out(env, export_root(env))


def _escaping_link(env: Env, root: Path) -> Path:
    (root / "link").symlink_to(env.work / "outside", target_is_directory=True)
    return root / "link" / "escape"


def _someone_elses_folder(env: Env) -> Path:
    out = env.work / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    return out


def _a_file(env: Env) -> Path:
    (env.work / "notes.txt").write_text("keep me")
    return env.work / "notes.txt"


def _link_to_folder(env: Env) -> Path:
    (env.work / "real").mkdir()
    (env.work / "alias").symlink_to(env.work / "real", target_is_directory=True)
    return env.work / "alias"


def _record(mask: np.ndarray | None = None, **kw: Any) -> LabelRecord:
    mask = np.zeros((480, 640), bool) if mask is None else mask
    if mask.dtype == bool:
        mask[200:240, 300:340] = True
    return LabelRecord.from_mask(mask, tool=kw.pop("tool", "left"), **kw)


def propose(make_record: Callable[[], LabelRecord]) -> Callable[[Env, Any], Any]:
    """A proposer storing ``make_record()`` on frame 7 of B (the record is built in the write)."""

    def call(env: Env, _built: Any) -> Any:
        frame_id = env.frame_id()

        def write(session):
            run_id = session.scalar(select(Run.id))
            return apply_proposal(session, make_record(), frame_id=frame_id, run_id=run_id)

        return env.store.write(write)

    return call


def human_save(make_record: Callable[[], LabelRecord]) -> Callable[[Env, Any], Any]:
    """A person's save of ``make_record()`` on frame 7 of B, left tool, at its current version."""

    def call(env: Env, _built: Any) -> Any:
        frame_id, version, who = env.frame_id(), env.versions()["left"], env.users["eve"].id
        return env.store.write(lambda s: save_label(s, make_record(), frame_id=frame_id, expected_version=version,
                                                    user_id=who, action="edit"))

    return call


def ui_edit(fn: Callable[..., Any], *args: Any, index: int = FRAME, video: str = B, who: str = "rita",
            tool: str = "left", version: int | None = None) -> Callable[[Env, Any], Any]:
    """``fn(store, user, video_id, index, tool, version, *args)``: one UI action as the page calls it.

    The version is the one the page shows: ``build``'s versions if it returned some, else the
    stored one (read as an engineer, who sees every video), else ``version``.
    """

    def call(env: Env, built: Any) -> Any:
        shown = version if version is not None else (built or env.versions("eve", index, video)).get(tool, 0)
        return fn(env.store, env.users[who], env.video_id(video), index, tool, shown, *args)

    return call


def _both_absent(env: Env, index: int = 13) -> dict[str, int]:
    """Mark both tools of frame ``index`` of B absent (rita); returns the new versions."""
    vid, rita = env.video_id(), env.users["rita"]
    versions = env.versions(index=index)
    for tool in ("left", "right"):
        versions[tool] = actions.mark_absent(env.store, rita, vid, index, tool, versions[tool]).records[tool].version
    return versions


def _edited_by_eve(env: Env) -> dict[str, int]:
    """Rita loads frame 7, then eve moves its left tip: rita's versions are stale."""
    seen = env.versions("rita")
    actions.set_tip(env.store, env.users["eve"], env.video_id(), FRAME, "left", seen["left"], (100.0, 100.0))
    return seen


def _ui_state(env: Env) -> Any:
    from labeltool.ui.state import PageState

    return PageState.from_value({"video_id": env.video_id(), "frame_index": FRAME, "versions": env.versions("eve"),
                                 "frame_id": env.frame_id()})


def status_callback(token: Callable[[Env], str | None]) -> Callable[[Env], tuple]:
    """The Accept button's callback with the request carrying ``token(env)``."""
    return lambda env: (_ui_state(env), gradio_request(token(env)))


def _accept(env: Env, built: tuple) -> Any:
    from labeltool.ui.handlers import UiHandlers

    state, request = built
    return UiHandlers(env.store).on_status(state, "left", None, "accepted", request)


def _logged_out(env: Env) -> str:
    token = env.token("eve")
    auth.logout(env.store, token)
    return token


def _fail_logins(name: str, n: int) -> Callable[[Env], Any]:
    def build(env: Env):
        for _ in range(n):
            with pytest.raises(auth.AuthError):
                auth.login(env.store, name, "not-the-password")
        return env.client()

    return build


def _login(name: str, password: str) -> Callable[[Env, Any], Any]:
    return lambda env, client: client.post("/login", data={"username": name, "password": password, "next": "/"})


def _with_cookie(token: Callable[[Env], str]) -> Callable[[Env], Any]:
    def build(env: Env):
        client = env.client()
        client.cookies.set(SESSION_COOKIE, token(env))
        return client

    return build


def _deleted_user(env: Env) -> str:
    env.store.write(lambda s: add_user(s, "temp", "engineer", PASSWORD))
    token = env.token("temp")
    env.store.write(lambda s: s.execute(delete(User).where(User.name == "temp")))
    return token


def _deactivated_user(env: Env) -> str:
    token = env.token("eve")
    env.store.write(lambda s: s.execute(update(User).where(User.name == "eve").values(active=False)))
    return token


def _upload_folder() -> Path:
    from gradio.utils import get_upload_folder

    return Path(get_upload_folder())


def _upload(name: str) -> Callable[[Env, Any], Any]:
    return lambda env, client: client.post("/gradio_api/upload", files={"files": (name, b"#!/bin/sh\necho owned\n")})


def _dashboard(env: Env, request: Any) -> Any:
    from labeltool.ui.dashboard import dashboard_outputs

    return dashboard_outputs(env.store, request)


def _gr_error() -> type[BaseException]:
    import gradio as gr

    return gr.Error


def _truncate(data: bytes) -> bytes:
    return data[: len(data) // 2]


def _random_bytes(_data: bytes) -> bytes:
    return np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8).tobytes()


def _unknown_codec(data: bytes) -> bytes:
    assert data.count(b"MJPG") == 2  # the stream header's handler and the format's compression
    return data.replace(b"MJPG", b"ZZZZ")


def _zero_frames(task: Path) -> None:
    write_video(_video_of(task), 0)


