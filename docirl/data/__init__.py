"""Datasets in D4RL's schema: real D4RL files, Minari datasets, or the built-in stand-in."""

from docirl.data.transitions import Normalizer, Transitions

__all__ = ["Transitions", "Normalizer"]
