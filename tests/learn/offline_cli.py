"""Run the labeltool command line with every network call refused and recorded.

``python offline_cli.py ARGS...`` runs ``labeltool ARGS...`` in this interpreter with
``socket.connect`` / ``connect_ex`` / ``getaddrinfo`` refused for internet addresses, then
prints one JSON line ``{"exit": code, "attempts": [...]}`` (attempts must stay empty).
"""

from __future__ import annotations

import json
import socket
import sys

ATTEMPTS: list[str] = []
_connect = socket.socket.connect
_connect_ex = socket.socket.connect_ex


def _refuse(self, address):
    if self.family in (socket.AF_INET, socket.AF_INET6):
        ATTEMPTS.append(f"connect {address}")
        raise OSError("network access is disabled in this test")
    return _connect(self, address)


def _refuse_ex(self, address):
    if self.family in (socket.AF_INET, socket.AF_INET6):
        ATTEMPTS.append(f"connect_ex {address}")
        return 111  # ECONNREFUSED
    return _connect_ex(self, address)


def _no_dns(host, *args, **kwargs):
    ATTEMPTS.append(f"getaddrinfo {host}")
    raise socket.gaierror("network access is disabled in this test")


socket.socket.connect = _refuse
socket.socket.connect_ex = _refuse_ex
socket.getaddrinfo = _no_dns


def main(argv: list[str]) -> None:
    from labeltool.cli import cli

    try:
        cli.main(args=argv, prog_name="labeltool", standalone_mode=False)
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    except Exception as exc:
        print(f"{type(exc).__name__}: {exc}", file=sys.stderr)
        code = 1
    print(json.dumps({"exit": code, "attempts": ATTEMPTS}))


if __name__ == "__main__":
    main(sys.argv[1:])
