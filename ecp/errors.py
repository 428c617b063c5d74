"""Error types shared by the whole project."""


class InputError(ValueError):
    """Bad input: the message names the input and the problem in one line.

    Command-line entry points catch it, print the message and exit with status 2.
    """
