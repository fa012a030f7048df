"""Imports every module of a package and re-exports the public names each defines."""

from __future__ import annotations

import importlib
import pkgutil


def import_all(package_name: str, path, namespace: dict) -> list[str]:
    """Imports each module of the package and puts into ``namespace`` the public
    classes and functions defined in it (not the names it imports).

    Returns:
        The exported names, sorted (the package's ``__all__``).
    """
    names = []
    for info in sorted(pkgutil.iter_modules(path), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{package_name}.{info.name}")
        for name, value in vars(module).items():
            if name.startswith("_") or getattr(value, "__module__", None) != module.__name__:
                continue
            if isinstance(value, type) or callable(value):
                namespace[name] = value
                names.append(name)
    return sorted(names)
