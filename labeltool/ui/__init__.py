"""The resident correction UI: Gradio and FastAPI wiring over :mod:`labeltool.curate`.

The curation rules (edit actions, undo/redo, propagation, the work queue, frame views,
users, lanes and the log-in core) live in :mod:`labeltool.curate`, without Gradio; this
package only wires them to a browser:

- :mod:`labeltool.ui.server` — ``create_app`` (FastAPI: ``/login``, ``/logout``, the Gradio
  app at ``/`` behind a session gate), ``serve`` and ``ServerThread``;
- :mod:`labeltool.ui.auth` — the session cookie and :func:`require_user`;
- :mod:`labeltool.ui.app` / :mod:`~labeltool.ui.handlers` — the Blocks layout, its wiring and
  the event handlers; :mod:`~labeltool.ui.screen` — what an event changes on the page;
- :mod:`labeltool.ui.views` / :mod:`~labeltool.ui.render` — HTML fragments and pixels;
- :mod:`labeltool.ui.dashboard` — the lead's tab.

Nothing here starts a server or imports Gradio at import time.
"""

from labeltool.ui.auth import require_user

__all__ = ["require_user"]
