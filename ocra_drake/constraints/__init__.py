"""Constraints: one module per constraint or contact type (see :mod:`ocra_drake.registry`).

Every module of this package is imported here, and the public classes it
defines are available from this package, e.g.
``from ocra_drake.constraints import PointContact, PointContactConfig``.
"""

from ocra_drake._package import import_all

__all__ = import_all(__name__, __path__, globals())
