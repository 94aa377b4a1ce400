"""One module per group of subcommands; each exposes ``register(subparsers)``.

A handler receives the parsed namespace and returns a dict (the JSON object for
``--json``) or raises ``ValueError`` for bad input (exit status 2, one line).
"""

import argparse as _argparse
import math as _math


def finite_float(text: str) -> float:
    """argparse type: a finite float (NaN and inf are refused with the value named)."""
    try:
        value = float(text)
    except ValueError:
        raise _argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not _math.isfinite(value):
        raise _argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer ≥ 1 (the value named when it is not)."""
    try:
        value = int(text)
    except ValueError:
        raise _argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise _argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


#: how a table shows a value that is missing (None or NaN): a word, never a sign or a
#: number a neighbouring column could run into ("-" before a χ² read as a negative χ²)
MISSING = "none"


def non_negative_int(text: str) -> int:
    """argparse type: an integer ≥ 0 (a random seed; the value named when it is not)."""
    try:
        value = int(text)
    except ValueError:
        raise _argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise _argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return value


def format_value(v, spec: str = ".4g") -> str:
    """A table cell: :data:`MISSING` for None or NaN, 'inf'/'-inf' for infinities (an
    unbounded error bar), else format(v, spec)."""
    if v is None:
        return MISSING
    if isinstance(v, float):
        if _math.isnan(v):
            return MISSING
        return format(v, spec) if _math.isfinite(v) else ("inf" if v > 0 else "-inf")
    return str(v)


def split_list(flag: str, value, item=finite_float, unit: str = "", count=None, example: str = "") -> list:
    """The one parse of every list-valued option: ``'0,50,100'`` (or the tokens
    ``['0', '50,100']`` of the older space-separated form, or a list of values) → a list of
    ``item(token)``; ``count`` (an int or a tuple of allowed lengths) bounds how many;
    ``example`` is the value the error message shows (default: one of the right length).

    One-line ValueError naming the flag, the value and what is accepted (comma-separated
    values of the item's kind, in ``unit``), e.g. ``--forces '0,,5': expected comma-separated
    numbers in pN, e.g. 0,50,100``."""
    tokens = [value] if isinstance(value, str) else [str(v) for v in (value if value is not None else [])]
    text = ",".join(tokens)
    kind = "numbers" if item in (float, finite_float) else ("integers" if item in (int, positive_int,
                                                                                   non_negative_int) else "values")
    accepted = f"comma-separated {kind}{(' in ' + unit) if unit else ''}"
    example = example or _example(item, count)
    items = [t.strip() for tok in tokens for t in tok.split(",")]
    if not items or any(t == "" for t in items):
        raise ValueError(f"{flag} {text!r}: an empty value; expected {accepted}, e.g. {example}")
    values = []
    for t in items:
        try:
            values.append(item(t))
        except (ValueError, TypeError, _argparse.ArgumentTypeError) as exc:
            raise ValueError(f"{flag} {text!r}: {t!r} is not accepted ({exc}); expected {accepted}, "
                             f"e.g. {example}") from None
    if count is not None:
        allowed = (count,) if isinstance(count, int) else tuple(count)
        if len(values) not in allowed:
            n = " or ".join(str(a) for a in allowed)
            raise ValueError(f"{flag} {text!r}: expected {n} {accepted}, got {len(values)}, "
                             f"e.g. {example}")
    return values


def _example(item, count) -> str:
    n = count if isinstance(count, int) else (min(count) if count else 3)
    if item in (int, positive_int, non_negative_int):
        return ",".join(str(i + 1) for i in range(n))
    return ",".join(f"{0.5 * (i + 1):g}" for i in range(n))


def join_list(values) -> str:
    """A list option's value as it is written on the command line (``0,50,100``); a string
    is returned as it is."""
    if isinstance(values, str) or values is None:
        return values
    return ",".join(f"{v:g}" if isinstance(v, float) else str(v) for v in values)


class CommaList(_argparse.Action):
    """argparse action of every list-valued option: comma-separated values
    (``--forces 0,50,100``), parsed by :func:`split_list` into a list of ``item`` values.
    The older space-separated form (``--axes 1 0.25 1``) is still read. ``count`` bounds
    the number of values, ``unit`` names their unit and ``example`` a good value in errors;
    ``repeatable=True`` extends
    the list when the flag is given again. A bad value is a usage error: one line, exit 2."""

    def __init__(self, option_strings, dest, item=finite_float, count=None, unit="", repeatable=False,
                 example="", nargs=None, **kwargs):
        self.item, self.count, self.unit, self.repeatable = item, count, unit, repeatable
        self.example = example
        super().__init__(option_strings, dest, nargs="+", **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        flag = option_string or self.dest
        try:
            parsed = split_list(flag, values, self.item, self.unit, self.count, self.example)
        except ValueError as exc:   # argparse names the flag: the message starts at the value
            raise _argparse.ArgumentError(self, str(exc)[len(flag) + 1:]) from None
        previous = getattr(namespace, self.dest, None)
        if self.repeatable and isinstance(previous, list):
            parsed = previous + parsed
        setattr(namespace, self.dest, parsed)


__all__ = ["finite_float", "positive_int", "non_negative_int", "format_value", "MISSING",
           "split_list", "join_list", "CommaList"]
