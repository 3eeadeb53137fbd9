"""The exception of a bad scenario (kept in its own module so that the extension can raise it)."""

from __future__ import annotations


class ScenarioError(ValueError):
    """A scenario that cannot be read or built: a missing file, malformed TOML, a bad override, a
    field outside the schema or a value outside its domain.

    ``str(e)`` is the text the ``dynshape`` command prints after ``error:`` (origin, field, what is
    wrong, and the fix on a second line). The parts are attributes:

    - ``origin``: the file path or ``built-in `name```;
    - ``field``: the dotted path of the field (``""`` when the error is not about one field);
    - ``problem``: what is wrong;
    - ``fix``: what would fix it (``""`` when there is nothing to say).
    """

    def __init__(self, text: str, origin: str = "", field: str = "", problem: str = "", fix: str = "") -> None:
        super().__init__(text)
        self.origin = origin
        self.field = field
        self.problem = problem
        self.fix = fix

    def __reduce__(self):  # type: ignore[no-untyped-def]
        # Pickled with its parts (to another process: a Ray task's error reaches its caller whole).
        return (type(self), (str(self), self.origin, self.field, self.problem, self.fix))
