"""A lighter frame lookup for MyHDL's elaboration (imported before MyHDL is used).

MyHDL names every block and generator after its caller, which it finds with
``inspect.stack()`` (and ``inspect.getouterframes``). Those build a record of every
frame on the stack with its source lines, and for each one scan ``sys.modules`` for
the module that holds it, so an elaboration costs more the deeper the stack and the
more modules are loaded. Under a test runner (60 frames deep, thousands of modules)
that made the MyHDL elaboration of the default design about twice as slow as in a
script, and slower still in a long-lived worker.

MyHDL reads only the frame and the function name of those records. This module
gives MyHDL's own modules an ``inspect`` whose ``stack`` and ``getouterframes``
return just that: the same records, without source lines (``code_context`` None).
Nothing outside MyHDL sees a change, and :func:`install` is idempotent.

It also makes the converted HDL the same bytes in every process. An ``always_comb``
block's sensitivity list is built by iterating the set of signal names it reads, and
a set of strings iterates in an order Python's hash randomisation changes from process
to process: three exports of one config gave three orders of the same list (the HDL
means the same, the text did not). The names are iterated in sorted order instead.
"""

from __future__ import annotations

import inspect
import sys
import types


def _records(frame: types.FrameType | None) -> list[inspect.FrameInfo]:
    out = []
    while frame is not None:
        out.append(inspect.FrameInfo(frame, frame.f_code.co_filename, frame.f_lineno,
                                     frame.f_code.co_name, None, None))
        frame = frame.f_back
    return out


def stack(context: int = 1) -> list[inspect.FrameInfo]:
    """``inspect.stack()`` without the source lines: record 0 is the caller's frame."""
    return _records(sys._getframe(1))


def getouterframes(frame: types.FrameType, context: int = 1) -> list[inspect.FrameInfo]:
    """``inspect.getouterframes(frame)`` without the source lines."""
    return _records(frame)


class _Inspect(types.ModuleType):
    """``inspect`` with the two light lookups above; every other name is inspect's."""

    stack = staticmethod(stack)
    getouterframes = staticmethod(getouterframes)

    def __getattr__(self, name: str):
        return getattr(inspect, name)


_LIGHT = _Inspect("inspect")
# the MyHDL modules that look up their callers (myhdl 0.11)
_USERS = ("myhdl._block", "myhdl._instance", "myhdl._misc", "myhdl._hdlclass")


class _SortedNames(set):
    """A set of signal names that iterates in sorted order (the same in every process)."""

    def __iter__(self):
        return iter(sorted(set.__iter__(self)))


def _sorted_inputs() -> None:
    """Make MyHDL's signal-name visitor collect its inputs in a :class:`_SortedNames`."""
    try:
        from myhdl._visitors import _SigNameVisitor
    except ImportError:  # pragma: no cover - another MyHDL: its own order stands
        return
    if getattr(_SigNameVisitor, "_pumactl_sorted", False):
        return
    original = _SigNameVisitor.__init__

    def __init__(self, symdict):
        original(self, symdict)
        self.inputs = _SortedNames(self.inputs)

    _SigNameVisitor.__init__ = __init__
    _SigNameVisitor._pumactl_sorted = True


def install() -> None:
    """Give MyHDL's modules the light ``inspect``, and sorted sensitivity lists (imports
    MyHDL)."""
    import importlib

    for name in _USERS:
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        if getattr(module, "inspect", None) is inspect:
            module.inspect = _LIGHT
    _sorted_inputs()


install()  # importing this module is what installs it (see the modules that use MyHDL)
