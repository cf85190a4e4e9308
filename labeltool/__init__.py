"""labeltool: annotation and pseudo-label curation for monocular 3D surgical tooltip tracking."""

__version__ = "0.1.0"
