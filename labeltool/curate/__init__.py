"""The curation domain, without a web framework: what people do to labels, and in which order.

- :mod:`~labeltool.curate.users` — :class:`SessionUser`, roles, lanes and the access check
  (:func:`~labeltool.curate.users.lane_for`);
- :mod:`~labeltool.curate.login` — the log-in core: passwords, rate limits, sessions;
- :mod:`~labeltool.curate.frames` — :class:`~labeltool.curate.frames.FrameView` (one frame
  with both tools' labels) and the decoded-frame cache;
- :mod:`~labeltool.curate.actions` — every edit (mask, tip, absent, accept/reject, swap,
  refine), saved at once with the version the editor loaded;
- :mod:`~labeltool.curate.history` — undo and redo replayed from the revision history;
- :mod:`~labeltool.curate.propagation` — propagation runs to the next frames;
- :mod:`~labeltool.curate.queue` — the videos a person sees and the order frames come up;
- :mod:`~labeltool.curate.gold` — gold frames: marking them, a resident's own gold lane
  (:func:`~labeltool.curate.users.frame_lane`);
- :mod:`~labeltool.curate.flags`, :mod:`~labeltool.curate.timeline` — difficult / occluded, the timeline strip.

"Done" has one meaning everywhere (:mod:`labeltool.record`, ``LabelStatus.DONE``). The web UI
(:mod:`labeltool.ui`) is one front end over these functions; a CLI or REST front end would
call the same ones.
"""

from labeltool.curate.users import AccessDenied, SessionUser, lane_for

__all__ = ["AccessDenied", "SessionUser", "lane_for"]
