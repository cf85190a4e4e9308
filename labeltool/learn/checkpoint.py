"""The learned model's weights file: what it holds and how it is read back safely.

A checkpoint is ``torch.save`` of a plain dict (tensors, numbers, strings, lists): the format
tag and version, the network config, the state dict, the work size, whether it reads the
background channel and the stored frame size it was trained on. It is read with
``torch.load(weights_only=True)``, so a file can never run code when loaded. Anything else
(a YOLO ``.pt``, a truncated blob, another format) is refused with one line naming the fix.
"""

from __future__ import annotations

import io
from typing import Any

from labeltool.learn.net import NetConfig, ToolNet
from labeltool.learn.predict import Segmenter
from labeltool.store.models_registry import ModelError

FORMAT = "labeltool-learned"
VERSION = 2  # 2: the decoder of labeltool.learn.net (nearest upsampling, logit-level refinement)


def checkpoint_bytes(net: ToolNet, *, work_wh: tuple[int, int], background: bool, size_wh: tuple[int, int],
                     extra: dict[str, Any] | None = None) -> bytes:
    import torch

    payload = {
        "format": FORMAT, "version": VERSION, "net": net.config.to_dict(),
        "state_dict": {k: v.detach().cpu() for k, v in net.state_dict().items()},
        "work_wh": [int(work_wh[0]), int(work_wh[1])], "background": bool(background),
        "size_wh": [int(size_wh[0]), int(size_wh[1])], "extra": dict(extra or {}),
    }
    buf = io.BytesIO()
    torch.save(payload, buf)
    return buf.getvalue()


def _refuse(what: str, name: str) -> ModelError:
    return ModelError(f"model {name} is {what}, not a labeltool learned model; train one with "
                      "`labeltool train --kind learned` (or use --proposer yolo for YOLO weights)")


def load_segmenter(blob: bytes, *, name: str = "file", tip_rule: str | None = None) -> Segmenter:
    """A :class:`Segmenter` from checkpoint bytes (see the module docstring for the checks)."""
    import torch

    try:
        payload = torch.load(io.BytesIO(blob), map_location="cpu", weights_only=True)
    except Exception as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if "weights_only" in text or "Unsupported global" in text:
            raise _refuse("a pickled Python object (such as a YOLO .pt)", name) from None
        raise ModelError(f"model {name} cannot be read ({text[:160]}); the file is corrupt or truncated: "
                         "train the model again") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise _refuse("another kind of checkpoint", name)
    if int(payload.get("version", 0)) > VERSION:
        raise ModelError(f"model {name} was written by a newer labeltool (format {payload['version']}); "
                         "upgrade labeltool to use it")
    if int(payload.get("version", 0)) < VERSION:
        raise ModelError(f"model {name} was trained by an older labeltool (format {payload.get('version')}, "
                         f"this one reads {VERSION}); train it again with `labeltool train --kind learned`")
    net = ToolNet(NetConfig.from_dict(payload["net"]))
    try:
        net.load_state_dict(payload["state_dict"])
    except (RuntimeError, KeyError) as exc:
        raise ModelError(f"model {name} does not match its network config ({str(exc).splitlines()[0][:160]}); "
                         "train the model again") from None
    kwargs = {} if tip_rule is None else {"tip_rule": tip_rule}
    offset = (payload.get("extra") or {}).get("tip_offset_px")
    if offset is not None and (tip_rule is None or tip_rule == (payload.get("extra") or {}).get("tip_rule")):
        kwargs["tip_offset"] = (float(offset[0]), float(offset[1]))  # learned for that rule only
    return Segmenter(net, work_wh=tuple(payload["work_wh"]), background=bool(payload["background"]),
                     size_wh=tuple(payload["size_wh"]), **kwargs)
