"""Chapter 3 (Preliminaries): one module per notebook section.

- :mod:`.loop`: the agent-environment loop (Fig 3.1).
"""
