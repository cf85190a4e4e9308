"""Stratified video sampling, frame selection and assignments (``labeltool sample`` / ``assign``).

Pure cores: :mod:`~labeltool.sample.strata` (difficulty signals, quantile bins, stratum keys),
:mod:`~labeltool.sample.allocate` (proportional allocation, picks, train/val split),
:mod:`~labeltool.sample.frames` (frames to annotate). Store I/O: :mod:`~labeltool.sample.service`
and :mod:`~labeltool.sample.assign`.
"""

from labeltool.sample.allocate import Candidate, allocate_seats, pick_videos, split_videos
from labeltool.sample.assign import AssignResult, assign_videos, lpt_assign, reassign_video
from labeltool.sample.frames import FramePick, pick_frames
from labeltool.sample.plan import SampleError, SampleOptions, SamplePlan
from labeltool.sample.service import plan_sample, run_sample, write_plan
from labeltool.sample.strata import Difficulty, ProposalSignal, quantile_bins, signals_to_difficulty

__all__ = [
    "AssignResult", "Candidate", "Difficulty", "FramePick", "ProposalSignal", "SampleError",
    "SampleOptions", "SamplePlan", "allocate_seats", "assign_videos", "lpt_assign", "pick_frames",
    "pick_videos", "plan_sample", "quantile_bins", "reassign_video", "run_sample",
    "signals_to_difficulty", "split_videos", "write_plan",
]
