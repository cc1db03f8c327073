"""Planning over what the robot itself knows: :mod:`.search_memory` (a mapless search, Section 4.2.1's history made explicit)."""
