"""Command-line analyses that reuse the scientific core in `app`."""
