"""Output: result folders, CSV/JSON writers, terminal tables and PNG plots."""
