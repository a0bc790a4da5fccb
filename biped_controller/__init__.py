"""Lower level: control law, plant simulation, bag tools, and the ``biped`` command line."""
