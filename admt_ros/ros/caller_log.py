"""Our nodes' loggers: rclpy's without the stack inspection it does on every call.

rclpy's ``RcutilsLogger.log`` names the caller with ``inspect.getframeinfo``, which reads the
caller's source and, through ``inspect.getmodule``, resolves the path of every loaded module:
45-85 ms for a process's first line and 1.3-2.5 ms for each later one in a node that has
loaded numba (~770 modules; docs/graph.md, "Start-up"; the cost rai-opensource/synchros2#84
removes the same way). In a two-node start-up that is the plant's start-up line and the
controller's ``ready`` line, both on the handshake's path; at 1 kHz a warning written on the
step thread costs two or three late steps.

:class:`CallerLogger` passes the same logger name, severity, message, function, file and line
to the same rcutils call (console, /rosout and the log file get the same record), read from
the caller's frame. A call with rclpy's filter keywords (``throttle_duration_sec``, ``once``,
``skip_first``) goes to rclpy's logger unchanged, which then skips this file when it looks
for the caller. Everything else (``get_child``, ``set_level``, ...) is the rclpy logger's."""
from __future__ import annotations

import os
import sys

from rclpy.impl import rcutils_logger
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.logging import LoggingSeverity

# rclpy's own way to let a wrapper be skipped when it names the caller (its filters' path)
rcutils_logger._internal_callers.append(os.path.realpath(__file__))


class CallerLogger:
    __slots__ = ('_inner', 'name')

    def __init__(self, inner):
        self._inner = inner
        self.name = inner.name

    def __getattr__(self, attr):
        return getattr(self._inner, attr)

    def _emit(self, severity, message, kwargs) -> bool:
        """Called by the public methods only: the caller is two frames out."""
        if kwargs:
            return self._inner.log(message, severity, **kwargs)
        if not _rclpy.rclpy_logging_logger_is_enabled_for(self.name, severity):
            return False
        frame = sys._getframe(2)
        code = frame.f_code
        _rclpy.rclpy_logging_rcutils_log(severity, self.name, str(message), code.co_name,
                                         os.path.abspath(code.co_filename), frame.f_lineno)
        return True

    def log(self, message, severity, **kwargs) -> bool:
        return self._emit(LoggingSeverity(severity), message, kwargs)

    def debug(self, message, **kwargs) -> bool:
        return self._emit(LoggingSeverity.DEBUG, message, kwargs)

    def info(self, message, **kwargs) -> bool:
        return self._emit(LoggingSeverity.INFO, message, kwargs)

    def warning(self, message, **kwargs) -> bool:
        return self._emit(LoggingSeverity.WARN, message, kwargs)

    warn = warning          # rclpy's deprecated spelling; the same frame depth

    def error(self, message, **kwargs) -> bool:
        return self._emit(LoggingSeverity.ERROR, message, kwargs)

    def fatal(self, message, **kwargs) -> bool:
        return self._emit(LoggingSeverity.FATAL, message, kwargs)


class CallerLogging:
    """Mixin for our rclpy nodes (a base before ``Node``): ``get_logger()`` is a
    :class:`CallerLogger` over the node's own logger."""

    def get_logger(self):
        logger = self.__dict__.get('_caller_logger')
        if logger is None:
            logger = self._caller_logger = CallerLogger(super().get_logger())
        return logger
