"""Placeholder; see README "Layout"."""
