#!/usr/bin/env python3
"""Writes python/nsrl/detect.pyi: the type stub of nsrl.detect with every
detector's keyword options, their types and defaults, taken from the
installed package's registry (``nsrl detect --list``). tests/test_stubs.py
checks that the committed stub is what this writes.

Run from the repository root after installing the package:
    python python/tools/gen_stubs.py
"""

from __future__ import annotations

import inspect
import keyword
import sys
import textwrap
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "nsrl" / "detect.pyi"

HEADER = '''"""Type stub of nsrl.detect (written by python/tools/gen_stubs.py from the
detector registry: do not edit by hand)."""

from typing import Any, ClassVar, Dict, List, NamedTuple, Optional

import numpy as np
import numpy.typing as npt

from . import _nsrl

__all__ = __ALL__

class Alarm(NamedTuple):
    """One alarm of :meth:`Detector.alarms`, as a line of ``nsrl detect``."""

    t: int
    episode: Optional[int]
    p_value: Optional[float]
    score: Optional[float]
    extent: Optional[float]

def list_detectors() -> List[Dict[str, Any]]:
    """Every detector as ``nsrl detect --list`` shows it."""

class Detector(_nsrl.Detector):
    """Any detector by its command-line id: ``Detector("cusum", h=5)``."""

    def __new__(cls, id: str, seed: int = 0, **options: Any) -> "Detector": ...
    def alarms(self, x: npt.ArrayLike) -> List[Alarm]:
        """Runs the detector over ``x`` and returns every alarm."""
    @property
    def options(self) -> Dict[str, Any]:
        """The options given (defaults not included)."""
    @property
    def defaults(self) -> Dict[str, Any]:
        """Every option of this detector with its default value."""

class _ById(Detector):
    ID: ClassVar[str]
    def __new__(cls, seed: int = 0, **options: Any) -> "_ById": ...
'''

FOOTER = """
CLASSES: Dict[str, type]
"""


def _type(v: object) -> str:
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, int):
        return "int"
    if isinstance(v, float):
        return "float"
    if isinstance(v, str):
        return "str"
    if v is None:
        return "Optional[float]"
    return "Any"


def render() -> str:
    import nsrl.detect as D

    names = "".join(f'    "{n}",\n' for n in D.__all__)
    out = [HEADER.replace("__all__ = __ALL__", f"__all__ = [\n{names}]")]
    defaults = {d["id"]: d["defaults"] for d in D.list_detectors()}
    for id_, cls in D.CLASSES.items():
        params = ", ".join(
            f"{k + '_' if keyword.iskeyword(k) else k}: {_type(v)} = {v!r}" for k, v in sorted(defaults[id_].items())
        )
        doc = textwrap.indent('"""' + inspect.cleandoc(cls.__doc__ or "") + '"""', "    ")
        out.append(f"\nclass {cls.__name__}(_ById):\n{doc}\n\n    ID: ClassVar[str]\n")
        out.append(f'    def __new__(cls, seed: int = 0, *, {params}) -> "{cls.__name__}": ...\n')
        if issubclass(cls, D._Transitions):
            out.append(
                "    def update_transitions(\n"
                "        self, s: npt.ArrayLike, a: npt.ArrayLike, s_next: npt.ArrayLike, episode: Optional[int] = None\n"
                "    ) -> bool:\n"
                '        """Feeds one episode\'s transitions; returns whether a change is declared."""\n'
                "    def run_transitions(\n"
                "        self, episode: npt.ArrayLike, s: npt.ArrayLike, a: npt.ArrayLike, s_next: npt.ArrayLike\n"
                "    ) -> npt.NDArray[np.int64]:\n"
                '        """Feeds many episodes\' transitions; returns the alarms\' episode labels."""\n'
            )
    out.append(FOOTER)
    return "".join(out)


if __name__ == "__main__":
    text = render()
    if "--check" in sys.argv:
        sys.exit(0 if OUT.read_text() == text else 1)
    OUT.write_text(text)
    print(f"wrote {OUT}")
