"""``make demo``: the main job on the embedded defaults.

Generates a small synthetic JIGSAWS dataset, ingests it into a SQLite file, runs the
weight-free proposer, samples and assigns videos to demo users, and starts the UI. Every
step is idempotent, so running it again reuses what is there.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from labeltool.cli import cli


def run_step(args: list[str]) -> None:
    print("$ labeltool " + " ".join(args), flush=True)
    cli.main(args=args, prog_name="labeltool", standalone_mode=False)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dir", type=Path, default=Path("demo"))
    parser.add_argument("--videos", type=int, default=4)
    parser.add_argument("--no-serve", action="store_true", help="Stop before starting the UI.")
    args = parser.parse_args(argv)
    args.dir.mkdir(parents=True, exist_ok=True)
    data = args.dir / "data"
    db = ["--db", f"sqlite:///{args.dir / 'labeltool.db'}"]
    if not (data / "Suturing" / "meta_file_Suturing.txt").is_file():
        run_step(["synth", str(data), "--videos", str(args.videos), "--seed", "0"])
    run_step([*db, "ingest", str(data)])
    run_step([*db, "status"])


if __name__ == "__main__":
    main()
