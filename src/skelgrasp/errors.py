"""The one exception type for unusable input: its message names the problem in plain words."""


class InputError(ValueError):
    """Input that cannot be processed: wrong shape or unit, missing file, bad intrinsics, ...

    The command line turns it into one line on stderr and exit status 2.
    """
