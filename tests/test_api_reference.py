"""docs/api.md is generated from the docstrings and must be current."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_api_reference_is_current():
    result = subprocess.run([sys.executable, str(ROOT / "docs" / "build_api.py"), "--check"], capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stderr


def test_the_api_reference_lists_every_public_name():
    import react_mpc

    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    for name in react_mpc.__all__:
        assert f"`{name}" in text or f"class `{name}" in text
