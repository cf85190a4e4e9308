"""Ingest: JIGSAWS layout or a folder of videos → frames, kinematics and metadata in the store."""

from labeltool.ingest.jigsaws import InputError
from labeltool.ingest.pipeline import IngestOptions, IngestSummary, ingest_path

__all__ = ["IngestOptions", "IngestSummary", "InputError", "ingest_path"]
