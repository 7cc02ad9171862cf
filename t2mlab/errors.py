"""The one exception type for a user's mistake.

A ``T2MLabError`` carries one sentence that names the problem and the fix. It is raised at
the boundary (a path, a caption, an array, a config key) so users never see a traceback
from deep inside numpy or torch; the command line prints its message and exits with 2.
It subclasses ``ValueError`` so ordinary ``except ValueError`` code keeps working.
"""


import sys


class T2MLabError(ValueError):
    """A user-facing error: bad path, bad text, bad array, bad config key or value."""


def one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A ``warnings.showwarning`` that prints ``warning: ...`` as one line on stderr (not
    Python's file:line + source form); the command line and the ablation workers use it."""
    print(f"warning: {message}", file=sys.stderr if file is None else file)
