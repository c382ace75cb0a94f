"""Package exceptions.

Every error mu_opt raises for bad input or a failed computation is one of these. Each subclasses the builtin
a caller would naturally catch (``ValueError`` for bad input, ``RuntimeError`` for a failed computation,
``ImportError`` for a missing optional dependency), so ``except ValueError`` keeps working.
"""

__all__ = [
    "MuOptError",
    "DimensionError",
    "StructureError",
    "ModelError",
    "NotStabilizableError",
    "SolverError",
    "InfeasibleError",
    "FitError",
    "MissingDependencyError",
    "OptionsError",
    "UnknownProblemError",
    "DesignFormatError",
    "DesignPathError",
    "MissingDesignError",
]


class MuOptError(Exception):
    """Base class of all mu_opt errors."""


class DimensionError(MuOptError, ValueError):
    """Channel counts or array shapes do not match (the message says expected vs found)."""


class StructureError(MuOptError, ValueError):
    """A block structure is malformed or does not match the matrix or plant it is used with."""


class ModelError(MuOptError, ValueError):
    """A model is unusable: non-finite data, improper, unstable where stability is required."""


class NotStabilizableError(ModelError):
    """No controller on the given channels can stabilize the plant (unstabilizable or undetectable)."""


class SolverError(MuOptError, RuntimeError):
    """A numerical solver failed and no certified result could be produced."""


class InfeasibleError(SolverError):
    """The problem posed has no solution (for example no controller reaches the requested gamma)."""


class FitError(MuOptError, RuntimeError):
    """A rational fit could not meet its own check (for example a cover that is not an upper bound)."""


class MissingDependencyError(MuOptError, ImportError):
    """An optional dependency is needed; the message names the pip extra that installs it."""


class OptionsError(MuOptError, ValueError, TypeError):
    """An option is unknown, out of range or of the wrong type (the message names the option and the value).

    Also a ``TypeError``, as Python raises for an unknown keyword argument.
    """


class UnknownProblemError(MuOptError, KeyError):
    """No problem of that name is registered (the message lists the closest names); also a ``KeyError``."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class DesignFormatError(MuOptError, ValueError):
    """A saved design folder is damaged, incomplete, of an unknown format or version, or inconsistent with itself
    (the message names the file and the field, what was expected and what was found)."""

    def __init__(self, message: str, file: str = "", field: str = ""):
        super().__init__(message)
        self.file = file
        self.field = field


class DesignPathError(DesignFormatError, OSError):
    """A design folder that cannot be used: empty path, an existing file, not writable (also an ``OSError``)."""


class MissingDesignError(DesignPathError, FileNotFoundError):
    """The design folder or one of its files does not exist (also a ``FileNotFoundError``)."""
