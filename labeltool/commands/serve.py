"""`labeltool serve`: the residents' correction UI and the lead dashboard."""

from __future__ import annotations

import click

from labeltool.commands.base import StoreRef, cli, pass_store


@cli.command()
@click.option("--host", default="127.0.0.1", show_default=True, help="Interface to bind (loopback by default).")
@click.option("--port", default=7860, show_default=True, type=click.IntRange(1, 65535), help="TCP port.")
@click.option("--sam2", "sam2", default=None, metavar="ID_OR_DIR",
              help="SAM 2 for click-to-refine and propagation (hub id or save_pretrained folder); "
                   "without it GrabCut and optical flow are used.")
@click.option("--device", default="auto", show_default=True, help="torch device for SAM 2.")
@pass_store
def serve(ref: StoreRef, host: str, port: int, sam2: str | None, device: str) -> None:
    """Serve the correction UI (log-in required; users come from `labeltool users add`)."""
    import os

    os.environ["GRADIO_ANALYTICS_ENABLED"] = "False"
    from labeltool.ui.handlers import UiConfig
    from labeltool.ui.server import is_loopback, serve as serve_ui

    store = ref.get()
    if not is_loopback(host):
        click.echo(f"warning: binding to {host}, not loopback: anyone who can reach this machine on port {port} "
                   "sees the log-in page; put it behind HTTPS (the session cookie is only marked Secure over HTTPS)",
                   err=True)
    click.echo(f"labeltool UI for {store.url} at http://{'localhost' if is_loopback(host) else host}:{port}/ "
               "(Ctrl+C to stop)")
    serve_ui(store, host=host, port=port, config=UiConfig(sam2=sam2, device=device))
