"""The client page: found where viser installs it, with a clear error when it is not there."""

from __future__ import annotations

from pathlib import Path

import pytest
import viser

from app.errors import ConfigError
from app.viewer import client_index_html


def test_installed_client_page_is_found() -> None:
    page = client_index_html()
    assert page.name == "index.html"
    head = page.read_text(encoding="utf-8")[:4000].lower()
    assert "<html" in head


def test_missing_client_page_is_explained(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake = tmp_path / "viser" / "__init__.py"
    fake.parent.mkdir()
    fake.touch()
    monkeypatch.setattr(viser, "__file__", str(fake))
    with pytest.raises(ConfigError, match=r"built browser client.*does not exist"):
        client_index_html()
