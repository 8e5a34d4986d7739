"""Typed errors of the tool.

Domain code raises these; the command line turns them into one-line messages and
exit statuses (see :mod:`chutecli.cli.main`).  Physics functions raise plain
``ValueError`` for arguments outside their range; the layer that maps a case file
onto physics converts those into :class:`CaseError` with the key path.
"""

from __future__ import annotations

from pathlib import Path


class ChuteError(Exception):
    """Base class of every error the tool reports to a user."""

    exit_code = 1


class CaseError(ChuteError):
    """A case file or recordings file is invalid.

    Parameters
    ----------
    file : path of the offending file
    key : dotted key path inside it (``hood.radius_m``, ``recordings[0].file``), or
        ``""`` for the whole file
    message : what was expected
    """

    exit_code = 2

    def __init__(self, file: str | Path, key: str, message: str):
        self.file = str(file)
        self.key = key
        self.message = message
        super().__init__(str(self))

    def __str__(self) -> str:
        where = f"{self.file}: {self.key}" if self.key else self.file
        return f"{where}: {self.message}"


class EngineError(ChuteError):
    """The DEM engine failed, or could not be found or started."""

    exit_code = 3


class RunError(EngineError):
    """A run folder (its manifest, dumps or tables) is damaged, incomplete or not a run.

    Exit status 3 like an engine failure: the folder is what a run left behind, and
    the remedy is the same (run it again, or analyse the right folder).

    Parameters
    ----------
    file : the offending file (or folder)
    message : what was found and what was expected
    line : 1-based line number inside ``file``, when one applies
    """

    def __init__(self, file: str | Path, message: str, line: int | None = None):
        self.file = str(file)
        self.line = line
        self.message = message
        super().__init__(str(self))

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}" if self.line is not None else self.file
        return f"{where}: {self.message}"


class OutputExistsError(ChuteError):
    """The output folder already holds results that a command would replace."""

    exit_code = 2


class OptionError(ChuteError):
    """A command-line option's value is invalid (exit status 2, like a bad case file).

    Parameters
    ----------
    option : the option as typed (``--effect``)
    message : what was expected and what was given
    """

    exit_code = 2

    def __init__(self, option: str, message: str):
        self.option = option
        self.message = message
        super().__init__(str(self))

    def __str__(self) -> str:
        return f"{self.option}: {self.message}"
