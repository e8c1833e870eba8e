"""USD authoring: the robot (and, later, the terrains) are written from their specs by ``python -m kleiyn_newton.assets``."""
