"""Tasks: one module per task type (see :mod:`ocra_drake.registry`).

Every module of this package is imported here, and the public classes it
defines (its configuration, term and system) are available from this
package, e.g. ``from ocra_drake.tasks import ComTask, ComTaskConfig``.
"""

from ocra_drake._package import import_all

__all__ = import_all(__name__, __path__, globals())
