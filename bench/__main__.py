"""`python -m bench [AREA ...]`: run every bench/bench_*.py (or the named areas), print one table."""

from __future__ import annotations

import importlib
import os
import pkgutil
import sys
import traceback

os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("YOLO_OFFLINE", "1")

from bench.common import format_table


def main(argv: list[str]) -> int:
    import bench

    names = sorted(m.name for m in pkgutil.iter_modules(bench.__path__) if m.name.startswith("bench_"))
    wanted = [f"bench_{a}" for a in argv] or names
    if not argv:  # make bench: the scale table's quick set (python -m bench scale runs every size)
        os.environ.setdefault("BENCH_SCALE_SIZES", "quick")
    rows, failed = [], []
    for name in wanted:
        print(f"running {name} ...", file=sys.stderr, flush=True)
        try:
            rows.extend(importlib.import_module(f"bench.{name}").run())
        except Exception:  # a broken benchmark must not hide the others' figures
            failed.append(name)
            traceback.print_exc()
    print(format_table(rows))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
