"""Hostile input, one table: every kind gets a clear error and changes nothing.

Each :class:`Case` names the kind, builds the hostile input (before anything is measured),
calls one entry point the way a user reaches it (the ``labeltool`` CLI, a library call, a UI
action or callback with a real ``gr.Request``, or the FastAPI app through its TestClient),
and says what must come back. Every case asserts the same three things:

(a) the error type, CLI exit code or HTTP status, with no traceback;
(b) the message matches ``problem`` (what is wrong) and ``fix`` (what to do); ``fix=None``
    marks the few messages that name no fix, listed in docs/operations.md;
(c) the store is unchanged: every table's row count and a digest of every row
    (:func:`store_snapshot`) are equal before and after, except the rows a refusal is meant
    to add (``changes``: a failed log-in is recorded for the rate limit); and the case's
    working folder (inputs, export targets, the folders outside the export root) holds
    exactly the same files, links and bytes as before.
"""

from __future__ import annotations

import re
from datetime import timedelta
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from labeltool.curate import actions, login as auth
from labeltool.curate.actions import ActionError
from labeltool.curate.users import AccessDenied
from labeltool.export import ExportError, export_dataset
from labeltool.export.yolo import seg_row_to_polygon
from labeltool.ingest import InputError, ingest_path
from labeltool.masks import mask_to_rle
from labeltool.record import LabelRecord
from labeltool.store import Store, StoreError
from labeltool.store.labels import EditConflict
from tests.curate.builders import PASSWORD
from tests.db import copy_db
from tests.reliability.hostile_builders import (
    B,
    Case,
    D,
    Env,
    F,
    _a_file,
    _accept,
    _both_absent,
    _dashboard,
    _deactivated_user,
    _deleted_user,
    _edited_by_eve,
    _escaping_link,
    _fail_logins,
    _gr_error,
    _in_root,
    _kinematics,
    _kinematics_of,
    _link_to_folder,
    _logged_out,
    _login,
    _meta,
    _nothing,
    _random_bytes,
    _record,
    _rewrite_video,
    _someone_elses_folder,
    _truncate,
    _unknown_codec,
    _upload,
    _upload_folder,
    _video_of,
    _with_cookie,
    _zero_frames,
    dataset,
    export_cli,
    human_save,
    ingest_cli,
    plain_folder,
    propose,
    status_callback,
    ui_edit,
)
from tests.reliability.snapshots import snapshot_changes, store_snapshot, tree_snapshot
from tests.ui.requests import gradio_request

LONG_UNICODE = "Nähte_日本_" * 30  # 420 bytes in UTF-8: longer than file systems allow a name

CASES: list[Case] = [
    # -- videos (labeltool ingest) ------------------------------------------------------------
    Case("truncated video", "ingested", dataset(_rewrite_video(_truncate)), ingest_cli, "cli", 1,
         r"truncated or corrupt, the header says 20 frames but only \d+ decode", "re-export the video"),
    Case("corrupt video bytes", "ingested", dataset(_rewrite_video(_random_bytes)), ingest_cli, "cli", 1,
         "not a readable video", r"re-export it as MJPG or H\.264"),
    Case("text file named .avi", "ingested", dataset(lambda t: _video_of(t).write_text("this is not a video\n")),
         ingest_cli, "cli", 1, "not a readable video", "or remove it from the folder"),
    Case("0-byte video", "ingested", dataset(lambda t: _video_of(t).write_bytes(b"")), ingest_cli, "cli", 1,
         r"the video file is empty \(0 bytes\)", "copy it again or remove it"),
    Case("zero-frame video", "ingested", dataset(_zero_frames), ingest_cli, "cli", 1,
         "not a readable video|no decodable frames|no frame size", "re-export it|remove it from the folder"),
    Case("video of an unknown codec", "ingested", dataset(_rewrite_video(_unknown_codec)), ingest_cli, "cli", 1,
         "not a readable video .*a codec it lacks", r"re-export it as MJPG or H\.264"),
    Case("huge frame size", "ingested", plain_folder(("huge.avi", 1, (4200, 4100))), ingest_cli, "cli", 1,
         "frames of 4200x4100 exceed the 16777216 pixel limit", "downscale first"),
    Case("negative frame rate (--fps -15)", "ingested", dataset(),
         lambda env, root: ingest_cli(env, root, "--fps", "-15"), "cli", 1,
         r"--fps must be a frame rate in \(0, 1000\], got -15", "pass 0 .* to keep the native rate"),
    Case("negative frame count (sample --frames-per-video -5)", "ingested", _nothing,
         lambda env, _: env.cli("sample", "--frames-per-video", "-5"), "cli", 1,
         "--frames-per-video must be at least 1", "or 0 for every frame"),
    # -- kinematics ---------------------------------------------------------------------------
    Case("kinematics with 75 columns", "ingested", dataset(_kinematics(n_cols=75)), ingest_cli, "cli", 1,
         rf"{F}\.txt:1: expected 76 kinematic columns, found 75", "fix that line or use the trial's file"),
    Case("kinematics with 77 columns", "ingested", dataset(_kinematics(n_cols=77)), ingest_cli, "cli", 1,
         rf"{F}\.txt:1: expected 76 kinematic columns, found 77", "fix that line or use the trial's file"),
    Case("NaN in kinematics", "ingested", dataset(_kinematics(cell="nan")), ingest_cli, "cli", 1,
         rf"{F}\.txt:5: column 11 is 'nan'", "interpolate or drop the bad rows"),
    Case("text in kinematics", "ingested", dataset(_kinematics(cell="abc")), ingest_cli, "cli", 1,
         rf"{F}\.txt:5: column 11 is not a number \('abc'\)", "fix or remove that line"),
    Case("kinematics row count beyond the 10 % rule", "ingested", dataset(_kinematics(n_rows=200)), ingest_cli,
         "cli", 1, "200 kinematics rows for a video of 20 frames; that is not this video's",
         "put the trial's own file"),
    Case("empty kinematics file", "ingested", dataset(lambda t: _kinematics_of(t).write_text("\n\n")), ingest_cli,
         "cli", 1, "the kinematics file is empty", "copy it again, or remove it"),
    # -- meta file and names ------------------------------------------------------------------
    Case("meta file with an unknown skill code", "ingested",
         dataset(meta_lines=_meta("X", "13", "2", "2", "2", "2", "3", "2")), ingest_cli, "cli", 1,
         rf"meta_file_Suturing\.txt:1: unknown skill level 'X' for {F}", "use N, I or E"),
    Case("meta file with the wrong column count", "ingested", dataset(meta_lines=_meta("N", "13")), ingest_cli,
         "cli", 1, r"meta_file_Suturing\.txt:1: expected 9 tab-separated fields .*found 3", "fix that line"),
    Case("meta file with a GRS score out of range", "ingested",
         dataset(meta_lines=_meta("E", "25", "4", "4", "9", "4", "5", "4")), ingest_cli, "cli", 1,
         r"GRS sub-scores of Suturing_F001 must lie in 1\.\.5", "fix that line"),
    Case("duplicate trial names in one folder", "ingested",
         plain_folder(("case.avi", 6, (320, 240)), ("case_capture1.avi", 8, (320, 240))), ingest_cli, "cli", 1,
         r"2 files give the video name 'case' \(case\.avi, case_capture1\.avi\)", "rename all but one"),
    Case("trial name already taken by another video", "ingested", dataset(trials={B: 20}), ingest_cli, "cli", 1,
         f"a different video named {B} is already in the store", "rename the file or remove the old video"),
    Case("upload file name with control characters", "ingested",
         plain_folder(("ev\x07il\x1b[2J\nname.avi", 6, (320, 240))), ingest_cli, "cli", 1,
         r"file name holds control or text-direction characters \(\\n, \\x07, \\x1b\)",
         "rename the file using letters, digits"),
    Case("upload path with a NUL byte", "ingested", _nothing,
         lambda env, _: ingest_path(env.store, env.work / "in\x00x"), "library", InputError,
         "the path contains a NUL byte", "pass the folder's real path"),
    # -- masks, RLE, tips, polygons -----------------------------------------------------------
    Case("mask of the wrong size", "ui", _nothing, ui_edit(actions.save_mask, np.ones((240, 320), bool)), "ui",
         ActionError, "the edited mask is 320x240 but the frame is 640x480", "reload the frame and edit again"),
    Case("3-D mask", "ui", _nothing, ui_edit(actions.save_mask, np.ones((480, 640, 3), bool)), "ui", ActionError,
         r"the mask must be a 2-D image, got shape \(480, 640, 3\)", "reload the frame"),
    Case("float mask", "ui", _nothing, propose(lambda: _record(np.full((480, 640), 0.7))), "library", ValueError,
         "mask must be bool or uint8 with values 0/1, got dtype float64", "convert with mask > 0 first"),
    Case("0/255 uint8 mask", "ui", _nothing, propose(lambda: _record(np.full((480, 640), 255, np.uint8))), "library",
         ValueError, "uint8 mask must hold only 0 and 1", r"convert with \(mask > 0\)"),
    Case("empty mask refined without a positive click", "ui", _both_absent,
         ui_edit(actions.refine_with_points, [(100.0, 100.0, 0)], index=13), "ui", ActionError,
         "the mask is empty", "add a positive click on the tool first"),
    Case("RLE of another size than the frame", "ui", _nothing,
         human_save(lambda: _record(np.zeros((240, 320), bool))), "library", StoreError,
         "mask is 320x240 but frames of Suturing_B001 are 640x480", "resize the mask to the frame size"),
    Case("RLE counts that do not fill its size", "ui", _nothing, propose(lambda: LabelRecord(
        tool="left", rle={"size": [480, 640], "counts": mask_to_rle(np.ones((240, 320), bool))["counts"]})),
         "library", ValueError, "rle counts cover 76800 pixels but its size 480x640 has 307200",
         "re-encode the mask at the frame size"),
    Case("corrupt RLE counts", "ui", _nothing, propose(lambda: LabelRecord(
        tool="left", rle={"size": [480, 640], "counts": "ÿþ\x00garbage"})), "library", ValueError,
         "rle counts hold non-ASCII characters", r"re-encode the mask with mask_to_rle\(\)"),
    Case("tip outside the frame", "ui", _nothing, ui_edit(actions.set_tip, (640.0, 10.0)), "ui", ActionError,
         r"the click at \(640, 10\) is outside the 640x480 frame", "click inside the image"),
    Case("NaN tip", "ui", _nothing, human_save(lambda: _record(tip_xy=(float("nan"), 3.0))), "library",
         ValueError, "tip_xy must be finite", "pass tip_xy=None when the tip is unknown"),
    Case("score outside [0, 1]", "ui", _nothing, propose(lambda: _record(score=1.5)), "library", ValueError,
         r"score must lie in \[0, 1\], got 1\.5", "score=None for a human label"),
    Case("unknown label status", "ui", _nothing, propose(lambda: _record(status="maybe")), "library", ValueError,
         "status 'maybe' is not a label status", "use one of proposed, corrected"),
    Case("unknown tool", "ui", _nothing, ui_edit(actions.set_tip, (1.0, 1.0), tool="middle"), "ui", ActionError,
         "unknown tool 'middle'", "choose left or right"),
    Case("frame index out of range", "ui", _nothing, ui_edit(actions.set_tip, (1.0, 1.0), index=99, version=1), "ui",
         StoreError, "frame 99 does not exist", r"the video has frames 0\.\.29"),
    Case("stale label version (concurrent edit)", "ui", _edited_by_eve, ui_edit(actions.set_tip, (200.0, 200.0)),
         "ui", EditConflict, "label was changed by eve", "reload to see their change, then edit again"),
    Case("polygon with fewer than 3 points", "ingested", _nothing,
         lambda env, _: seg_row_to_polygon("0 0.1 0.2 0.3 0.4", (640, 480)), "library", ValueError,
         "a YOLO-seg row needs at least 3 x y pairs, got 4 numbers", "export it again"),
    # -- export targets -----------------------------------------------------------------------
    Case("'..' in the export target", "accepted", _in_root(lambda env, root: root / "a" / ".." / "c"), export_cli(),
         "cli", 1, r"contains '\.\.'", r"give a folder inside .* without '\.\.'"),
    Case("absolute export target outside the export root", "accepted",
         _in_root(lambda env, root: env.work / "outside" / "x"), export_cli("coco"), "cli", 1,
         "is outside the export root", "pick a folder inside it"),
    Case("symlink escaping the export root", "accepted", _in_root(_escaping_link), export_cli(), "cli", 1,
         "is outside the export root", "pick a folder inside it"),
    Case("export target is an existing non-export folder", "accepted", _someone_elses_folder, export_cli(), "cli", 1,
         "is not empty", "pass --overwrite to replace a previous export there, or pick a new folder"),
    Case("non-export folder with --overwrite", "accepted", _someone_elses_folder, export_cli("coco", "--overwrite"),
         "cli", 1, r"is not a labeltool export \(no manifest\.json\)",
         "refusing to replace it even with --overwrite; pick a new folder"),
    Case("export target is a file", "accepted", _a_file, export_cli(), "cli", 1, "is a file", "pick a folder name"),
    Case("export target inside a file", "accepted", lambda env: _a_file(env) / "out", export_cli(), "cli", 1,
         "which is a file", "pick a folder elsewhere"),
    Case("export target that is a symlink", "accepted", _link_to_folder, export_cli(), "cli", 1,
         "is a symbolic link", "give the real folder instead"),
    Case("export target with control characters", "accepted", lambda env: env.work / "a\nb\x1b", export_cli(), "cli", 1,
         r"contains control or text-direction characters \(\\n, \\x1b\)", "pick a folder name without them"),
    Case("export target with a NUL byte", "accepted", lambda env: env.work / "o\x00ut",
         lambda env, out: export_dataset(env.store, out, fmt="yolo"), "library", ExportError,
         r"contains control or text-direction characters \(\\x00\)", "pick a folder name without them"),
    Case("unicode export target name over 255 bytes", "accepted", lambda env: env.work / LONG_UNICODE, export_cli(),
         "cli", 1, f"is {len(LONG_UNICODE.encode())} bytes long but file systems allow 255", "pick a shorter name"),
    Case("export of a store with no accepted labels", "ui", lambda env: env.work / "out", export_cli("coco"), "cli", 1,
         r"no accepted labels to export in lane 0 \(labels in the store: proposed \d+\)",
         "accept labels in the editor first"),
    Case("export --min-iou outside [0, 1]", "accepted", lambda env: env.work / "out",
         export_cli("yolo", "--min-iou", "2"), "cli", 1,
         r"--min-iou must lie in \[0, 1\], got 2\.0", r"the default is 0\.9"),
    Case("export of an unknown video", "accepted", lambda env: env.work / "out", export_cli("yolo", "--video", "nope"),
         "cli", 1, "no video 'nope' in the store", "see `labeltool status` for names"),
    # -- users, log-in, sessions, roles -------------------------------------------------------
    Case("unknown user", "ui", lambda env: env.client(), _login("nobody", "whatever-pass-1"), "http", 401,
         "wrong user name or password", "Accounts are created by a lead with <code>labeltool users add",
         changes={"login_attempts": 1}),
    Case("wrong password", "ui", lambda env: env.client(), _login("rita", "not-her-password"), "http", 401,
         "wrong user name or password", "check both and try again, or ask a lead to reset your password",
         changes={"login_attempts": 1}),
    Case("log-in while rate limited (right password after 5 wrong)", "ui", _fail_logins("remy", auth.MAX_FAILURES),
         _login("remy", PASSWORD), "http", 429,
         "too many failed log-ins for &#x27;remy&#x27;", "wait 5 minutes and try again"),
    Case("password too short", "ui", _nothing, lambda env, _: env.cli("users", "add", "bob", "--role", "resident",
                                                                      input="short\n"),
         "cli", 1, "password must have at least 8 characters, got 5", "choose a longer one"),
    Case("user name with control or invisible characters", "ui", _nothing,
         lambda env, _: env.cli("users", "add", "ri\u202eta\x1b", "--role", "lead", input=f"{PASSWORD}\n"), "cli", 1,
         r"contains spaces, control or invisible characters \(\\u202e, \\x1b\)", "use letters, digits"),
    Case("very long unicode user name", "ui", _nothing,
         lambda env, _: env.cli("users", "add", "é" * 100, "--role", "resident", input=f"{PASSWORD}\n"), "cli", 1,
         "user name must be 1 to 64 characters, got 100", "pick a shorter name"),
    Case("resident editing a video only engineers may open", "ui", _nothing,
         ui_edit(actions.set_tip, (5.0, 5.0), video=D, index=0), "ui", AccessDenied,
         "this video is not assigned to you", "pick one from your queue or ask a lead to assign it"),
    Case("resident calling the lead dashboard", "ui", lambda env: gradio_request(env.token("rita")), _dashboard,
         "ui", _gr_error(),
         r"This needs the lead role; you are logged in as rita \(resident\)", "Log in as a lead to use it"),
    Case("expired session", "ui", status_callback(lambda env: env.token("eve", ttl=timedelta(seconds=-1))), _accept,
         "ui", _gr_error(), "Your session has expired or you are logged out", "Log in again at /login"),
    Case("logged-out (revoked) session", "ui", status_callback(_logged_out), _accept, "ui", _gr_error(),
         "Your session has expired or you are logged out", "Log in again at /login"),
    Case("no session at all", "ui", status_callback(lambda env: None), _accept, "ui", _gr_error(),
         "Your session has expired or you are logged out", "Log in again at /login"),
    Case("forged session cookie", "ui", _with_cookie(lambda env: "forged-" + "x" * 40), lambda env, c: c.get("/config"),
         "http", 401, "not logged in: your session is missing or has expired", "log in again at /login"),
    Case("session cookie of a deleted user", "ui", _with_cookie(_deleted_user), lambda env, c: c.get("/config"),
         "http", 401, "not logged in: your session is missing or has expired", "log in again at /login"),
    Case("session cookie of a deactivated user", "ui", _with_cookie(_deactivated_user), lambda env, c: c.get("/config"),
         "http", 401, "not logged in: your session is missing or has expired", "log in again at /login"),
    Case("upload with a '..' file name, no session", "ui", lambda env: env.client(), _upload("../../../evil.sh"),
         "http", 401, "not logged in", "log in again at /login", watch=_upload_folder),
    Case("upload with an absolute file name, forged session", "ui", _with_cookie(lambda env: "forged"),
         _upload("/etc/cron.d/evil"), "http", 401, "not logged in", "log in again at /login", watch=_upload_folder),
    Case("UI file request for an absolute path", "ui", _with_cookie(lambda env: env.token("leo")),
         lambda env, c: c.get("/gradio_api/file=/etc/passwd"), "http", 403, "File not allowed: /etc/passwd", None),
    # -- the store itself ---------------------------------------------------------------------
    Case("--db in a folder that does not exist", "ingested", _nothing,
         lambda env, _: env.cli("status", db=f"sqlite:///{env.work / 'missing' / 'x.db'}"), "cli", 1,
         "does not exist", "create it first"),
]

# session fixtures: tests/conftest.py, tests/reliability/conftest.py (accepted_db; ui_db from tests/ui/conftest.py)
BASES = {"ingested": "ingested_db", "accepted": "accepted_db", "ui": "ui_db"}


def test_the_table_covers_at_least_24_kinds_once_each():
    kinds = [c.kind for c in CASES]
    assert len(kinds) == len(set(kinds)) and len(kinds) >= 24
    assert sum(c.fix is None for c in CASES) <= 3  # listed in docs/operations.md as messages to improve


def _message(case: Case, env: Env, built: Any) -> str:
    """Run the entry point; check (a) and return the message the user sees."""
    if case.via == "cli":
        result = case.call(env, built)
        assert not isinstance(result.exception, Exception) or isinstance(result.exception, SystemExit), (
            f"traceback instead of an error: {result.exception!r}")
        assert result.exit_code == case.error, result.output
        assert "Traceback" not in result.output
        lines = [line for line in result.output.splitlines() if line.lower().startswith("error")]
        assert lines, result.output
        return "\n".join(lines)
    if case.via == "http":
        response = case.call(env, built)
        assert response.status_code == case.error, response.text[:500]
        return response.text
    with pytest.raises(case.error) as err:
        case.call(env, built)
    return str(err.value)


@pytest.mark.parametrize("case", CASES, ids=[c.kind for c in CASES])
def test_hostile_input_gets_a_clear_error_and_changes_nothing(case: Case, request, tmp_path, monkeypatch):
    base = request.getfixturevalue(BASES[case.base])
    (tmp_path / "db").mkdir()
    store = Store.open(f"sqlite:///{copy_db(base, tmp_path / 'db' / 'store.db')}")
    env = Env(store=store, work=tmp_path / "work", monkeypatch=monkeypatch)
    env.work.mkdir()
    try:
        built = case.build(env)
        before, files_before = store_snapshot(store), tree_snapshot(env.work)
        watched_before = tree_snapshot(case.watch()) if case.watch else None

        message = _message(case, env, built)  # (a)

        assert re.search(case.problem, message), f"the problem is not named: {message!r}"  # (b)
        if case.fix is not None:
            assert re.search(case.fix, message), f"the fix is not named: {message!r}"
        assert snapshot_changes(before, store_snapshot(store)) == case.changes  # (c)
        assert tree_snapshot(env.work) == files_before, "files were written, moved or removed"
        if case.watch:
            assert tree_snapshot(case.watch()) == watched_before
    finally:
        store.close()


def test_logged_in_uploads_are_refused_whatever_their_name_and_nothing_is_stored(ui_db, tmp_path, monkeypatch):
    """The page takes no files: a logged-in upload, whatever its name, is refused and nothing is stored
    (labeltool.ui.limits; tests/ui/test_routes.py has the 2 MB case)."""
    store = Store.open(f"sqlite:///{copy_db(ui_db, tmp_path / 'store.db')}")
    try:
        env = Env(store=store, work=tmp_path, monkeypatch=monkeypatch)
        client = _with_cookie(lambda e: e.token("rita"))(env)
        folder = _upload_folder().resolve()
        before = {p for p in folder.rglob("*")} if folder.exists() else set()
        for name in ("../../../evil.sh", "/etc/cron.d/evil", "a\x00b.sh"):
            response = _upload(name)(env, client)
            assert response.status_code == 403 and "uploads are refused" in response.text, response.text
        after = {p for p in folder.rglob("*")} if folder.exists() else set()
        assert not any(p.name in ("evil.sh", "evil", "a%00b.sh") for p in after - before)
        assert not Path("/etc/cron.d/evil").exists()
    finally:
        store.close()
