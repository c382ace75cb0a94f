"""Strict construction of the options dataclasses, and options given as plain dicts.

Every options class of mu_opt is decorated with ``options_class``: an unknown keyword, too many positional
arguments or a value its ``__post_init__`` cannot handle raise ``OptionsError`` naming the class, the key and
the closest valid names, instead of a raw ``TypeError`` from the generated ``__init__``. Public functions that
take ``options=`` call ``as_options`` (or ``cls.coerce``) once, so ``None``, an options object and a ``dict`` of
field values are all accepted and anything else fails with the same kind of message; functions that pass
``**keywords`` on check them with ``check_keywords``.
"""

from __future__ import annotations

import difflib
import functools
from collections.abc import Mapping
from dataclasses import fields

from .exceptions import MuOptError, OptionsError

__all__ = ["options_class", "as_options", "check_keywords", "unknown_name_message"]

_LISTED = 20
"""Most valid names an unknown-name message lists when none is close."""


def unknown_name_message(owner: str, kind: str, name, valid) -> str:
    """``"<owner> has no <kind> 'x'; did you mean 'y'?"``, or the list of valid names when none is close."""
    valid = sorted(valid)
    close = _closest(name, valid) if isinstance(name, str) else []
    if close:
        hint = "did you mean " + " or ".join(repr(c) for c in close) + "?"
    else:
        more = f", … ({len(valid)} in all)" if len(valid) > _LISTED else ""
        hint = "valid names: " + ", ".join(valid[:_LISTED]) + more
    return f"{owner} has no {kind} {name!r}; {hint}"


def _closest(name: str, valid: list[str]) -> list[str]:
    """Up to three valid names: those extending ``name`` (of three or more letters) first, then difflib's."""
    extending = [v for v in valid if v.startswith(name)] if len(name) >= 3 else []
    similar = difflib.get_close_matches(name, valid, n=3)
    return list(dict.fromkeys(extending + similar))[:3]


def check_keywords(owner: str, keywords, valid) -> None:
    """``OptionsError`` naming ``owner``, the first key of ``keywords`` not in ``valid`` and the closest names."""
    for key in keywords:
        if key not in valid:
            raise OptionsError(unknown_name_message(owner, "keyword", key, valid))


def _field_names(cls) -> tuple[str, ...]:
    return tuple(f.name for f in fields(cls) if f.init)


def _check_arguments(cls, names, args, kwargs) -> None:
    if len(args) > len(names):
        raise OptionsError(f"{cls.__name__} takes at most {len(names)} positional options, found {len(args)}")
    for key in kwargs:
        if key not in names:
            raise OptionsError(unknown_name_message(cls.__name__, "option", key, names))
    for key in names[:len(args)]:
        if key in kwargs:
            raise OptionsError(f"{cls.__name__} got option {key!r} both by position and by keyword")


def options_class(cls):
    """Class decorator (above ``@dataclass``): strict keywords, ``OptionsError`` for bad values, ``coerce``."""
    init = cls.__init__
    names = _field_names(cls)

    @functools.wraps(init)
    def __init__(self, *args, **kwargs):
        _check_arguments(cls, names, args, kwargs)
        try:
            init(self, *args, **kwargs)
        except MuOptError:
            raise
        except (TypeError, ValueError) as exc:
            raise OptionsError(f"{cls.__name__}: invalid option value ({exc})") from exc

    cls.__init__ = __init__
    cls.coerce = classmethod(_coerce)
    return cls


def _coerce(cls, value, defaults=None):
    """``cls.coerce(value)``: ``as_options(value, cls, defaults)``."""
    return as_options(value, cls, defaults)


def as_options(value, cls, defaults=None):
    """``value`` as a ``cls`` instance: ``None`` gives the defaults, a mapping its fields, an instance itself.

    Parameters
    ----------
    value : cls, mapping or None
    cls : type
        An ``options_class``.
    defaults : cls, optional
        What ``None`` means and what a mapping's missing fields take (default ``cls()``).

    Raises
    ------
    OptionsError
        ``value`` is of another type, or the mapping has an unknown key or a bad value.

    Examples
    --------
    >>> from mu_opt import HinfOptions
    >>> as_options({"method": "lmi"}, HinfOptions).method
    'lmi'
    >>> as_options({"metod": "lmi"}, HinfOptions)
    Traceback (most recent call last):
    ...
    mu_opt.exceptions.OptionsError: HinfOptions has no option 'metod'; did you mean 'method'?
    """
    if isinstance(value, cls):
        return value
    base = cls() if defaults is None else defaults
    if value is None:
        return base
    if isinstance(value, Mapping):
        bad = [key for key in value if not isinstance(key, str)]
        if bad:
            raise OptionsError(f"{cls.__name__} option names must be strings, found {bad[0]!r}")
        return cls(**{**_values(base, cls), **value})
    raise OptionsError(f"options must be a {cls.__name__}, a dict of its fields or None, found "
                       f"{type(value).__name__}")


def _values(options, cls) -> dict:
    return {name: getattr(options, name) for name in _field_names(cls)}
