"""Replay: Rerun recordings and viewer, frame-by-frame inspection."""
