"""The one exception type for a user's mistake.

A ``T2MLabError`` carries one sentence that names the problem and the fix. It is raised at
the boundary (a path, a caption, an array, a config key) so users never see a traceback
from deep inside numpy or torch; the command line prints its message and exits with 2.
It subclasses ``ValueError`` so ordinary ``except ValueError`` code keeps working.
"""


class T2MLabError(ValueError):
    """A user-facing error: bad path, bad text, bad array, bad config key or value."""
