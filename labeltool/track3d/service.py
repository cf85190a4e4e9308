"""The 3D evaluation's own table: depth maps cached per (frame, backend) in ``depth_cache``.

The one module of :mod:`labeltool.track3d` that queries the database itself (videos, frames,
kinematics, labels and runs come from :mod:`labeltool.store`). Maps are stored as encoded by
:func:`labeltool.track3d.depth.cache.encode_map`: ``(height, width, float16 bytes)``.
"""

from __future__ import annotations

from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from labeltool.store.models import DepthCache

EncodedMap = tuple[int, int, bytes]  # (height, width, float16 row-major bytes)


def load_cached(session: Session, frame_ids: list[int], key: str) -> dict[int, EncodedMap]:
    """``frame_id -> encoded map`` of the frames cached for backend ``key``."""
    rows = session.execute(
        select(DepthCache.frame_id, DepthCache.height, DepthCache.width, DepthCache.depth_f16)
        .where(DepthCache.backend == key, DepthCache.frame_id.in_(frame_ids))
    ).all()
    return {r[0]: (r[1], r[2], r[3]) for r in rows}


def save_cached(session: Session, key: str, items: list[tuple[int, EncodedMap]]) -> None:
    """Store (replace) the encoded maps of these frames for backend ``key``."""
    ids = [fid for fid, _ in items]
    session.execute(delete(DepthCache).where(DepthCache.backend == key, DepthCache.frame_id.in_(ids)))
    session.add_all(
        DepthCache(frame_id=fid, backend=key, height=h, width=w, depth_f16=blob) for fid, (h, w, blob) in items
    )


def cached_frame_count(session: Session, key: str) -> int:
    """Frames with a cached map for backend ``key``."""
    return int(session.scalar(select(func.count()).select_from(DepthCache).where(DepthCache.backend == key)) or 0)
