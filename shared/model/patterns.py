"""The names of the coordination patterns, defined once (docs/patterns.md).

Everything that lists patterns derives from ``PATTERN_NAMES``: the message schema's
``PatternName``, the configuration's and the command line's choices, and the registries of the
pattern behaviours on the patterns side (``services/patterns/registry.py``) and on the leg side
(``services/legs/local/pattern_behaviours.py``), which check that they cover every name.
"""

from __future__ import annotations

from typing import Final, Literal

PATTERN_NAMES: Final = ("cpg", "cpg-local", "cruse")
PatternName = Literal["cpg", "cpg-local", "cruse"]
assert PatternName.__args__ == PATTERN_NAMES, "PatternName must list PATTERN_NAMES"  # type: ignore[attr-defined]
