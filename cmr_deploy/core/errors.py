"""The one exception type users see: a one-line message naming what is wrong."""


class CmrError(Exception):
    """Bad input or an impossible request; the CLI prints it as one line and exits non-zero."""


def one_line(exc: BaseException, limit: int = 300) -> str:
    """A library exception's message folded into one line (whitespace collapsed, truncated)."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."
