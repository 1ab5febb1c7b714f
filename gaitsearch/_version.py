"""The version of gaitsearch (one place: the package, its metadata and provenance read it)."""
__version__ = "0.2.0"
