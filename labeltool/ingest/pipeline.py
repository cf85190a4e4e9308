"""``labeltool ingest``: videos (+ JIGSAWS kinematics and meta) into the store.

Per video, all or nothing: everything is checked and decoded first (outside any database
transaction, so editors are never blocked by a long decode), then written in one
transaction (multi-row inserts). A bad video is reported and skipped; the others continue.

Each file is decoded once, in the calling thread, and everything else overlaps the decoding
(OpenCV, hashlib and the database drivers release the GIL): a *JPEG* thread encodes each
frame as the next one decodes, a *side* thread hashes the file (SHA-256, the content hash
that makes ingest idempotent) and parses its kinematics, and a *writer* thread inserts the
previous video (its one transaction) while this one decodes. A video found in the store by
its hash stops decoding at once; at most two decoded videos are held in memory.

Kinematics alignment rule: JIGSAWS records one kinematics row per native video frame, so
stored frame ``i`` (source frame ``s = i * step``) takes row ``s``. When the file has more
rows than the video has frames, the extra trailing rows are ignored; when it has fewer,
the last stored frames get no kinematics row. Either way the mismatch is recorded on the
video (``kinematics_note``) and reported. A mismatch above :data:`MAX_ROW_MISMATCH` of the
frame count means the file belongs to another video and is an error.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from labeltool.images import bgr_to_jpeg
from labeltool.ingest.jigsaws import InputError, VideoSource, check_file_name, discover, load_kinematics
from labeltool.ingest.video import MAX_PIXELS, downsample_step, file_sha256, iter_frames, probe
from labeltool.store import Store, StoreError
from labeltool.store.videos import NewFrame, NewVideo, insert_video, video_by_hash

MAX_ROW_MISMATCH = 0.10
TRUNCATION_TOLERANCE = 2  # frames the container may over-report


@dataclass
class IngestOptions:
    size_wh: tuple[int, int] | None = (640, 480)
    fps: float | None = 15.0
    progress: bool = False

    def __post_init__(self) -> None:
        if self.fps is not None and not (isinstance(self.fps, (int, float)) and 0 < self.fps <= 1000):
            raise InputError(
                f"--fps must be a frame rate in (0, 1000], got {self.fps!r}; pass 0 (fps=None) to keep "
                "the native rate"
            )
        if self.size_wh is not None:
            try:
                w, h = (int(v) for v in self.size_wh)
            except (TypeError, ValueError):
                raise InputError(f"--size must be WxH, e.g. 640x480, got {self.size_wh!r}") from None
            if w < 1 or h < 1 or w * h > MAX_PIXELS:
                raise InputError(
                    f"--size {w}x{h} is not a usable frame size; pass a positive WxH of at most "
                    f"{MAX_PIXELS} pixels, e.g. 640x480, or 'native'"
                )


@dataclass
class IngestSummary:
    added: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # already in the store
    failed: dict[str, str] = field(default_factory=dict)  # name -> error
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.failed

    def lines(self) -> list[str]:
        out = [f"added {len(self.added)}, already present {len(self.skipped)}, failed {len(self.failed)}"]
        out += [f"warning: {w}" for w in self.warnings]
        out += [f"error: {msg}" for msg in self.failed.values()]
        return out


def align_kinematics(n_native: int, n_rows: int, source: str) -> str | None:
    """Check a row count against the frame count; return a note on a tolerated mismatch."""
    if n_rows == n_native:
        return None
    if abs(n_rows - n_native) > MAX_ROW_MISMATCH * n_native:
        raise InputError(
            f"{source}: {n_rows} kinematics rows for a video of {n_native} frames; "
            "that is not this video's kinematics file; put the trial's own file at "
            f"kinematics/AllGestures/<trial>.txt (a mismatch up to {MAX_ROW_MISMATCH:.0%} is tolerated)"
        )
    if n_rows > n_native:
        return f"{n_rows - n_native} trailing kinematics rows beyond the last video frame ignored"
    return f"kinematics end {n_native - n_rows} frames before the video; those frames have no row"


class AlreadyStored(Exception):
    """The file's content hash is in the store already (found while decoding)."""


ENCODE_AHEAD = 8  # decoded frames waiting for the JPEG encoder at most (bounded memory)


def prepare_video(
    source: VideoSource, options: IngestOptions, *, content_hash: str | Future[str],
    kinematics: np.ndarray | Future[np.ndarray] | None = None,
    bar: tqdm | None = None, stored: Callable[[str], bool] | None = None,
) -> NewVideo:
    """Check and decode one video (no database access but ``stored``).

    Frames are decoded once, in this thread, and JPEG-encoded by a second one while the next
    frames decode (OpenCV releases the GIL in both). ``content_hash`` may be a future (the
    file hashed alongside): once it is known, ``stored(hash)`` says whether the video is in
    the store already, and decoding stops with :class:`AlreadyStored`. ``kinematics`` (of a
    source with a kinematics file) may be given parsed or as a future; by default it is
    parsed here. A bad kinematics file fails the video even when the video is stored already.
    """
    check_file_name(source.path)
    if source.meta_error:
        raise InputError(source.meta_error)
    info = probe(source.path)
    if source.kinematics_path is None:
        kinematics = None
    elif kinematics is None:
        kinematics = load_kinematics(source.kinematics_path)

    def already_stored(digest: str) -> AlreadyStored | None:
        if stored is None or not stored(digest):
            return None
        if isinstance(kinematics, Future):
            kinematics.result()  # its InputError first, as if it had been parsed before decoding
        return AlreadyStored(digest)

    step = downsample_step(info.fps, options.fps)
    if bar is not None:
        bar.reset(total=info.frame_count or None)
    size_wh = tuple(options.size_wh) if options.size_wh else info.size_wh
    grabbed = [0]  # one pass: frames are decoded once, truncation is checked on what decoded
    pending: deque[tuple[int, Future[bytes]]] = deque()
    jpegs: list[tuple[int, bytes]] = []
    digest = content_hash if isinstance(content_hash, str) else None

    def on_frame() -> None:
        grabbed[0] += 1
        if bar is not None:
            bar.update()

    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="labeltool-jpeg") as encoder:
        for src, bgr in iter_frames(source.path, size_wh=size_wh, step=step, on_frame=on_frame):
            if digest is None and content_hash.done():
                digest = content_hash.result()
                if (found := already_stored(digest)) is not None:
                    raise found
            pending.append((src, encoder.submit(bgr_to_jpeg, bgr)))
            while len(pending) > ENCODE_AHEAD or (pending and pending[0][1].done()):
                src_done, job = pending.popleft()
                jpegs.append((src_done, job.result()))
        jpegs += [(src_done, job.result()) for src_done, job in pending]
    if digest is None:
        digest = content_hash.result()
        if (found := already_stored(digest)) is not None:
            raise found
    if isinstance(kinematics, Future):
        kinematics = kinematics.result()
    decodable = grabbed[0]
    if decodable == 0:
        raise InputError(f"{source.path}: the video has no decodable frames; re-export it or remove it from the folder")
    if info.frame_count and decodable < info.frame_count - TRUNCATION_TOLERANCE:
        raise InputError(
            f"{source.path}: truncated or corrupt, the header says {info.frame_count} frames "
            f"but only {decodable} decode; re-export the video"
        )
    note = align_kinematics(decodable, kinematics.shape[0], str(source.kinematics_path)) if kinematics is not None else None
    frames = [
        NewFrame(index=i, source_index=src, timestamp_s=src / info.fps, jpeg=jpeg,
                 kinematics_row=src if kinematics is not None and src < kinematics.shape[0] else None)
        for i, (src, jpeg) in enumerate(jpegs)
    ]
    meta = source.meta
    return NewVideo(
        name=source.name, source_path=str(source.path.resolve()), content_hash=digest,
        native_fps=info.fps, stored_fps=info.fps / step, native_size_wh=info.size_wh, size_wh=size_wh,
        native_frame_count=decodable, frames=frames, task=source.task, trial=source.trial,
        surgeon=source.surgeon, skill_level=meta.skill_level if meta else None,
        grs_total=meta.grs_total if meta else None, grs_scores=meta.grs_scores if meta else None,
        kinematics=kinematics, kinematics_note=note,
    )


def _drop_duplicate_names(sources: list[VideoSource], summary: IngestSummary) -> list[VideoSource]:
    """Sources whose video name is unique; files sharing a name all fail (which one is meant?)."""
    by_name: dict[str, list[VideoSource]] = {}
    for source in sources:
        by_name.setdefault(source.name, []).append(source)
    for name, group in by_name.items():
        if len(group) > 1:
            files = ", ".join(ascii(p.path.name)[1:-1] for p in group)
            summary.failed[name] = (
                f"{len(group)} files give the video name {ascii(name)} ({files}); rename all but one "
                "(a video is named after its file, without the extension and _captureN)"
            )
    return [s for s in sources if len(by_name[s.name]) == 1]


class _Writer:
    """Inserts one video at a time in a thread of its own while the caller decodes the next.

    :meth:`submit` waits for the video before (so at most two decoded videos are in memory)
    and records its outcome in the summary; :meth:`stored` answers for the video being
    written too, so a second copy of a file in the same folder is skipped as before.
    """

    def __init__(self, store: Store, summary: IngestSummary) -> None:
        self.store, self.summary = store, summary
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="labeltool-writer")
        self._pending: tuple[NewVideo, Future[None]] | None = None

    def stored(self, digest: str) -> bool:
        if self._pending is not None and self._pending[0].content_hash == digest:
            self.wait()
        return self.store.read(lambda s: video_by_hash(s, digest)) is not None

    def submit(self, new: NewVideo) -> None:
        self.wait()
        job = self._pool.submit(self.store.write, lambda s: insert_video(s, new))
        self._pending = (new, job)

    def wait(self) -> None:
        if self._pending is None:
            return
        new, job = self._pending
        self._pending = None
        try:
            job.result()
        except (StoreError, OSError) as exc:
            self.summary.failed[new.name] = str(exc)
            return
        if new.kinematics_note:
            self.summary.warnings.append(f"{new.name}: {new.kinematics_note}")
        self.summary.added.append(new.name)

    def close(self) -> None:
        try:
            self.wait()
        finally:
            self._pool.shutdown()


def ingest_path(store: Store, root: Path, options: IngestOptions | None = None) -> IngestSummary:
    """Ingest every video found under ``root``; returns what happened to each."""
    options = options or IngestOptions()
    sources, errors = discover(Path(root))
    summary = IngestSummary(warnings=list(errors))
    if not sources:
        raise InputError(f"{root}: no videos found (expected video/*.avi or a folder of videos)")
    sources = _drop_duplicate_names(sources, summary)
    videos_bar = tqdm(sources, desc="ingest", unit="video", disable=not options.progress)
    side = ThreadPoolExecutor(max_workers=1, thread_name_prefix="labeltool-side")  # SHA-256, kinematics
    writer = _Writer(store, summary)
    try:
        for source in videos_bar:
            videos_bar.set_postfix_str(source.name)
            try:
                digest = side.submit(file_sha256, source.path)  # hashed while the frames decode
                kinematics = side.submit(load_kinematics, source.kinematics_path) if source.kinematics_path else None
                with tqdm(desc=source.name, unit="frame", leave=False, disable=not options.progress) as bar:
                    new = prepare_video(source, options, content_hash=digest, kinematics=kinematics, bar=bar,
                                        stored=writer.stored)
                writer.submit(new)  # inserted while the next video decodes
            except AlreadyStored:
                summary.skipped.append(source.name)
            except (InputError, StoreError, OSError) as exc:
                summary.failed[source.name] = str(exc)
    finally:
        writer.close()
        side.shutdown()
    return summary
