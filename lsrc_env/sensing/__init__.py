"""sensing stage of the LSRC pipeline (see docs/DESIGN.md)."""
