"""Plots and viewers. The core never imports this package."""
