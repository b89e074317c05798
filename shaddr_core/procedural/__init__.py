"""Procedural buildings: massing (footprint, storeys, roof form) kept apart from style (details,
materials), so any massing can be built in any style at any resolution (``build.build``)."""
