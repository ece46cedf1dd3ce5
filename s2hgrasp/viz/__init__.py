"""Headless pictures (PNG) and self-contained HTML viewers."""
