"""Small helpers of the shape-file parsers (mesh files, polygon files)."""


def is_number(s: str) -> bool:
    """Whether ``float(s)`` parses."""
    try:
        float(s)
    except ValueError:
        return False
    return True
