"""User-facing errors.

Every error a user can cause is a :class:`VineDesignError`. The command line prints its
message (no traceback) and exits with :attr:`VineDesignError.exit_code`.
"""

from __future__ import annotations

from dataclasses import dataclass


class VineDesignError(Exception):
    """Base class of every error meant for the user rather than the developer."""

    exit_code = 2


@dataclass(frozen=True)
class Problem:
    """One broken rule in a design: the key, the value it has, the rule and what would be valid."""

    key: str
    value: object
    rule: str
    valid: str

    def __str__(self) -> str:
        text = repr(self.value)
        if len(text) > 120:  # a huge value (a 1 MB string) is named, not echoed
            text = f"{text[:100]}... ({len(text):,} characters)"
        return f"{self.key} = {text}: {self.rule}; valid: {self.valid}"


class DesignError(VineDesignError):
    """A design file (or an override) breaks one or more rules. All problems are reported at once."""

    def __init__(self, problems: list[Problem], source: str | None = None):
        self.problems = list(problems)
        self.source = source
        where = f" in {source}" if source else ""
        lines = [f"invalid design{where} ({len(self.problems)} problem{'s' if len(self.problems) != 1 else ''}):"]
        lines += [f"  - {p}" for p in self.problems]
        super().__init__("\n".join(lines))


class GeometryError(VineDesignError):
    """The mesh kernel failed or produced an invalid solid; names the part and the step."""

    exit_code = 3

    def __init__(self, part: str, step: str, reason: str, hint: str | None = None, keys: tuple[str, ...] = ()):
        self.part, self.step, self.reason, self.hint, self.keys = part, step, reason, hint, tuple(keys)
        msg = f"geometry of part '{part}' failed at step '{step}': {reason}"
        if hint:
            msg += f" ({hint})"
        if keys:
            msg += "; the design keys that size this part: " + ", ".join(keys)
        super().__init__(msg)

    def with_keys(self, keys) -> "GeometryError":
        """The same error, naming the design keys that size the part."""
        return GeometryError(self.part, self.step, self.reason, self.hint, tuple(keys) or self.keys)


class InputError(VineDesignError):
    """A command-line argument or input file (other than a design) is unusable."""
