"""Command-line entry points: coordex-train, coordex-play, coordex-bench."""
