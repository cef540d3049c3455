"""Issue 13's plug-in rule: outside the fingertip modules (and YAML, tests and benchmarks), no code names a
fingertip type by its string; it asks the registry (drivers/fingertips/registry.py)."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
NAMES = re.compile(r"""["'](biotac_sp|wts_ft)["']""")


def test_only_the_fingertip_modules_name_a_fingertip_type() -> None:
    own = REPO / "drivers" / "fingertips"
    hits = [f"{path.relative_to(REPO)}:{number}: {line.strip()}"
            for top in ("app", "trees", "drivers")
            for path in sorted((REPO / top).rglob("*.py")) if own not in path.parents
            for number, line in enumerate(path.read_text().splitlines(), 1) if NAMES.search(line)]
    assert not hits, "\n".join(hits)
