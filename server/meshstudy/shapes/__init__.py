"""Procedural models shipped with the package, so the demo study needs no files."""
