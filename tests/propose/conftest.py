"""Model folders for the proposer tests: tiny random Florence-2 / SAM 2, a random YOLO-seg.

All built offline and saved with ``save_pretrained`` / ``torch.save`` into tmp folders, then
loaded by the same from-id-or-folder code a user runs.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Tiny models on a shared 2-core machine run several times faster on one thread."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


# Boxes the tiny Florence-2 is taught to answer (left tool top-left, right tool top-right).
TAUGHT_BOXES = ((0.0, 0.0, 250.0, 200.0), (390.0, 0.0, 640.0, 230.0))


def _first_frames(ingested_db: Path, n: int = 2) -> list[np.ndarray]:
    from sqlalchemy import select

    from labeltool.store import Store
    from labeltool.store.models import Frame
    from labeltool.store.videos import frame_rgb

    store = Store.open(f"sqlite:///{ingested_db}")
    try:
        return store.read(lambda s: [frame_rgb(s, fid) for fid in s.scalars(select(Frame.id).order_by(Frame.id).limit(n))])
    finally:
        store.close()


@pytest.fixture(scope="session")
def tiny_florence_dir(tmp_path_factory: pytest.TempPathFactory, ingested_db: Path) -> Path:
    """A tiny Florence-2 folder (BPE tokenizer trained offline) that answers two boxes."""
    from labeltool.propose.tiny import box_answer, save_florence, teach_florence

    out = tmp_path_factory.mktemp("florence-tiny")
    save_florence(out)
    teach_florence(out, _first_frames(ingested_db), box_answer(TAUGHT_BOXES, (640, 480)), steps=100)
    return out


@pytest.fixture(scope="session")
def tiny_sam2_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny SAM 2 video checkpoint (also loads as the image model)."""
    from labeltool.propose.tiny import save_sam2

    out = tmp_path_factory.mktemp("sam2-tiny")
    save_sam2(out)
    return out


@pytest.fixture(scope="session")
def yolo_env(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An ultralytics config folder with the font it looks for (nothing is downloaded)."""
    import os

    cfg = tmp_path_factory.mktemp("yolo-config")
    for font in ("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",):
        if Path(font).is_file():
            shutil.copy(font, cfg / "Arial.ttf")
    os.environ["YOLO_CONFIG_DIR"] = str(cfg)
    os.environ["YOLO_OFFLINE"] = "1"
    return cfg


@pytest.fixture(scope="session")
def yolo_weights(tmp_path_factory: pytest.TempPathFactory, yolo_env: Path) -> Path:
    """A randomly initialised yolo11n-seg with the export's two classes, saved as a .pt."""
    import torch
    from ultralytics.nn.tasks import SegmentationModel

    torch.manual_seed(0)
    model = SegmentationModel("yolo11n-seg.yaml", nc=2, verbose=False).eval()
    model.names = {0: "left_tool", 1: "right_tool"}
    path = tmp_path_factory.mktemp("yolo") / "random-seg.pt"
    torch.save({"model": model, "train_args": {"task": "segment"}, "date": None, "version": "8.4"}, path)
    return path
