"""Repository tools run as ``python -m tools.<name>`` from the checkout (not installed)."""
