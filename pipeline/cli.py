"""The ``rbcshear`` command line.

Every subcommand prints a human-readable table by default and exactly one JSON
object on stdout with ``--json``. Bad input is reported in one line on stderr
naming the argument, with exit status 2 and no traceback; an unknown flag or a
misspelt subcommand is answered with the closest accepted one ("did you mean
--model?"). ``--debug``, anywhere on the line, shows an error's full traceback
instead. Every list-valued option takes comma-separated values (``--forces 0,50,100``).
"""
from __future__ import annotations

import argparse
import contextlib
import difflib
import importlib
import os
import re
import sys

from pipeline import __version__
from pipeline.commands import CommaList
from pipeline.commands.printing import print_json, print_table
from pipeline.progress import QUIET_ENV

# Subcommand groups, imported when the parser is built; each module keeps its
# heavy imports (numba kernels, meshes) inside its handlers so that `--help` is fast.
COMMAND_MODULES = (
    "pipeline.commands.factors",
    "pipeline.commands.reduced",
    "pipeline.commands.mesh",
    "pipeline.commands.flow",
    "pipeline.commands.demo",
    "pipeline.commands.searches",
    "pipeline.commands.tongues",
    "pipeline.commands.scenes",
    "pipeline.commands.calibration",
    "pipeline.commands.family",
    "pipeline.commands.barrier",
    "pipeline.commands.experiments",
    "pipeline.commands.inference",
)


#: the global flag that shows an error's traceback; read anywhere on the command line
DEBUG_FLAG = "--debug"


class _ListMetavarFormatter(argparse.HelpFormatter):
    """Shows a comma-separated list option as ``--forces F1,F2,...`` (its metavar once),
    not argparse's ``--forces F1,F2,... [F1,F2,... ...]`` of a space-separated list."""

    def _format_args(self, action, default_metavar):
        if isinstance(action, CommaList):
            return self._metavar_formatter(action, default_metavar)(1)[0]
        return super()._format_args(action, default_metavar)


def _with_list_metavars(formatter_class):
    if issubclass(formatter_class, _ListMetavarFormatter):
        return formatter_class
    return type(f"List{formatter_class.__name__}", (_ListMetavarFormatter, formatter_class), {})


_NUMBER = r"(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_NEGATIVE_VALUES = re.compile(rf"^-{_NUMBER}(?:,-?{_NUMBER})*$")


_ROLE = re.compile(r":(?:py:)?(?:func|mod|class|data|meth|attr|ref|doc|obj|exc|const):`~?([^`]+)`")


def plain_text(text: str) -> str:
    """Help text as a terminal shows it: reStructuredText roles (``:func:`x``` → x) and
    inline literals (double backticks) taken out; the module docstrings the subcommands
    use as descriptions are written for the API reference."""
    return _ROLE.sub(r"\1", text).replace("``", "")


def _looks_like_flag(token: str) -> bool:
    """A token argparse would read as an option: a dash and not a (negative) number."""
    return token.startswith("-") and len(token) > 1 and not (token[1].isdigit() or token[1] == ".")


class OneLineArgumentParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit status 2, and an unknown flag or
    subcommand is named with the closest accepted one ("did you mean --model?") before
    argparse reports anything else (a required flag a typo left out, for one)."""

    def __init__(self, *args, **kwargs):
        kwargs["formatter_class"] = _with_list_metavars(kwargs.get("formatter_class", argparse.HelpFormatter))
        super().__init__(*args, **kwargs)
        # a value, not a flag: -1, -0.5, -1e-3 and comma-separated lists of them (--forces -1,-2)
        self._negative_number_matcher = _NEGATIVE_VALUES

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")

    def format_help(self) -> str:
        return plain_text(super().format_help())

    def format_usage(self) -> str:
        return plain_text(super().format_usage())

    def parse_known_args(self, args=None, namespace=None):
        tokens = list(sys.argv[1:] if args is None else args)
        self._refuse_unknown(tokens)
        return super().parse_known_args(tokens, namespace)

    def _subcommands(self):
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                return action
        return None

    def _refuse_unknown(self, tokens) -> None:
        """One line naming the first unknown flag or subcommand among ``tokens`` (up to the
        subcommand, whose own parser checks the rest) with its closest match."""
        sub = self._subcommands()
        flags = sorted(self._option_string_actions)
        takes_value = {s for s, a in self._option_string_actions.items() if a.nargs != 0}
        skip = False
        for token in tokens:
            if token == "--":
                return
            if skip:            # the value of the flag before it
                skip = False
                if not _looks_like_flag(token):
                    continue
            if _looks_like_flag(token):
                name = token.split("=", 1)[0]
                if name in self._option_string_actions or \
                        (self.allow_abbrev and name.startswith("--") and any(f.startswith(name) for f in flags)):
                    full = name if name in self._option_string_actions else \
                        next(f for f in flags if f.startswith(name))
                    skip = "=" not in token and full in takes_value
                    continue
                close = difflib.get_close_matches(name, flags, n=1, cutoff=0.6)
                hint = f"; did you mean {close[0]}?" if close else f"; see {self.prog} --help"
                self.error(f"unrecognized argument {name}{hint}")
            elif sub is not None:
                if token not in sub.choices:
                    close = difflib.get_close_matches(token, list(sub.choices), n=1, cutoff=0.6)
                    hint = (f"did you mean {close[0]}?" if close else
                            f"choose from {', '.join(sub.choices)}")
                    self.error(f"unknown command {token!r}; {hint}")
                return          # the subcommand's parser checks its own flags


#: commands that compile no kernels: no compilation note is set up for them (numba unimported)
LIGHT_COMMANDS = ("factors", "scenes", "cache")


def build_parser() -> argparse.ArgumentParser:
    """The ``rbcshear`` argument parser with every subcommand registered (the command modules
    are imported, their heavy modules are not)."""
    parser = OneLineArgumentParser(
        prog="rbcshear",
        description="Red blood cells in shear flow: reduced model, membrane mesh, calibration.")
    parser.add_argument("--version", action="version", version=f"rbcshear {__version__}")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress bars (shown only on a terminal or in a notebook) and no progress "
                             "lines on stderr (scene k of n, stage k of n, compiling kernels)")
    parser.add_argument(DEBUG_FLAG, action="store_true",
                        help="show an error's full traceback instead of its one-line message "
                             "(accepted anywhere on the command line, before or after the subcommand)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND",
                                parser_class=OneLineArgumentParser)
    sub.required = True
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # a command group not built yet
                continue
            raise
        module.register(sub)
    return parser


def main(argv=None) -> int:
    """The ``rbcshear`` command: parse ``argv`` (default ``sys.argv[1:]``), run the subcommand,
    print its table or ``--json`` object; returns the exit status (0 done; 1 a run that could
    not answer or not finish; 2 bad input, one line on stderr; 130 interrupted)."""
    import os
    import warnings

    if not sys.warnoptions and not os.environ.get("RBCSHEAR_WARNINGS"):
        # numerical RuntimeWarnings (0/0 in a not-computed point, overflow in a probe) are
        # reported in the results as NaN and statuses; on stderr they only obscure the one
        # line that matters. RBCSHEAR_WARNINGS=1 (or python -W) shows them.
        warnings.filterwarnings("ignore", category=RuntimeWarning)
    try:
        return _main(argv)
    except BrokenPipeError:
        # the reader went away (`rbcshear ... | head`): quiet, as a Unix tool killed by SIGPIPE;
        # stdout is pointed at /dev/null so that the interpreter's final flush stays quiet too
        with contextlib.suppress(OSError, ValueError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return 141


def _main(argv) -> int:
    import os

    argv = list(sys.argv[1:] if argv is None else argv)
    # --debug is global and may follow the subcommand: taken out before the subcommand parses
    cut = argv.index("--") if "--" in argv else len(argv)
    debug = DEBUG_FLAG in argv[:cut]
    argv = [t for t in argv[:cut] if t != DEBUG_FLAG] + argv[cut:]
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:   # a usage error (one line written, 2), --help or --version (0)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    args.debug = debug
    if args.quiet:
        os.environ[QUIET_ENV] = "1"
    if args.command not in LIGHT_COMMANDS and not getattr(args, "dry_run", False):
        from pipeline.compile_note import watch_compilation  # lazy: it imports numba (≈ 0.4 s), which only computing commands need

        watch_compilation(args.command)     # one line before a cold compilation of the kernels
    try:
        result = args.handler(args)
    except BrokenPipeError:
        raise
    except Exception as exc:
        if debug:           # the full traceback, as Python prints it; exit status 1
            raise
        return _one_line(args, exc)
    except KeyboardInterrupt:
        sys.stderr.write(f"rbcshear {args.command}: interrupted\n")
        return 130
    return _finish(args, result)


def _one_line(args, exc) -> int:
    """The one-line report of an error a handler raised: exit status 2 for bad input
    (ValueError, OSError), 1 for a run that could not finish (RuntimeError); any other
    exception is re-raised (a bug: its traceback is wanted)."""
    message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    if isinstance(exc, (ValueError, OSError)):
        sys.stderr.write(f"rbcshear {args.command}: error: {message}\n")
        return 2
    if isinstance(exc, RuntimeError):
        # a run that could not finish (a sweep left incomplete, a key another run holds)
        sys.stderr.write(f"rbcshear {args.command}: failed: {message}\n")
        return 1
    raise exc


def _finish(args, result) -> int:
    if result is None:
        return 0
    status = result.pop("__exit_status__", 0) if isinstance(result, dict) else 0
    if getattr(args, "json", False):
        print_json(result)
    else:
        printer = getattr(args, "printer", None)
        (printer or print_table)(result)
    sys.stdout.flush()          # a closed pipe is met here, inside main, not at exit
    if status:
        reason = result.get("undetermined_reason") or "the run could not answer"
        sys.stderr.write(f"rbcshear {args.command}: undetermined: {reason}\n")
    return status


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["main", "build_parser", "OneLineArgumentParser", "COMMAND_MODULES", "DEBUG_FLAG", "plain_text"]
