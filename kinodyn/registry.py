"""Registries of components found by name: built-ins, ``"package.module:Name"``, entry points.

A component kind (controllers, experiment kinds) keeps one :class:`Registry`. A name in a
config is looked up, in order, among

1. the registered names (the built-ins, and anything a user passed to :meth:`Registry.register`),
2. ``"package.module:Name"`` — the module is imported and ``Name`` taken from it (Gymnasium's
   and Hydra's convention for naming code in a config),
3. the entry points of the registry's group (``kinodyn.controllers``,
   ``kinodyn.experiment_kinds``), through which an installed package offers its components.

Whatever is found is passed through the registry's ``coerce`` function (which validates it and
turns it into the kind's spec), so a user's component is checked exactly as a built-in is.
"""

from __future__ import annotations

import importlib
import os
import re
import sys
from collections.abc import Callable, Iterator
from importlib import metadata
from typing import Any, Generic, TypeVar

from .errors import ConfigError

T = TypeVar("T")

#: ``package.module:Name`` (dotted module path, then an attribute path).
CODE_REFERENCE = re.compile(r"[A-Za-z_][\w.]*:[A-Za-z_][\w.]*")


def import_reference(reference: str) -> Any:
    """The object a ``"package.module:Name"`` string names. The working folder is searched
    too, after the installed packages (as ``python`` searches it for a script's imports: the
    ``kinodyn`` console script would not), so that a module beside the experiment file one runs
    from is found.

    Raises:
        ConfigError: the string is malformed, the module does not import, or has no such name.
    """
    if not CODE_REFERENCE.fullmatch(reference):
        raise ConfigError(f"{reference!r} is not of the form 'package.module:Name'")
    module_name, _, attr = reference.partition(":")
    here = os.getcwd()
    if here not in sys.path and "" not in sys.path:
        sys.path.append(here)
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(
            f"cannot import module {module_name!r} for {reference!r}: {exc} "
            "(is it installed, on PYTHONPATH, or in the folder you run from?)"
        ) from None
    except Exception as exc:  # the user's module failed while importing
        raise ConfigError(
            f"importing {module_name!r} for {reference!r} failed: {type(exc).__name__}: {exc}"
        ) from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ConfigError(f"module {module_name!r} has no attribute {attr!r}") from None
    return obj


class Registry(Generic[T]):
    """Components of one kind by name.

    Args:
        what: what the components are, for messages ("controller").
        group: the entry-point group installed packages register in.
        coerce: ``(name, obj) -> T``: validates what was found and returns its spec; raises
            :class:`~kinodyn.errors.ConfigError` with the reason when it does not qualify.

    The built-in components are registered by their package's ``__init__`` (``builtin=True``),
    so that a registry's module imports no component module.
    """

    def __init__(self, what: str, group: str, coerce: Callable[[str, Any], T]) -> None:
        self.what, self.group, self._coerce = what, group, coerce
        self._items: dict[str, T] = {}
        self._own: set[str] = set()  # registered by this process's code, not built in
        #: ``module:Name`` look-ups: name -> (the object found, its spec), reused while the
        #: module gives the same object
        self._references: dict[str, tuple[Any, T]] = {}

    def register(self, name: str, obj: Any, *, replace: bool = False, builtin: bool = False) -> T:
        """Register ``obj`` under ``name`` (validated by the registry's ``coerce``);
        ``builtin``: one of kinodyn's own, found again by every new process.

        Raises:
            ConfigError: the name is taken (unless ``replace``) or ``obj`` does not qualify.
        """
        if name in self._items and not replace:
            raise ConfigError(f"a {self.what} named {name!r} is already registered")
        spec = self._coerce(name, obj)
        self._items[name] = spec
        if not builtin:
            self._own.add(name)
        return spec

    def found_anew(self, name: str) -> bool:
        """Whether a new Python process finds the same component under ``name``: a built-in,
        a ``module:Name`` or an entry point, not one this process's code registered."""
        return name not in self._own

    def get(self, name: str) -> T:
        """The component called ``name`` (a registered name, ``module:Name``, an entry point).

        Raises:
            ConfigError: not found; the message lists the registered names.
        """
        if not isinstance(name, str):
            raise ConfigError(f"{self.what}: expected a name, received {name!r}")
        if name in self._items:
            return self._items[name]
        if ":" in name:
            # looked up each time (importlib answers from sys.modules): a module re-imported in
            # this process, edited in a notebook or another test's file of the same name, gives
            # its own component, not the first one found under that name
            obj = import_reference(name)
            seen = self._references.get(name)
            if seen is not None and seen[0] is obj:
                return seen[1]
            spec = self._coerce(name, obj)
            self._references[name] = (obj, spec)
            return spec
        for ep in _entry_points(self.group):
            if ep.name == name:
                try:
                    obj = ep.load()
                except Exception as exc:
                    raise ConfigError(
                        f"the {self.what} {name!r} of entry point {ep.value!r} failed to load: "
                        f"{type(exc).__name__}: {exc}"
                    ) from None
                spec = self._coerce(name, obj)
                self._items[name] = spec
                return spec
        raise ConfigError(
            f"unknown {self.what} {name!r}; known: {', '.join(self.names())} "
            "(or name your own as 'package.module:Name')"
        )

    def names(self) -> list[str]:
        """Registered names and installed entry points (not ``module:Name`` look-ups)."""
        names = [n for n in self._items if ":" not in n]
        names += [ep.name for ep in _entry_points(self.group) if ep.name not in self._items]
        return names

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self.names()


def _entry_points(group: str) -> list[Any]:
    try:
        return list(metadata.entry_points(group=group))
    except Exception:  # a broken installed distribution must not break kinodyn
        return []
