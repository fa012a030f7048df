"""ocra_drake: optimization-based whole-body control as a library of Drake systems.

The successor of OCRA (Eljaik et al. 2018). Tasks and constraints are Drake
``LeafSystem`` objects that contribute terms to a quadratic program held by
a controller system; see ``ocra_drake.server`` for the one-call builder.
"""

__version__ = "0.1.0"
