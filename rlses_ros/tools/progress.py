"""The progress line of the commands that start nodes (``rlses run``, ``rlses replay``)."""

import sys
import time

__all__ = ['ProgressLine', 'error_line']


class ProgressLine:
    """
    The progress line on stderr: overwritten in place on a terminal, else one line a while.

    Not a terminal (a log file, a pipe): a new line when the text changes its kind (waiting
    / stepping) or every :data:`LOG_PERIOD` s, so a log holds no carriage returns.
    """

    LOG_PERIOD = 5.0

    def __init__(self, enabled, stream=None):
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())
        self.width = 0
        self.last_kind, self.last_time = None, -1e9

    def show(self, text, final=False):
        """Show ``text`` (``final``: the last line of the run)."""
        if not self.enabled:
            return
        if self.tty:
            self.stream.write('\r' + text.ljust(self.width) + ('\n' if final else ''))
            self.width = 0 if final else len(text)
        else:
            kind = text.split(' ', 1)[0]
            now = time.monotonic()
            if final or kind != self.last_kind or now - self.last_time >= self.LOG_PERIOD:
                self.stream.write(text + '\n')
                self.last_kind, self.last_time = kind, now
        self.stream.flush()


def error_line(log_path):
    """
    Return the line of a node's log that says why it failed ('' without a log).

    The last line that names an error (``[executable] error: ...`` of a bad parameter, the
    exception line after a traceback), else the last line of the log.
    """
    try:
        with open(log_path, encoding='utf-8', errors='replace') as f:
            lines = [line.strip() for line in f if line.strip()]
    except (OSError, TypeError):
        return ''
    for line in reversed(lines):
        if 'error' in line.lower() or 'exception' in line.lower():
            return line
    return lines[-1] if lines else ''
