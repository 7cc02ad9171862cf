"""The one exception type for a user's mistake, and how the library warns.

A ``T2MLabError`` carries one sentence that names the problem and the fix. It is raised at
the boundary (a path, a caption, an array, a config key) so users never see a traceback
from deep inside numpy or torch; the command line prints its message and exits with 2.
It subclasses ``ValueError`` so ordinary ``except ValueError`` code keeps working.
``warn`` issues the library's warnings against the user's own line (a notebook cell, a
script), not the library line that noticed the problem.
"""


import os
import sys
import warnings
from pathlib import Path

_PACKAGE = str(Path(__file__).resolve().parent) + os.sep


class T2MLabError(ValueError):
    """A user-facing error: bad path, bad text, bad array, bad config key or value."""


def one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A ``warnings.showwarning`` that prints ``warning: ...`` as one line on stderr (not
    Python's file:line + source form); the command line and the ablation workers use it."""
    print(f"warning: {message}", file=sys.stderr if file is None else file)


def _outside_package_level() -> int:
    """The ``stacklevel`` (for a ``warnings.warn`` called in ``warn``) of the frame that called the
    outermost t2mlab frame: the user's call, whatever chain of library calls led to the warning,
    including frames of other packages between them (``torch.no_grad``'s wrapper, contextlib)."""
    level, frame, best = 2, sys._getframe(2), 2  # 2: warn's caller, a library line
    while frame is not None:
        if str(Path(frame.f_code.co_filename).resolve()).startswith(_PACKAGE):
            best = level + 1
        frame, level = frame.f_back, level + 1
    return best


def warn(message: str, category: type[Warning] = UserWarning) -> None:
    """``warnings.warn`` attributed to the user's line: Python then shows the cell or script line
    that called t2mlab under the message, not a library source line."""
    warnings.warn(message, category, stacklevel=_outside_package_level())
