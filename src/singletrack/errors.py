"""Errors that name the field, the value and what is allowed."""

from __future__ import annotations


class SingletrackError(Exception):
    """Base class: anything the user can fix by changing an input.

    Pickles with its message (``args``) and fields (``__dict__``) intact whatever a
    subclass's ``__init__`` takes, so an error raised in a worker process arrives
    in the main process as it was raised."""

    def __reduce__(self):
        return (_restore_error, (type(self), self.args, dict(self.__dict__)))


def _restore_error(cls: type[SingletrackError], args: tuple, state: dict) -> SingletrackError:
    exc = cls.__new__(cls)
    Exception.__init__(exc, *args)
    exc.__dict__.update(state)
    return exc


class ParameterError(SingletrackError, ValueError):
    """A vehicle file with problems; ``problems`` lists every one of them."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__(
            "; ".join(self.problems)
            if len(self.problems) == 1
            else f"{len(self.problems)} problems: " + "; ".join(self.problems)
        )


class ScenarioError(SingletrackError, ValueError):
    """A scenario file or scenario value that cannot be used."""


class InputError(SingletrackError, ValueError):
    """A cockpit input outside its range, NaN or infinite."""
