"""``--kind yolo``: train ultralytics YOLO11-seg on the curated labels, offline, and score it.

1. The project's own exporter writes the curated frames of the training videos (accepted
   labels, absent tools as negatives) as a YOLO-seg dataset into a temporary
   folder; the held-out frames are moved to its ``val`` split, and ``data.yaml`` is
   rewritten by the exporter's own :func:`~labeltool.export.yolo.data_yaml_text`.
2. ultralytics trains ``--weights`` (a local pretrained ``.pt``) or, without one, the model
   yaml from scratch: ``fliplr=0`` (the classes are left/right), ``amp=False``,
   ``plots=False``, ``workers=0``; nothing is downloaded (``YOLO_OFFLINE``, settings
   ``sync=False``, a config folder holding a local font, because ultralytics fetches
   ``Arial.ttf`` when it has none). One progress bar step per epoch.
3. ``best.pt`` is scored on the held-out and unseen curated frames by the ``yolo``
   proposer's own prediction code, and returned as bytes for the registry.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from tqdm import tqdm

from labeltool.learn.validation import score_predictions
from labeltool.record import LabelStatus
from labeltool.store import Store

FONTS = ("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/dejavu/DejaVuSans.ttf")


def offline_ultralytics() -> None:
    """Settings that keep ultralytics off the network (call before importing it)."""
    os.environ.setdefault("YOLO_OFFLINE", "1")
    if "YOLO_CONFIG_DIR" not in os.environ:
        from labeltool.propose.registered import cache_dir

        cfg = cache_dir() / "ultralytics"
        (cfg / "Ultralytics").mkdir(parents=True, exist_ok=True)
        os.environ["YOLO_CONFIG_DIR"] = str(cfg)
    cfg = Path(os.environ["YOLO_CONFIG_DIR"])
    for target in (cfg / "Arial.ttf", cfg / "Ultralytics" / "Arial.ttf"):
        if not target.is_file():
            font = next((f for f in FONTS if Path(f).is_file()), None)
            if font is not None:
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy(font, target)


def _export(store: Store, data, root: Path) -> Path:
    """A YOLO-seg export of the training videos with the held-out frames as ``val``."""
    from labeltool.export import ExportFilters, ExportOptions, export_dataset
    from labeltool.export.selection import frame_stem
    from labeltool.export.yolo import data_yaml_text

    videos = tuple(sorted({data.frame(i).video for i in data.split.train}))
    filters = ExportFilters(statuses=(LabelStatus.ACCEPTED,), videos=videos, split_all="train")
    export_dataset(store, root, fmt="yolo", filters=filters, options=ExportOptions(progress=False))
    trained = {frame_stem(data.frame(i).video, data.frame(i).frame_index) for i in data.split.train}
    splits = ["train"]
    for folder in ("images", "labels"):
        (root / folder / "val").mkdir(parents=True, exist_ok=True)
    moved = 0
    for label in sorted((root / "labels" / "train").glob("*.txt")):
        if label.stem in trained:
            continue
        shutil.move(str(label), root / "labels" / "val" / label.name)
        image = root / "images" / "train" / f"{label.stem}.jpg"
        shutil.move(str(image), root / "images" / "val" / image.name)
        moved += 1
    if moved:
        splits.append("val")
    (root / "data.yaml").write_text(data_yaml_text(class_names=filters.class_names, splits=splits, task="segment"))
    return root / "data.yaml"


def _train(data_yaml: Path, project: Path, options) -> Path:
    offline_ultralytics()
    try:
        from ultralytics import YOLO
        from ultralytics.utils import SETTINGS
    except ImportError:
        from labeltool.learn.pipeline import TrainError

        raise TrainError("--kind yolo needs ultralytics: pip install 'labeltool[yolo]' (or use --kind learned)") from None

    from labeltool.propose.hub import resolve_device

    SETTINGS.update(sync=False)
    if options.weights:
        weights = Path(options.weights).expanduser()
        if not weights.is_file():
            raise FileNotFoundError(f"--weights {weights} does not exist; pass a local pretrained YOLO-seg .pt, "
                                    "or leave --weights out to train from the model yaml")
        model = YOLO(str(weights), task="segment")
    else:
        model = YOLO(options.model_yaml, task="segment")
    bar = tqdm(total=options.epochs, desc="train yolo", unit="epoch", disable=not options.progress)
    model.add_callback("on_fit_epoch_end", lambda trainer: bar.update(1))
    device = resolve_device(options.device)
    try:
        model.train(
            data=str(data_yaml), epochs=options.epochs, imgsz=options.imgsz, batch=options.batch, workers=0,
            device="cpu" if device == "cpu" else 0, project=str(project), name="train", exist_ok=True,
            pretrained=bool(options.weights), amp=False, plots=False, verbose=False, fliplr=0.0,
            seed=options.seed, deterministic=True, val=True,
        )
    finally:
        bar.close()
    best = Path(model.trainer.save_dir) / "weights" / "best.pt"
    if not best.is_file():
        best = Path(model.trainer.save_dir) / "weights" / "last.pt"
    return best


def dataset_scan(root: Path) -> dict[str, dict[str, Any]]:
    """What ultralytics' label scan found per split (its ``labels/<split>.cache``)."""
    import numpy as np

    out = {}
    for cache in sorted((root / "labels").glob("*.cache")):
        results = np.load(cache, allow_pickle=True).item()
        found, missing, empty, corrupt, total = (int(v) for v in results["results"])
        out[cache.stem] = {"found": found, "missing": missing, "empty": empty, "corrupt": corrupt, "total": total,
                           "messages": list(results.get("msgs", []))[:5]}
    return out


def train_yolo(data, options, store: Store) -> tuple[bytes, dict[str, Any], dict[str, Any]]:
    """``(best.pt bytes, params, validation)`` for :func:`labeltool.learn.pipeline.train_model`."""
    from labeltool.propose.yolo import YoloProposer, file_revision

    with tempfile.TemporaryDirectory(prefix="labeltool-yolo-") as tmp:
        tmp = Path(tmp)
        data_yaml = _export(store, data, tmp / "dataset")
        best = _train(data_yaml, tmp / "runs", options)
        scan = dataset_scan(data_yaml.parent)
        proposer = YoloProposer.build(weights=str(best), device=options.device, imgsz=options.imgsz, conf=0.25)
        pairs = {}
        for group, ids in (("seen", data.split.held_out), ("unseen", data.split.unseen)):
            pairs[group] = []
            for start in range(0, len(ids), 8):
                chunk = ids[start:start + 8]
                for fid, tools in zip(chunk, proposer.predict_frames([data.images[i] for i in chunk])):
                    pairs[group].append(({t: (r.mask, r.tip_xy) for t, r in tools.items()}, data.frame(fid).labels))
        validation = score_predictions(pairs)
        blob = best.read_bytes()
        params = {"model_yaml": None if options.weights else options.model_yaml, "epochs": options.epochs,
                  "imgsz": options.imgsz, "batch": options.batch, "seed": options.seed,
                  "val_fraction": options.val_fraction, "dataset_scan": scan,
                  "pretrained": None if not options.weights else {"path": str(Path(options.weights).expanduser().resolve()),
                                                                  "revision": file_revision(Path(options.weights).expanduser())}}
    return blob, params, validation
