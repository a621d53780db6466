"""The one exception type users see: a one-line message naming what is wrong."""


class CmrError(Exception):
    """Bad input or an impossible request; the CLI prints it as one line and exits non-zero."""
