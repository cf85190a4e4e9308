"""The difficult and occluded flags in exports: COCO and YOLO-pose keypoint visibility, the manifest."""

from __future__ import annotations

import json

from labeltool.curate import actions
from labeltool.curate.flags import set_difficult, set_occluded
from labeltool.curate.users import SessionUser
from labeltool.export import ExportOptions, export_dataset
from labeltool.export.yolo import pose_row_to_box_tip
from labeltool.store.users import get_user
from labeltool.store.videos import get_video

QUIET = ExportOptions(progress=False)
B = "Suturing_B001"


def _flag(store) -> tuple[int, int]:
    """Frame 10 of B001 difficult; the left tool of frame 11 occluded (and accepted again)."""
    lead = store.read(lambda s: get_user(s, "curator"))
    user = SessionUser(id=lead.id, name=lead.name, role=lead.role)
    vid = store.read(lambda s: get_video(s, B).id)
    set_difficult(store, user, vid, 10, actions.load_view(store, user, vid, 10).versions)
    left = actions.load_view(store, user, vid, 11).labels["left"]
    assert left.tip_xy is not None and not left.is_empty
    set_occluded(store, user, vid, 11, "left", left.version)
    actions.set_status(store, user, vid, 11, "left", left.version + 1, "accepted")
    return 10, 11


def test_coco_marks_difficult_images_and_occluded_tips_with_visibility_1(labelled_store, out_root):
    difficult, occluded = _flag(labelled_store)
    result = export_dataset(labelled_store, out_root / "coco", fmt="coco", options=QUIET)
    coco = json.loads((result.out / "annotations" / "instances_train.json").read_text())
    images = {(im["video"], im["frame_index"]): im for im in coco["images"]}
    assert images[(B, difficult)]["difficult"] is True
    assert sum(im["difficult"] for im in coco["images"]) == 1
    hidden_image = images[(B, occluded)]["id"]
    anns = {a["tool"]: a for a in coco["annotations"] if a["image_id"] == hidden_image}
    assert anns["left"]["occluded"] is True and anns["left"]["keypoints"][2] == 1 and anns["left"]["num_keypoints"] == 1
    if anns["right"]["keypoints"][2]:  # a visible tip of the other tool keeps v = 2
        assert anns["right"]["occluded"] is False and anns["right"]["keypoints"][2] == 2
    counts = result.manifest["counts"]
    assert result.manifest["difficult_frames"] == [f"train/{B}_{difficult:06d}"]
    assert counts["difficult_frames"] == 1 and counts["occluded_instances"] == 1 and counts["occluded_tools"] == 1


def test_yolo_pose_writes_visibility_1_for_an_occluded_tip(labelled_store, out_root):
    _difficult, occluded = _flag(labelled_store)
    result = export_dataset(labelled_store, out_root / "pose", fmt="yolo-pose", options=QUIET)
    rows = (result.out / "labels" / "train" / f"{B}_{occluded:06d}.txt").read_text().splitlines()
    parsed = [pose_row_to_box_tip(r, (640, 480)) for r in rows]
    left = [p for p in parsed if p[0] == 0]
    assert len(left) == 1 and left[0][3] == 1 and left[0][2] is not None  # tip kept, not visible
    visible = [p for p in parsed if p[0] == 1 and p[2] is not None]
    assert all(p[3] == 2 for p in visible)
    assert result.manifest["difficult_frames"] == [f"train/{B}_{_difficult:06d}"]
