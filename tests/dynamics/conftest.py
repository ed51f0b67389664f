"""Puts this folder on the path so the DDM tests share ``ddm_helpers``."""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # pytest's import mode may not add it
