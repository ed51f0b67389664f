"""The experiment layer: what the notebooks call (IRL runs and their job grid, the tables, saving
figures and tables with their provenance)."""
