"""The ``models`` table: registering, finding, reading and removing trained proposer models.

A model is registered in one write transaction with its complete weights (a blob, checked
by SHA-256 on every read), so a training killed at any point leaves no row, and a reader
never sees half a model. Models are named: ``--name`` or ``<kind>-<id>``; everywhere a model
is asked for, its id or its name works (:func:`get_model`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from labeltool.store.db import StoreError
from labeltool.store.models import Model, utcnow

MODEL_KINDS = ("learned", "yolo")
_INFO_COLUMNS = (
    Model.id, Model.name, Model.kind, Model.weights_sha256, Model.weights_bytes, Model.frame_width,
    Model.frame_height, Model.created_by, Model.created_at, Model.code_version, Model.train_labels,
    Model.params, Model.train_seconds, Model.validation,
)


class ModelError(StoreError):
    """A model that cannot be found, read or used as asked; the message names the fix."""


@dataclass(frozen=True)
class ModelInfo:
    """A registered model without its weights."""

    id: int
    name: str
    kind: str
    weights_sha256: str
    weights_bytes: int
    size_wh: tuple[int, int]
    created_by: str | None
    created_at: datetime
    code_version: str
    train_labels: dict[str, Any] = field(default_factory=dict)
    params: dict[str, Any] = field(default_factory=dict)
    train_seconds: float = 0.0
    validation: dict[str, Any] = field(default_factory=dict)

    @property
    def revision(self) -> str:
        return "sha256:" + self.weights_sha256[:16]

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id, "name": self.name, "kind": self.kind, "weights_sha256": self.weights_sha256,
            "weights_bytes": self.weights_bytes, "size_wh": list(self.size_wh), "created_by": self.created_by,
            "created_at": self.created_at.isoformat(timespec="seconds") + "Z", "code_version": self.code_version,
            "train_labels": self.train_labels, "params": self.params, "train_seconds": self.train_seconds,
            "validation": self.validation,
        }


def _info(row: Any) -> ModelInfo:
    return ModelInfo(
        id=row.id, name=row.name, kind=row.kind, weights_sha256=row.weights_sha256, weights_bytes=row.weights_bytes,
        size_wh=(row.frame_width, row.frame_height), created_by=row.created_by, created_at=row.created_at,
        code_version=row.code_version, train_labels=dict(row.train_labels or {}), params=dict(row.params or {}),
        train_seconds=float(row.train_seconds), validation=dict(row.validation or {}),
    )


def check_model_name(name: str) -> str:
    name = name.strip()
    if not name or len(name) > 128:
        raise ModelError("a model name must have 1 to 128 characters; pass --name NAME")
    if name.isdigit():
        raise ModelError(f"model name {name!r} is all digits and would read as a model id; pick a name with a letter")
    return name


def register_model(
    session: Session, *, kind: str, weights: bytes, size_wh: tuple[int, int], code_version: str,
    train_labels: dict[str, Any], params: dict[str, Any], train_seconds: float, validation: dict[str, Any],
    name: str | None = None, created_by: str | None = None,
) -> ModelInfo:
    """Insert a model with its complete weights (the caller's transaction commits it)."""
    if kind not in MODEL_KINDS:
        raise ModelError(f"unknown model kind {kind!r}; choose one of {', '.join(MODEL_KINDS)}")
    if not weights:
        raise ModelError("the model has no weights; train it again")
    if name is not None:
        name = check_model_name(name)
        if session.scalar(select(Model.id).where(Model.name == name)) is not None:
            raise ModelError(f"a model named {name!r} exists already; pass another --name or remove it first "
                             f"(`labeltool models remove {name}`)")
    digest = hashlib.sha256(weights).hexdigest()
    row = Model(
        name=name or f"{kind}-pending-{digest[:16]}", kind=kind, weights=weights, weights_sha256=digest,
        weights_bytes=len(weights), frame_width=int(size_wh[0]), frame_height=int(size_wh[1]),
        created_by=created_by, created_at=utcnow(), code_version=code_version, train_labels=train_labels,
        params=params, train_seconds=float(train_seconds), validation=validation,
    )
    session.add(row)
    session.flush()
    if name is None:
        row.name = f"{kind}-{row.id}"
        session.flush()
    return _info(row)


def list_models(session: Session, kind: str | None = None) -> list[ModelInfo]:
    q = select(*_INFO_COLUMNS).order_by(Model.id)
    if kind is not None:
        q = q.where(Model.kind == kind)
    return [_info(r) for r in session.execute(q)]


def get_model(session: Session, ref: int | str, *, kind: str | None = None) -> ModelInfo:
    """A model by id (an int or a string of digits) or by name; ``kind`` must match when given."""
    text = str(ref).strip()
    where = Model.id == int(text) if text.isdigit() else Model.name == text
    row = session.execute(select(*_INFO_COLUMNS).where(where)).first()
    if row is None:
        names = ", ".join(f"{m.id} {m.name}" for m in list_models(session)[-5:]) or "none registered yet"
        raise ModelError(f"no model {text!r} in the store (latest: {names}); `labeltool models list` shows them, "
                         "`labeltool train` registers one")
    info = _info(row)
    if kind is not None and info.kind != kind:
        raise ModelError(f"model {info.name!r} (id {info.id}) is a {info.kind} model, not {kind}; "
                         f"use --proposer {info.kind} or pick a {kind} model (`labeltool models list`)")
    return info


def latest_model(session: Session, kind: str | None = None) -> ModelInfo | None:
    models = list_models(session, kind)
    return models[-1] if models else None


def model_weights(session: Session, model_id: int) -> bytes:
    """The model's weights, checked against the stored SHA-256."""
    row = session.execute(select(Model.weights, Model.weights_sha256, Model.name).where(Model.id == model_id)).first()
    if row is None:
        raise ModelError(f"no model {model_id} in the store; `labeltool models list` shows them")
    blob = bytes(row.weights or b"")
    if hashlib.sha256(blob).hexdigest() != row.weights_sha256:
        raise ModelError(f"the weights of model {row.name!r} (id {model_id}) are corrupt (SHA-256 mismatch); "
                         f"remove it (`labeltool models remove {model_id}`) and train again")
    return blob


def remove_model(session: Session, ref: int | str) -> ModelInfo:
    """Delete a model; runs that used it keep its id and weights hash in their provenance."""
    info = get_model(session, ref)
    session.execute(delete(Model).where(Model.id == info.id))
    return info
