"""Errors that are the user's mistake: printed as one line by the CLI, exit code 2."""


class UserError(Exception):
    """A mistake in the user's input (option, record, file)."""
