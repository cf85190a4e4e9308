"""``make demo``: the main job on the embedded defaults.

Generates a small synthetic JIGSAWS dataset in the JIGSAWS look (``--scene jigsaws``: a cream
pad on a dark cluttered bench, black shafts; docs/synth.md), ingests it into a SQLite file,
runs the weight-free ``classical`` proposer, samples videos for annotation, assigns them to demo
residents and starts the UI. Every step is idempotent, so running it again reuses what is
there (proposals resume, sampling and assignment are done once).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from labeltool.cli import cli
from labeltool.sample.service import latest_batch
from labeltool.store import Store
from labeltool.store.assignments import active_assignments
from labeltool.store.users import add_user, list_users

DEMO_PASSWORD = "labeltool-demo"
DEMO_USERS = (("lead", "lead"), ("engineer", "engineer"), ("resident1", "resident"), ("resident2", "resident"))


def run_step(args: list[str]) -> None:
    print("$ labeltool " + " ".join(args), flush=True)
    cli.main(args=args, prog_name="labeltool", standalone_mode=False)


def ensure_users(store: Store) -> None:
    def go(s):
        have = {u.name for u in list_users(s)}
        for name, role in DEMO_USERS:
            if name not in have:
                add_user(s, name, role, DEMO_PASSWORD)
    store.write(go)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dir", type=Path, default=Path("demo"))
    parser.add_argument("--videos", type=int, default=4)
    parser.add_argument("--port", type=int, default=7860)
    parser.add_argument("--no-serve", action="store_true", help="Stop before starting the UI.")
    args = parser.parse_args(argv)
    args.dir.mkdir(parents=True, exist_ok=True)
    data = args.dir / "data"
    url = f"sqlite:///{(args.dir / 'labeltool.db').resolve()}"
    db = ["--db", url]
    if not (data / "Suturing" / "meta_file_Suturing.txt").is_file():
        run_step(["synth", str(data), "--videos", str(args.videos), "--seed", "0", "--scene", "jigsaws"])
    run_step([*db, "ingest", str(data)])
    store = Store.open(url)
    ensure_users(store)
    run_step([*db, "propose", "--proposer", "classical"])
    if store.read(latest_batch) is None:
        n = max(2, args.videos - 1)
        run_step([*db, "sample", "--n", str(n), "--val", "1", "--seed", "0"])
    if not store.read(active_assignments):
        run_step([*db, "assign", "--residents", "resident1,resident2"])
    run_step([*db, "status"])
    store.close()
    users = ", ".join(f"{name} ({role})" for name, role in DEMO_USERS)
    print(f"\ndemo users: {users}; password for all: {DEMO_PASSWORD}", flush=True)
    if not args.no_serve:
        run_step([*db, "serve", "--port", str(args.port)])


if __name__ == "__main__":
    main()
