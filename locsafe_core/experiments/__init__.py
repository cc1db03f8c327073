"""Per chapter: named experiments (env + agent + budgets) and the producers of
each registry figure and table. Notebooks call these; they hold no algorithm."""
