"""Subcommands of the ``slapsig`` command line, one module each."""
