"""What every step of the study needs: the study's context, the event log, and public texts."""

from __future__ import annotations

import hashlib
import random
from dataclasses import dataclass, field
from typing import Any, Protocol

from sqlalchemy import insert
from sqlalchemy.orm import Session

from app.core.game.params import GameParams
from app.db.direct import Direct
from app.db.models import Event, Participant, table_of
from app.db.session import is_read
from app.study.prepared import PreparedStudy
from app.study.responses import BrowserRequirements, StudyInfo
from app.study.study_file import StudyConfig
from app.study.webgl import SOFTWARE_RENDERER


class PageKinds(Protocol):
    """What the kernel asks of the study's page registry (`app.study.pages.registry`, built
        by `app.main.create_app`): a page kind's `PageType` by name, each kind's seconds, the
    kinds the exclusion rules read."""

    def __getitem__(self, kind: str, /) -> Any: ...

    def __contains__(self, kind: object, /) -> bool: ...

    @property
    def seconds(self) -> dict[str, float]: ...

    @property
    def rule_pages(self) -> frozenset[str]: ...


@dataclass(frozen=True)
class StudyContext:
    """What every request of the study needs: the config, the prepared robots, the study row.

    Attributes:
        config: the study file.
        prepared: robots, truths, sequences and recordings.
        study_id: the `studies` row.
        viewer_url: where the viser client page is served.
        recordings_url: the prefix recordings are served under.
        game: the collaboration game's parameters.
        rng: randomness for assignment and game seeds (a system RNG unless a test fixes it).
        registry: the page kinds (None until the app hands them: `kinds`).
    """

    config: StudyConfig
    prepared: PreparedStudy
    study_id: int
    viewer_url: str = "/viewer/index.html"
    recordings_url: str = "/recordings"
    game: GameParams = field(default_factory=GameParams)
    rng: random.Random = field(default_factory=random.SystemRandom)
    registry: PageKinds | None = None

    @property
    def pages(self) -> PageKinds:
        """The study's page kinds."""
        if self.registry is None:
            raise RuntimeError("no page registry: app.main.create_app hands the study its pages")
        return self.registry


def paragraphs(text: str) -> list[str]:
    """A config text as paragraphs (separated by blank lines, inner newlines joined)."""
    blocks = [" ".join(line.strip() for line in b.splitlines()) for b in text.strip().split("\n\n")]
    return [b.strip() for b in blocks if b.strip()]


def with_minutes(text: str, minutes: int) -> str:
    """A study text with `{minutes}` replaced by the advertised duration (`app.study.duration`)."""
    return text.replace("{minutes}", str(minutes))


def hash_token(token: str) -> str:
    """What is stored of a participant token."""
    return hashlib.sha256(token.encode()).hexdigest()


def log(
    session: Session,
    kind: str,
    *,
    study_id: int | None,
    participant: Participant | None = None,
    page_key: str | None = None,
    **data: Any,
) -> None:
    """Append one event to the log (written at once: a row the session need not track)."""
    row = {
        "study_id": study_id,
        "participant_id": participant.id if participant else None,
        "kind": kind,
        "page_key": page_key,
        "data": data,
    }
    if is_read(session):  # a pending row makes the read run again as a write
        session.add(Event(**row))
    else:
        # to the connection: an event is no reason to flush what the session holds pending
        _INSERT_EVENT.run(session, row)


_events = table_of(Event)
_INSERT_EVENT = Direct(insert(_events))
"""Built once: a statement built per call costs more than the insert itself."""


def browser_requirements(config: StudyConfig) -> BrowserRequirements:
    """What the browser check tests."""
    b = config.browser
    return BrowserRequirements(
        require_webgl=b.require_webgl,
        allow_phones=b.allow_phones,
        allow_software_rendering=b.allow_software_rendering,
        software_renderer_pattern=SOFTWARE_RENDERER.pattern,
        min_window_width=b.min_window_width,
        min_window_height=b.min_window_height,
    )


def study_info(config: StudyConfig, minutes: int) -> StudyInfo:
    """What anyone may read about the study before entering (`minutes`: the advertised
    duration, `app.study.duration`)."""
    t = config.texts

    def text(s: str) -> list[str]:
        return paragraphs(with_minutes(s, minutes))

    return StudyInfo(
        id=config.id,
        title=config.title,
        estimated_minutes=minutes,
        platform=config.recruitment.platform,
        welcome=text(t.welcome),
        preview=text(t.preview),
        already_taken=text(t.already_taken),
        closed=text(t.closed),
        browser=browser_requirements(config),
    )
