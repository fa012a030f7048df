"""How the tasks are combined: one module per strategy, each selectable by its name.

``wocra`` (weighted, :mod:`.weighted`), ``hocra`` (strict hierarchy,
:mod:`.hierarchy`) and ``ghc`` (generalized hierarchy, :mod:`.ghc`) are built
in; a module that defines a :class:`~.base.Strategy` subclass decorated with
:func:`~.base.register_strategy` adds one.
"""

# Registered in this order, the order strategy_names() lists them.
from ocra_drake.controllers.strategies import weighted  # isort: skip
from ocra_drake.controllers.strategies import hierarchy  # isort: skip
from ocra_drake.controllers.strategies import ghc  # isort: skip
from ocra_drake.controllers.strategies.base import (
    Strategy,
    StrategySetup,
    StrategySolution,
    register_strategy,
    strategy_class,
    strategy_names,
)
from ocra_drake.registry import DEFAULT_STRATEGY

__all__ = [
    "DEFAULT_STRATEGY",
    "Strategy",
    "StrategySetup",
    "StrategySolution",
    "ghc",
    "hierarchy",
    "register_strategy",
    "strategy_class",
    "strategy_names",
    "weighted",
]
