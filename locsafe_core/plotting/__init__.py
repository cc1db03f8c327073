"""Plotting helpers, so notebook cells stay about the idea, not matplotlib."""
