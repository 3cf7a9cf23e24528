"""Error types that map to the CLI's exit codes."""


class UserError(Exception):
    """Bad input from the user: the CLI prints `error: <msg>` and exits 2."""


class DriverError(UserError):
    """No usable GL context: names the missing system package."""
