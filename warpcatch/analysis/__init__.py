"""Host-side analyses of the set-up (no learning): what the robot could do at best.

This package sits on :mod:`warpcatch.tasks` (it reads the reaching task's pure numpy
helpers: the closed-form flight, the key-point median) and below the commands; nothing in
``sim`` or ``tasks`` imports it.
"""
