"""SQLAlchemy 2 models: the whole labeltool data model.

Portable SQL only (SQLite and PostgreSQL): JSON columns for small structured values,
``LargeBinary`` for encoded frame images and cached depth maps, string enums checked in
Python. Migrations in ``migrations/`` must match these models exactly (a test runs Alembic
autogenerate against a migrated database and expects no difference).

Label layout: ``labels`` holds the *current* label of (frame, tool, lane). Lane 0 is the
curated label every export reads; lane 1+ are independent second annotations used for
inter-annotator agreement. Every change of a label appends one row to ``revisions``
(before/after payloads), so history, undo/redo and throughput come from one table.
Machine output of every run is kept in ``proposals`` (append-only, unique per run, frame
and tool), so a rerun never duplicates and a human edit is never replaced by a proposal.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship


def utcnow() -> datetime:
    return datetime.now(UTC).replace(tzinfo=None)


class Base(DeclarativeBase):
    type_annotation_map = {dict[str, Any]: JSON, list[Any]: JSON}


ROLES = ("resident", "engineer", "lead")
SKILL_LEVELS = ("N", "I", "E")
SPLITS = ("train", "val", "test")


class User(Base):
    __tablename__ = "users"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    role: Mapped[str] = mapped_column(String(16))
    password_hash: Mapped[str] = mapped_column(String(255))
    active: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow)


class AuthSession(Base):
    """A logged-in browser session; only the SHA-256 of the token is stored."""

    __tablename__ = "auth_sessions"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    token_sha256: Mapped[str] = mapped_column(String(64), unique=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    created_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow)
    expires_at: Mapped[datetime] = mapped_column(DateTime)
    revoked: Mapped[bool] = mapped_column(Boolean, default=False)


class LoginAttempt(Base):
    """Every log-in attempt, for rate limiting and audit."""

    __tablename__ = "login_attempts"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    user_name: Mapped[str] = mapped_column(String(64), index=True)
    ok: Mapped[bool] = mapped_column(Boolean)
    created_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow, index=True)


class Video(Base):
    __tablename__ = "videos"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(255), unique=True)  # e.g. Suturing_B001
    source_path: Mapped[str] = mapped_column(Text)
    content_hash: Mapped[str] = mapped_column(String(64), unique=True)  # sha256 of the file
    task: Mapped[str | None] = mapped_column(String(64))
    trial: Mapped[str | None] = mapped_column(String(16))  # e.g. B001
    surgeon: Mapped[str | None] = mapped_column(String(16), index=True)
    skill_level: Mapped[str | None] = mapped_column(String(1))
    grs_total: Mapped[float | None] = mapped_column(Float)
    grs_scores: Mapped[list[Any] | None] = mapped_column(JSON)
    native_fps: Mapped[float] = mapped_column(Float)
    stored_fps: Mapped[float] = mapped_column(Float)
    native_width: Mapped[int] = mapped_column(Integer)
    native_height: Mapped[int] = mapped_column(Integer)
    width: Mapped[int] = mapped_column(Integer)
    height: Mapped[int] = mapped_column(Integer)
    native_frame_count: Mapped[int] = mapped_column(Integer)
    frame_count: Mapped[int] = mapped_column(Integer)
    kinematics_rows: Mapped[int | None] = mapped_column(Integer)
    kinematics_note: Mapped[str | None] = mapped_column(Text)
    split: Mapped[str | None] = mapped_column(String(8))
    camera: Mapped[dict[str, Any] | None] = mapped_column(JSON)  # fx, fy, cx, cy if known
    ingested_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow)

    frames: Mapped[list[Frame]] = relationship(back_populates="video", order_by="Frame.index")


class Frame(Base):
    __tablename__ = "frames"
    __table_args__ = (UniqueConstraint("video_id", "index", name="uq_frames_video_index"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    video_id: Mapped[int] = mapped_column(ForeignKey("videos.id", ondelete="CASCADE"), index=True)
    index: Mapped[int] = mapped_column(Integer)  # stored (down-sampled) frame index
    source_index: Mapped[int] = mapped_column(Integer)  # frame index in the original video
    timestamp_s: Mapped[float] = mapped_column(Float)

    video: Mapped[Video] = relationship(back_populates="frames")


class FrameImage(Base):
    """The stored frame as JPEG bytes (kept apart so frame queries never load pixels)."""

    __tablename__ = "frame_images"
    frame_id: Mapped[int] = mapped_column(
        ForeignKey("frames.id", ondelete="CASCADE"), primary_key=True
    )
    jpeg: Mapped[bytes] = mapped_column(LargeBinary)


class Kinematics(Base):
    """One kinematics row aligned to a stored frame (JIGSAWS 76 columns)."""

    __tablename__ = "kinematics"
    frame_id: Mapped[int] = mapped_column(
        ForeignKey("frames.id", ondelete="CASCADE"), primary_key=True
    )
    source_row: Mapped[int] = mapped_column(Integer)  # 0-based row in the kinematics file
    psm_left_x: Mapped[float] = mapped_column(Float)
    psm_left_y: Mapped[float] = mapped_column(Float)
    psm_left_z: Mapped[float] = mapped_column(Float)
    psm_left_rot: Mapped[list[Any]] = mapped_column(JSON)  # 9 values, row-major
    psm_left_gripper: Mapped[float] = mapped_column(Float)
    psm_right_x: Mapped[float] = mapped_column(Float)
    psm_right_y: Mapped[float] = mapped_column(Float)
    psm_right_z: Mapped[float] = mapped_column(Float)
    psm_right_rot: Mapped[list[Any]] = mapped_column(JSON)
    psm_right_gripper: Mapped[float] = mapped_column(Float)
    values: Mapped[list[Any]] = mapped_column(JSON)  # all 76 columns, MTM-L/MTM-R included


class Run(Base):
    """One proposer run: what produced a set of proposals, with what, and how far it got."""

    __tablename__ = "runs"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    proposer: Mapped[str] = mapped_column(String(64), index=True)
    model_ids: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    prompt: Mapped[str | None] = mapped_column(Text)
    params: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    code_version: Mapped[str] = mapped_column(String(64))
    status: Mapped[str] = mapped_column(String(16), default="running")  # running|finished|failed
    started_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow)
    finished_at: Mapped[datetime | None] = mapped_column(DateTime)
    frames_done: Mapped[int] = mapped_column(Integer, default=0)
    host: Mapped[str | None] = mapped_column(String(255))


class WorkClaim(Base):
    """A worker's claim on a video (or frame range) of a run; expires if not renewed."""

    __tablename__ = "work_claims"
    __table_args__ = (
        UniqueConstraint("run_id", "video_id", "frame_start", name="uq_claims_run_video_start"),
    )
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    video_id: Mapped[int] = mapped_column(ForeignKey("videos.id", ondelete="CASCADE"))
    frame_start: Mapped[int] = mapped_column(Integer, default=0)
    frame_end: Mapped[int] = mapped_column(Integer)  # exclusive
    worker: Mapped[str | None] = mapped_column(String(255))
    status: Mapped[str] = mapped_column(String(16), default="open")  # open|claimed|done
    expires_at: Mapped[datetime | None] = mapped_column(DateTime)


class Proposal(Base):
    """Machine output of one run for one frame and tool (append-only)."""

    __tablename__ = "proposals"
    __table_args__ = (
        UniqueConstraint("run_id", "frame_id", "tool", name="uq_proposals_run_frame_tool"),
    )
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    frame_id: Mapped[int] = mapped_column(ForeignKey("frames.id", ondelete="CASCADE"), index=True)
    tool: Mapped[str] = mapped_column(String(8))
    payload: Mapped[dict[str, Any]] = mapped_column(JSON)  # LabelRecord.to_payload()
    area: Mapped[int] = mapped_column(Integer)
    score: Mapped[float | None] = mapped_column(Float)
    created_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow)


class Label(Base):
    """The current label of (frame, tool, lane); ``version`` guards concurrent edits."""

    __tablename__ = "labels"
    __table_args__ = (
        UniqueConstraint("frame_id", "tool", "lane", name="uq_labels_frame_tool_lane"),
        Index("ix_labels_status", "status"),
    )
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    frame_id: Mapped[int] = mapped_column(ForeignKey("frames.id", ondelete="CASCADE"), index=True)
    tool: Mapped[str] = mapped_column(String(8))
    lane: Mapped[int] = mapped_column(Integer, default=0)
    rle_counts: Mapped[str] = mapped_column(Text)
    height: Mapped[int] = mapped_column(Integer)
    width: Mapped[int] = mapped_column(Integer)
    bbox_x0: Mapped[float | None] = mapped_column(Float)
    bbox_y0: Mapped[float | None] = mapped_column(Float)
    bbox_x1: Mapped[float | None] = mapped_column(Float)
    bbox_y1: Mapped[float | None] = mapped_column(Float)
    area: Mapped[int] = mapped_column(Integer)
    tip_x: Mapped[float | None] = mapped_column(Float)
    tip_y: Mapped[float | None] = mapped_column(Float)
    visible: Mapped[bool] = mapped_column(Boolean, default=True)
    score: Mapped[float | None] = mapped_column(Float)
    status: Mapped[str] = mapped_column(String(16))
    source: Mapped[str] = mapped_column(String(64))  # proposer name or "human"
    run_id: Mapped[int | None] = mapped_column(ForeignKey("runs.id", ondelete="SET NULL"))
    author_id: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    flags: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    version: Mapped[int] = mapped_column(Integer, default=1)
    created_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow)


class Revision(Base):
    """Append-only history: one row per label change, with full before/after payloads."""

    __tablename__ = "revisions"
    __table_args__ = (UniqueConstraint("label_id", "version", name="uq_revisions_label_version"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    label_id: Mapped[int] = mapped_column(ForeignKey("labels.id", ondelete="CASCADE"), index=True)
    version: Mapped[int] = mapped_column(Integer)  # the label version this change produced
    user_id: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    action: Mapped[str] = mapped_column(String(32))  # propose|edit|accept|reject|absent|undo|...
    before: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    after: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow, index=True)


class Assignment(Base):
    __tablename__ = "assignments"
    __table_args__ = (UniqueConstraint("video_id", "user_id", name="uq_assignments_video_user"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    video_id: Mapped[int] = mapped_column(ForeignKey("videos.id", ondelete="CASCADE"), index=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    lane: Mapped[int] = mapped_column(Integer, default=0)
    active: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow)


class SamplingDecision(Base):
    """Why a video was (or was not) picked for annotation, and its split."""

    __tablename__ = "sampling_decisions"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    batch: Mapped[str] = mapped_column(String(64), index=True)
    video_id: Mapped[int] = mapped_column(ForeignKey("videos.id", ondelete="CASCADE"), index=True)
    picked: Mapped[bool] = mapped_column(Boolean)
    split: Mapped[str | None] = mapped_column(String(8))
    stratum: Mapped[str] = mapped_column(String(128))
    reason: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    seed: Mapped[int] = mapped_column(Integer)
    created_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow)


class FrameSelection(Base):
    """A frame chosen for annotation inside a picked video."""

    __tablename__ = "frame_selections"
    __table_args__ = (UniqueConstraint("batch", "frame_id", name="uq_frame_selections_batch_frame"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    batch: Mapped[str] = mapped_column(String(64), index=True)
    frame_id: Mapped[int] = mapped_column(ForeignKey("frames.id", ondelete="CASCADE"), index=True)
    reason: Mapped[str] = mapped_column(String(16))  # spread|hard
    difficulty: Mapped[float | None] = mapped_column(Float)
    created_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow)


class DepthCache(Base):
    """A depth map computed once per (frame, backend) and reused by every evaluation."""

    __tablename__ = "depth_cache"
    __table_args__ = (UniqueConstraint("frame_id", "backend", name="uq_depth_cache_frame_backend"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    frame_id: Mapped[int] = mapped_column(ForeignKey("frames.id", ondelete="CASCADE"), index=True)
    backend: Mapped[str] = mapped_column(String(255))
    height: Mapped[int] = mapped_column(Integer)
    width: Mapped[int] = mapped_column(Integer)
    depth_f16: Mapped[bytes] = mapped_column(LargeBinary)  # float16, row-major (H, W)
    created_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow)


class Model(Base):
    """A proposer model trained from the curated labels (``labeltool train``), weights included.

    The weights are a blob, like ``frame_images``: proposer workers on other machines need
    no shared disk. The row is written in one transaction after the weights are complete,
    so a killed training leaves nothing behind.
    """

    __tablename__ = "models"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(128), unique=True)
    kind: Mapped[str] = mapped_column(String(16), index=True)  # learned|yolo
    weights: Mapped[bytes] = mapped_column(LargeBinary)
    weights_sha256: Mapped[str] = mapped_column(String(64))
    weights_bytes: Mapped[int] = mapped_column(Integer)
    frame_width: Mapped[int] = mapped_column(Integer)  # the stored frame size it was trained on
    frame_height: Mapped[int] = mapped_column(Integer)
    created_by: Mapped[str | None] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow)
    code_version: Mapped[str] = mapped_column(String(64))
    train_labels: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)  # count, videos, frames, labels hash
    params: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    train_seconds: Mapped[float] = mapped_column(Float)
    validation: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)  # held-out IoU / tip error


class GoldFrame(Base):
    """A frame whose lane-0 labels are the reference residents are scored against (quality control).

    Residents label a gold frame in a lane of their own (:func:`labeltool.curate.gold.gold_lane`),
    starting from the machine proposal, so they never see the reference; see :mod:`labeltool.curate.gold`.
    """

    __tablename__ = "gold_frames"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    frame_id: Mapped[int] = mapped_column(ForeignKey("frames.id", ondelete="CASCADE"), unique=True)
    added_by: Mapped[str | None] = mapped_column(String(64))
    source: Mapped[str] = mapped_column(String(16))  # manual|sample
    created_at: Mapped[datetime] = mapped_column(DateTime, default=utcnow)
