"""docirl: diffusion dynamics models, their uncertainties and TSR for model-based offline IRL.

Importing the package has no side effects: no seeding, no device probing, no argument parsing.
"""

__version__ = "0.1.0"
