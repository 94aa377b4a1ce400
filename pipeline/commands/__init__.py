"""One module per group of subcommands; each exposes ``register(subparsers)``.

A handler receives the parsed namespace and returns a dict (the JSON object for
``--json``) or raises ``ValueError`` for bad input (exit status 2, one line).
"""
