"""The whole JIGSAWS Suturing set in one store: a scale store builder and the scaling table.

- :mod:`bench.scale.pool`: a few real synthetic frames (scene ``jigsaws``) rendered once, with
  their ground-truth tool masks, tips, kinematics and depth, reused for every stored frame;
- :mod:`bench.scale.builder`: N videos x ~1,800 frames through the project's own write paths
  (``insert_video``, ``apply_proposals``, ``run_sample``, ``assign_videos``, ``save_label``,
  the depth cache), cached by builder version;
- :mod:`bench.scale.ops`: the measured operations (ingest, propose, sample, assign, progress,
  dashboard, queue, next frame, save, export, evaluate) with their peak memory;
- :mod:`bench.scale.pg`: a private PostgreSQL server kept in the bench cache;
- ``bench/bench_scale.py``: sizes x engines, the fitted growth exponents, the table.
"""
