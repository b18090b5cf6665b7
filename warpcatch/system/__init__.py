"""The catching system's frozen modules working together (paper III): predictor, quality
network and policies over N worlds, without any trainer. :mod:`warpcatch.system.targets`
turns 100 Hz object pose histories into the target pose the reaching policy moves to."""
