"""Tooltip rules on ground-truth masks: the default (front) beats the paper's corner rule."""

import numpy as np
import pytest

from labeltool.propose.tips import mask_to_tip_xy
from labeltool.synth import load_ground_truth

TRIALS = ("Suturing_B001", "Suturing_C001", "Suturing_D001")


def _errors(synth_dir, rule):
    out = {"left": [], "right": []}
    for trial in TRIALS:
        gt = load_ground_truth(synth_dir, trial)
        for f in range(0, gt.n_frames, 2):
            for ti, tool in enumerate(("left", "right")):
                mask = gt.mask(f, ti)
                if not gt.visible[f, ti] or mask.sum() < 50:
                    continue
                tip = mask_to_tip_xy(mask, tool, rule)
                out[tool].append(np.inf if tip is None else float(np.hypot(*(np.array(tip) - gt.tip_xy[f, ti]))))
    return out


def test_front_rule_beats_the_paper_rule_per_tool(synth_dir):
    front, paper = _errors(synth_dir, "front"), _errors(synth_dir, "paper")
    for tool in ("left", "right"):
        assert len(front[tool]) > 40
        f_med, p_med = np.median(front[tool]), np.median(paper[tool])
        f_p95, p_p95 = np.percentile(front[tool], 95), np.percentile(paper[tool], 95)
        print(f"{tool}: front median {f_med:.2f} p95 {f_p95:.2f} px; paper median {p_med:.2f} p95 {p_p95:.2f} px")
        assert f_med <= 3.0 and f_p95 <= 6.0, (tool, f_med, f_p95)
        assert f_med < p_med and f_p95 < p_p95, (tool, f_med, p_med)


def test_unknown_rule_names_the_choices():
    with pytest.raises(ValueError, match="unknown tip rule 'corner'; choose one of"):
        mask_to_tip_xy(np.ones((4, 4), bool), "left", "corner")
