"""Lazy public names for the packages of the toolchain (standard library only)."""

from importlib import import_module

__all__ = ["lazy_exports"]


def lazy_exports(namespace: dict, table: dict[str, str]):
    """A module-level ``__getattr__`` that imports ``table[name]`` on first use.

    Parameters
    ----------
    namespace : dict
        The package's ``globals()``; a loaded name is cached there.
    table : dict
        Public name -> absolute module name that defines it.
    """
    package = namespace["__name__"]

    def __getattr__(name):
        try:
            module = table[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(import_module(module), name)
        namespace[name] = value
        return value

    return __getattr__
