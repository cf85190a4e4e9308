"""``labeltool serve`` as a real subprocess: URL, loopback warning, fail-fast options."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from tests.db import copy_db


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _labeltool(*args: str) -> list[str]:
    return [sys.executable, "-m", "labeltool.cli", *args]


def test_serve_prints_the_url_warns_off_loopback_and_serves_the_login_page(ui_db: Path, tmp_path: Path):
    db = copy_db(ui_db, tmp_path / "serve.db")
    port = _free_port()
    proc = subprocess.Popen(
        _labeltool("--db", f"sqlite:///{db}", "serve", "--host", "0.0.0.0", "--port", str(port)),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={"GRADIO_ANALYTICS_ENABLED": "False", "HF_HUB_OFFLINE": "1", "PATH": "/usr/bin:/bin"},
    )
    try:
        deadline = time.monotonic() + 90
        body = None
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/login", timeout=2) as resp:
                    body = resp.read().decode()
                break
            except OSError:
                time.sleep(0.3)
        assert body is not None and 'id="login-submit"' in body, proc.stderr.read() if proc.poll() is not None else ""
    finally:
        proc.terminate()
        out, err = proc.communicate(timeout=20)
    assert f":{port}/" in out and "Ctrl+C" in out
    assert "warning: binding to 0.0.0.0, not loopback" in err


def test_serve_with_a_missing_sam2_folder_fails_at_once_with_the_fix(tmp_path: Path):
    missing = tmp_path / "no-such-sam2"
    res = subprocess.run(
        _labeltool("--db", f"sqlite:///{tmp_path / 'x.db'}", "serve", "--port", str(_free_port()), "--sam2", str(missing)),
        capture_output=True, text=True, timeout=120,
        env={"GRADIO_ANALYTICS_ENABLED": "False", "HF_HUB_OFFLINE": "1", "PATH": "/usr/bin:/bin"},
    )
    assert res.returncode == 1, res.stdout + res.stderr
    assert "Error:" in res.stderr and str(missing) in res.stderr and "Traceback" not in res.stderr


@pytest.mark.parametrize("port", ["0", "70000", "http"])
def test_serve_rejects_a_bad_port(port: str):
    res = subprocess.run(_labeltool("serve", "--port", port), capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "--port" in res.stderr
