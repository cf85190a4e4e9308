"""Where an export may go, and writing it all-or-nothing.

- ``OUT`` must be a new folder, an empty one, or (with ``overwrite``) a previous labeltool
  export (a folder holding our ``manifest.json``); any other non-empty folder is refused even
  with ``overwrite``, so a typo can never delete someone's data.
- ``OUT`` may not hold control or text-direction characters (NUL, newline, ...) nor a name
  longer than the file system's 255 bytes; such paths are refused before anything is touched.
- With ``LABELTOOL_EXPORT_ROOT`` set, ``OUT`` must resolve (symlinks followed) to a folder
  strictly inside that root, and a path with a ``..`` part is refused outright.
- Everything is written into a hidden temporary folder next to ``OUT`` and renamed into place
  at the end; on any error the temporary folder is removed and ``OUT`` is left as it was.
- A process killed mid-export (SIGKILL, power loss) leaves only hidden ``.OUT.tmp-*`` /
  ``.OUT.old-*`` folders, never a half-written ``OUT``; the next export towards the same
  ``OUT`` removes those whose writer is gone, and puts back a previous export that was moved
  aside if the kill came between the two renames.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from labeltool.export.selection import ExportError
from labeltool.ingest.jigsaws import unsafe_characters
from labeltool.store.claims import pid_alive

ROOT_ENV = "LABELTOOL_EXPORT_ROOT"
MANIFEST_NAME = "manifest.json"
MANIFEST_MARK = "labeltool_export"
NAME_MAX_BYTES = 255  # one path component, on every common file system


def _is_previous_export(path: Path) -> bool:
    try:
        with open(path / MANIFEST_NAME, encoding="utf-8") as f:
            return bool(json.load(f).get(MANIFEST_MARK))
    except (OSError, ValueError, AttributeError):
        return False


def _check_out_text(out: Path | str) -> Path:
    """Refuse output paths no file system or terminal handles well; ``Path(out)`` otherwise."""
    text = str(out)
    if text.strip() == "":
        raise ExportError("the output folder is empty; pass a folder name, e.g. exports/yolo-v1")
    bad = unsafe_characters(text)
    if bad:
        raise ExportError(
            f"output path {ascii(text)} contains control or text-direction characters ({', '.join(bad)}); "
            "pick a folder name without them, e.g. exports/yolo-v1"
        )
    raw = Path(out)
    for part in raw.parts:
        size = len(os.fsencode(part))
        if size > NAME_MAX_BYTES:
            raise ExportError(
                f"output folder name {part[:32]}... is {size} bytes long but file systems allow "
                f"{NAME_MAX_BYTES}; pick a shorter name"
            )
    return raw


def check_out_path(out: Path | str, *, overwrite: bool = False, root: str | None = None) -> Path:
    """Validate ``OUT`` and return its absolute, resolved path (nothing is created)."""
    raw = _check_out_text(out)
    root = os.environ.get(ROOT_ENV) if root is None else root
    try:
        return _check_out_location(raw, out, overwrite=overwrite, root=root)
    except ExportError:
        raise
    except OSError as exc:  # e.g. a path too long in total, a parent that is not a folder
        raise ExportError(
            f"output path {out} cannot be used ({exc.strerror or exc}); pick another folder"
        ) from None


def _check_out_location(raw: Path, out: Path | str, *, overwrite: bool, root: str | None) -> Path:
    if root:
        root_path = Path(os.path.realpath(root))
        if not root_path.is_dir():
            raise ExportError(f"{ROOT_ENV}={root} is not a folder; create it or unset {ROOT_ENV}")
        if ".." in raw.parts:
            raise ExportError(f"output path {out} contains '..'; give a folder inside {root_path} without '..'")
        resolved = Path(os.path.realpath(raw))
        if resolved == root_path or root_path not in resolved.parents:
            raise ExportError(
                f"output folder {resolved} is outside the export root {root_path} ({ROOT_ENV}); "
                f"pick a folder inside it, e.g. {root_path / 'my-export'}"
            )
    if raw.is_symlink():
        raise ExportError(f"output path {out} is a symbolic link; give the real folder instead")
    resolved = Path(os.path.realpath(raw))
    ancestor = next((p for p in resolved.parents if p.exists()), None)
    if ancestor is not None and not ancestor.is_dir():
        raise ExportError(f"output path {resolved} lies inside {ancestor}, which is a file; pick a folder elsewhere")
    if resolved.exists():
        if not resolved.is_dir():
            raise ExportError(f"output path {resolved} is a file; pick a folder name")
        if any(resolved.iterdir()):
            if not overwrite:
                raise ExportError(
                    f"output folder {resolved} is not empty; pass --overwrite to replace a previous "
                    "export there, or pick a new folder"
                )
            if not _is_previous_export(resolved):
                raise ExportError(
                    f"output folder {resolved} is not empty and is not a labeltool export (no "
                    f"{MANIFEST_NAME}); refusing to replace it even with --overwrite; pick a new folder"
                )
    return resolved


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_OWNER = ".writer-pid"


def _writer_alive(folder: Path) -> bool:
    try:
        pid = int((folder / _OWNER).read_text())
    except (OSError, ValueError):
        return False
    return pid_alive(pid)


def recover_stale(final: Path) -> None:
    """Clean up after an export of ``final`` that was killed (see the module docstring)."""
    parent = final.parent
    if not parent.is_dir():
        return
    for old in sorted(parent.glob(f".{final.name}.old-*")):
        if _writer_alive(old):
            continue
        moved = old / final.name
        if moved.is_dir() and not final.exists():
            os.rename(moved, final)
        shutil.rmtree(old, ignore_errors=True)
    for tmp in parent.glob(f".{final.name}.tmp-*"):
        if not _writer_alive(tmp):
            shutil.rmtree(tmp, ignore_errors=True)


def _mark_owner(folder: Path) -> None:
    (folder / _OWNER).write_text(str(os.getpid()))


@contextmanager
def atomic_dir(out: Path | str, *, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary folder; on success it becomes ``OUT`` (replacing an old export)."""
    final = check_out_path(out, overwrite=overwrite)
    final.parent.mkdir(parents=True, exist_ok=True)
    recover_stale(final)
    final = check_out_path(out, overwrite=overwrite)  # a restored export counts as there
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.tmp-", dir=final.parent))
    _mark_owner(tmp)
    try:
        yield tmp
        (tmp / _OWNER).unlink()
        os.chmod(tmp, 0o777 & ~_umask())
        check_out_path(final, overwrite=overwrite)  # nothing appeared there meanwhile
        old = None
        if final.exists() and any(final.iterdir()):
            old = Path(tempfile.mkdtemp(prefix=f".{final.name}.old-", dir=final.parent))
            _mark_owner(old)
            os.rename(final, old / final.name)
        elif final.exists():
            final.rmdir()
        try:
            os.rename(tmp, final)
        except OSError:
            if old is not None:
                os.rename(old / final.name, final)
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
