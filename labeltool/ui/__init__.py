"""The resident correction UI: a Gradio app behind our own log-in, over the store.

- :mod:`labeltool.ui.server` — ``create_app`` (FastAPI: ``/login``, ``/logout``, the Gradio
  app at ``/`` behind a session gate), ``serve`` and ``ServerThread``;
- :mod:`labeltool.ui.auth` — sessions, rate-limited log-in, :func:`require_user`;
- :mod:`labeltool.ui.actions`, :mod:`~labeltool.ui.history`, :mod:`~labeltool.ui.propagation`
  — every callback as a plain function over the store (tested without a browser);
- :mod:`labeltool.ui.app` / :mod:`~labeltool.ui.handlers` — the Blocks layout and its wiring.

Nothing here starts a server or imports Gradio at import time.
"""

from labeltool.ui.auth import SessionUser, require_user

__all__ = ["SessionUser", "require_user"]
