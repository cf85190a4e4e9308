"""Train yolo11n-seg for one epoch on an export, with every network call refused and recorded.

Run as ``python offline_train.py DATA_YAML PROJECT_DIR [IMGSZ]`` in a fresh interpreter whose
environment sets ``YOLO_OFFLINE=1`` and ``YOLO_CONFIG_DIR`` (holding the font ultralytics
wants). Prints one JSON line: the network attempts (must be empty), the weights written and
the dataset scan results of both splits.
"""

from __future__ import annotations

import json
import socket
import sys
from pathlib import Path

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


def main(data_yaml: str, project: str, imgsz: int) -> None:
    import numpy as np
    from ultralytics import YOLO
    from ultralytics.utils import SETTINGS

    SETTINGS.update(sync=False, datasets_dir=project, runs_dir=project, weights_dir=project)
    model = YOLO("yolo11n-seg.yaml")
    model.train(
        data=data_yaml, epochs=1, imgsz=imgsz, batch=4, workers=0, device="cpu", project=project,
        name="train", exist_ok=True, pretrained=False, amp=False, plots=False, verbose=False,
        fliplr=0.0, seed=0, deterministic=True,
    )
    save_dir = Path(model.trainer.save_dir)
    root = Path(data_yaml).parent
    scans = {}
    for split in ("train", "val"):
        cache = np.load(root / "labels" / f"{split}.cache", allow_pickle=True).item()
        nf, nm, ne, nc, total = cache["results"]
        scans[split] = {"found": nf, "missing": nm, "empty": ne, "corrupt": nc, "total": total,
                        "messages": cache["msgs"]}
    print(json.dumps({
        "attempts": ATTEMPTS,
        "weights": sorted(p.name for p in (save_dir / "weights").glob("*.pt")),
        "best": str(save_dir / "weights" / "best.pt"),
        "scans": scans,
    }))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 160)
