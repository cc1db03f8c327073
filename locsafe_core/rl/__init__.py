"""Reinforcement-learning algorithms (thesis Chapter 3 and onwards)."""
