"""Attributes of a package imported on first use (PEP 562), for the two package facades."""

from importlib import import_module


def lazy_attributes(package: str, namespace: dict, lazy: dict, public):
    """``(__getattr__, __dir__)`` for ``package``: a name of ``lazy`` (name -> submodule) is
    imported from its submodule when first asked for and kept in ``namespace``."""

    def __getattr__(name):
        if name in lazy:
            value = getattr(import_module(f".{lazy[name]}", package), name)
            namespace[name] = value
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(set(namespace) | set(public))

    return __getattr__, __dir__
