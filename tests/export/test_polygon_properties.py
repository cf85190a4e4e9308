"""Property-based checks of mask → rings → one polygon → YOLO text → mask (hypothesis).

Masks come from two strategies: random shapes (ellipses with holes punched in, so holes,
several parts and islands all occur) and raw random pixel arrays (specks, diagonal-only
contacts, one-pixel lines). Each polygon is read back by the consumers' own code:
ultralytics' ``polygon2mask`` (YOLO-seg training) and pycocotools' ``frPyObjects`` (COCO
polygons). Settings are derandomized, so every run checks the same examples.
"""

from __future__ import annotations

import cv2
import numpy as np
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from labeltool.export.fidelity import FidelityReport, yolo_fidelity
from labeltool.export.polygons import denormalise_xy, mask_to_polygon, mask_to_rings, normalise_xy
from labeltool.export.selection import ExportFilters, ExportItem
from labeltool.export.yolo import (
    DECIMALS,
    item_to_label_text,
    pose_row_to_box_tip,
    record_to_pose_row,
    record_to_seg_row,
    seg_row_to_polygon,
)
from labeltool.masks import mask_iou, mask_to_xyxy
from labeltool.record import LabelRecord, LabelStatus
from tests.export.builders import n_parts

PROPERTY = settings(derandomize=True, deadline=None, max_examples=120)


@st.composite
def shape_masks(draw) -> np.ndarray:
    """1-4 filled ellipses with 0-3 discs removed, on a canvas of 8..48 × 8..64 pixels."""
    h, w = draw(st.integers(8, 48)), draw(st.integers(8, 64))
    canvas = np.zeros((h, w), np.uint8)
    for _ in range(draw(st.integers(1, 4))):
        centre = (draw(st.integers(0, w - 1)), draw(st.integers(0, h - 1)))
        axes = (draw(st.integers(0, w // 2)), draw(st.integers(0, h // 2)))
        cv2.ellipse(canvas, centre, axes, draw(st.integers(0, 179)), 0, 360, 1, -1)
    for _ in range(draw(st.integers(0, 3))):
        centre = (draw(st.integers(0, w - 1)), draw(st.integers(0, h - 1)))
        cv2.circle(canvas, centre, draw(st.integers(1, 6)), 0, -1)
    return canvas.astype(bool)


pixel_masks = st.tuples(st.integers(1, 24), st.integers(1, 24)).flatmap(lambda hw: arrays(np.bool_, hw))
any_mask = st.one_of(shape_masks(), pixel_masks)


def _ultralytics(polygon_xy: np.ndarray, size_hw: tuple[int, int]) -> np.ndarray:
    from ultralytics.data.utils import polygon2mask

    return polygon2mask(size_hw, [np.asarray(polygon_xy).reshape(-1)], color=1).astype(bool)


def _yolo_read_back(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(polygon as written, polygon as read from the row text)`` in pixels."""
    h, w = mask.shape
    record = LabelRecord.from_mask(mask, tool="left")
    row = record_to_seg_row(record, class_id=0)
    class_id, read = seg_row_to_polygon(row, (w, h))
    assert class_id == 0
    return mask_to_polygon(mask), read


def _holes(mask: np.ndarray) -> int:
    """Background regions (4-connected) that do not touch the image border."""
    n, labels = cv2.connectedComponents((~mask).astype(np.uint8), connectivity=4)
    border = set(np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]])).tolist())
    return len(set(range(1, n)) - border)


@PROPERTY
@given(any_mask)
def test_rings_are_every_part_and_every_hole_traced_on_mask_pixels(mask):
    rings = mask_to_rings(mask)
    outer = [r for r in rings if not r.is_hole]
    assert len(outer) == n_parts(mask)  # 8-connected parts, islands inside holes included
    assert len(rings) - len(outer) == _holes(mask)
    for ring in rings:
        xs, ys = ring.xy[:, 0], ring.xy[:, 1]
        assert mask[ys, xs].all()  # both kinds of border run through the mask's own pixels
        if ring.is_hole:
            assert not rings[ring.parent].is_hole


@PROPERTY
@given(any_mask)
def test_ultralytics_reads_every_pixel_back_and_adds_only_bridge_pixels(mask):
    if not mask.any():
        assert mask_to_polygon(mask) is None
        assert record_to_seg_row(LabelRecord.from_mask(mask, tool="left"), class_id=0) is None
        return
    _written, read = _yolo_read_back(mask)
    back = _ultralytics(read, mask.shape)
    assert not (mask & ~back).any(), "a mask pixel was lost"
    outline = np.zeros(mask.shape, np.uint8)
    cv2.polylines(outline, [read.astype(np.int32).reshape(-1, 1, 2)], True, 1, 1)
    assert not (back & ~mask & ~outline.astype(bool)).any(), "an added pixel is not on the polygon's own edges"
    assert mask_to_xyxy(back) == mask_to_xyxy(mask)  # bridges run inside the box


@PROPERTY
@given(shape_masks().filter(lambda m: n_parts(m) == 1))
def test_one_part_with_any_holes_comes_back_exactly(mask):
    _written, read = _yolo_read_back(mask)
    back = _ultralytics(read, mask.shape)
    assert np.array_equal(back, mask), f"{int((back != mask).sum())} pixels differ"
    assert _holes(back) == _holes(mask)


@PROPERTY
@given(any_mask.filter(lambda m: m.any()))
def test_pycocotools_reads_the_polygon_between_the_interior_and_the_mask(mask):
    from pycocotools import mask as coco_mask

    h, w = mask.shape
    polygon = mask_to_polygon(mask)
    coco = coco_mask.decode(coco_mask.merge(coco_mask.frPyObjects([polygon.reshape(-1).tolist()], h, w))).astype(bool)
    # pixel-centre vertices: COCO's area rule keeps every pixel whose 4 neighbours are mask,
    # may drop border pixels, and never goes beyond what ultralytics fills
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    interior = cv2.erode(np.pad(mask.astype(np.uint8), 1), cross)[1:-1, 1:-1].astype(bool)
    assert not (interior & ~coco).any()
    assert not (coco & ~_ultralytics(polygon, (h, w))).any()
    if n_parts(mask) == 1:
        assert not (coco & ~mask).any()


@PROPERTY
@given(st.integers(1, 4096), st.integers(1, 4096), st.data())
def test_normalise_then_denormalise_is_the_clipped_point(w, h, data):
    xy = np.array(data.draw(st.lists(st.tuples(st.floats(-2.0 * w, 3.0 * w), st.floats(-2.0 * h, 3.0 * h)),
                                     min_size=1, max_size=20)))
    norm = normalise_xy(xy, (w, h))
    assert norm.min() >= 0.0 and norm.max() <= 1.0
    clipped = np.clip(xy, 0.0, [w, h])
    np.testing.assert_allclose(denormalise_xy(norm, (w, h)), clipped, rtol=1e-12, atol=1e-9)
    # the 6 written decimals move a point by at most half a unit of the last decimal
    written = denormalise_xy(np.round(norm, DECIMALS), (w, h))
    assert np.all(np.abs(written - clipped) <= 0.5 * 10.0**-DECIMALS * np.array([w, h]) + 1e-9)


@PROPERTY
@given(any_mask.filter(lambda m: m.any()))
def test_seg_row_text_parses_back_to_the_written_numbers(mask):
    h, w = mask.shape
    written, read = _yolo_read_back(mask)
    assert read.shape == written.shape and len(read) >= 3
    np.testing.assert_array_equal(read, denormalise_xy(np.round(normalise_xy(written, (w, h)), DECIMALS), (w, h)))
    x0, y0, x1, y1 = mask_to_xyxy(mask)
    assert np.all((written >= [x0 + 0.5, y0 + 0.5]) & (written <= [x1 - 0.5, y1 - 0.5]))  # pixel centres in the box


@PROPERTY
@given(any_mask.filter(lambda m: m.any()), st.data())
def test_pose_row_text_parses_back_to_the_box_and_tip(mask, data):
    h, w = mask.shape
    tip = data.draw(st.none() | st.tuples(st.floats(0, w, exclude_max=True), st.floats(0, h, exclude_max=True)))
    visible = data.draw(st.booleans())
    record = LabelRecord.from_mask(mask, tool="right", tip_xy=tip, visible=visible)
    class_id, box, tip_back, v = pose_row_to_box_tip(record_to_pose_row(record, class_id=1), (w, h))
    assert class_id == 1
    step = 10.0**-DECIMALS * max(w, h)  # one unit of the last written decimal, in pixels
    np.testing.assert_allclose(box, record.bbox_xyxy, atol=step)
    assert v == (0 if tip is None else 2 if visible else 1)
    if tip is None:
        assert tip_back is None
    else:
        np.testing.assert_allclose(tip_back, tip, atol=step)


def _item(left: np.ndarray, right: np.ndarray) -> ExportItem:
    labels = {
        tool: LabelRecord.from_mask(m, tool=tool, status=LabelStatus.ACCEPTED, label_id=k + 1)
        for k, (tool, m) in enumerate((("left", left), ("right", right)))
    }
    return ExportItem(frame_id=1, video_name="Suturing_B001", frame_index=0, source_index=0, split="train",
                      size_hw=left.shape, labels=labels)


@PROPERTY
@given(shape_masks(), st.data(), st.floats(0.5, 1.0))
def test_export_fidelity_is_an_independent_ultralytics_read_back(left, data, threshold):
    h, w = left.shape
    right = data.draw(arrays(np.bool_, (h, w)))  # specks and holes: the hard case for one polygon
    item = _item(left, right)
    text = item_to_label_text(item, filters=ExportFilters(), task="segment")
    rows = text.splitlines()
    scored = yolo_fidelity(item, text, task="segment")
    assert [s.tool for s in scored] == [r.tool for r in item.instances()] and len(rows) == len(scored)
    for row, score, record in zip(rows, scored, item.instances()):
        _cls, xy = seg_row_to_polygon(row, (w, h))
        assert score.iou == mask_iou(_ultralytics(xy, (h, w)), record.mask)
        assert 0.0 < score.iou <= 1.0
        if record.tool == "left" and n_parts(record.mask) == 1:
            assert score.iou == 1.0
    report = FidelityReport(measure="test", threshold=threshold, instances=scored)
    assert report.ok == all(s.iou >= threshold for s in scored)
    assert [b.iou for b in report.below()] == sorted(s.iou for s in scored if s.iou < threshold)
