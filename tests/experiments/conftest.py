"""Puts this folder on the path so the run-comparison tests share ``run_compare``."""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # pytest's import mode may not add it
