"""Replay of finished runs in the page: ``taskspec gui --replay OUT_DIR``."""
