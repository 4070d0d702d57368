"""User-facing errors: anything the user can fix by changing input.

The CLI prints these as one line and exits with status 2; everything else is a bug and keeps its traceback.
"""


class SpaceError(Exception):
    """Bad input: a broken file, an impossible parameter, an unknown name."""
