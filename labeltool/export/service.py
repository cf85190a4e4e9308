"""The export's one read of the store: the videos, the lane-0 labels an export can hold, counts.

:func:`select_for_export` runs inside the export's read transaction (one consistent state
while people edit) and hands plain records to the pure rules of
:func:`labeltool.export.selection.build_selection`. Only decided labels (the filters'
statuses and ``absent``) and rejected ones are read: the rest never reach an export.
"""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from labeltool.export.selection import ExportError, ExportFilters, ExportSelection, build_selection
from labeltool.record import LabelStatus
from labeltool.store.labels import record_from_row
from labeltool.store.models import Frame, Label, Revision, User, Video


def select_for_export(session: Session, filters: ExportFilters) -> ExportSelection:
    """Read the frames and labels an export holds (one consistent read in ``session``)."""
    videos = {v.id: v for v in session.scalars(select(Video).order_by(Video.name))}
    if filters.videos:
        by_name = {v.name: v for v in videos.values()}
        unknown = [n for n in filters.videos if n not in by_name]
        if unknown:
            raise ExportError(
                f"no video {', '.join(map(repr, unknown))} in the store; see `labeltool status` for names"
            )
        videos = {by_name[n].id: by_name[n] for n in sorted(set(filters.videos))}
    in_videos = (Label.lane == 0, Frame.video_id.in_(list(videos)))
    status_counts = dict(
        session.execute(
            select(Label.status, func.count()).join(Frame, Frame.id == Label.frame_id)
            .where(*in_videos).group_by(Label.status)
        ).all()
    )
    wanted = LabelStatus.values({*filters.statuses, LabelStatus.ABSENT, LabelStatus.REJECTED})
    names = {u.id: u.name for u in session.scalars(select(User))}
    rows = session.execute(
        select(Label, Frame)
        .join(Frame, Frame.id == Label.frame_id)
        .where(*in_videos, Label.status.in_(wanted))
        .order_by(Frame.video_id, Frame.index, Label.tool)
    ).all()
    labels = [(frame, record_from_row(row, author=names.get(row.author_id), frame=frame)) for row, frame in rows]
    return build_selection(filters, videos, labels, status_counts=status_counts,
                           max_revision_id=session.scalar(select(func.max(Revision.id))))
