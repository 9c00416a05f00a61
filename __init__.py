"""wheelplan: exact motion planning for wheeled mobile robots among obstacles.

Subpackages, each depending only on those before it: ``wheelplan.steering``
(exact obstacle-free motions), ``wheelplan.maps`` (maps and collision
checking), ``wheelplan.planner`` (planning among obstacles) and
``wheelplan.api`` (the command line and the HTTP service).
"""

__version__ = "0.1.0"
