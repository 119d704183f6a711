"""The caption browser on both databases: search, filters, sorting, keyset pages, overrides."""

import base64

import pytest
from fastapi.testclient import TestClient

from tests.support.api import create_run_row, issue_token
from tests.support.caption_rows import add_captions, add_label, add_override, label_version


def _items(client: TestClient, **params: object) -> list[dict]:
    response = client.get("/api/captions", params={"limit": 500, **params})
    assert response.status_code == 200, response.text
    assert response.json()["next_cursor"] is None
    return response.json()["items"]


def _texts(client: TestClient, **params: object) -> list[str]:
    return [item["text"] for item in _items(client, **params)]


def _error_field(response) -> str:
    assert response.status_code == 422, response.text
    (error,) = response.json()["detail"]
    return error["loc"][-1]


SEARCHABLE = {
    "100% sure": 1,
    "1000 sure": 1,
    "a_b": 1,
    "axb": 1,
    "it's a trap": 1,
    "its a trap": 1,
    'say "hi"': 1,
    "say hi": 1,
    "back\\slash": 1,
    "backslash": 1,
    "You kill the newt!": 1,
    "<b>bold</b> & <script>alert('x')</script>": 1,
}


@pytest.mark.parametrize(
    ("q", "expected"),
    [
        ("0%", {"100% sure"}),
        ("a_b", {"a_b"}),
        ("'s a", {"it's a trap"}),
        ('"hi"', {'say "hi"'}),
        ("k\\s", {"back\\slash"}),
        ("NEWT", {"You kill the newt!"}),  # case-insensitive
        ("<script>", {"<b>bold</b> & <script>alert('x')</script>"}),
        ("%", {"100% sure"}),
        ("_", {"a_b"}),
        ("zzz", set()),
    ],
)
def test_search_is_a_literal_case_insensitive_substring(
    client: TestClient, q: str, expected: set[str]
) -> None:
    add_captions(client, SEARCHABLE)
    assert set(_texts(client, q=q)) == expected


def test_html_is_returned_verbatim(client: TestClient) -> None:
    html = "<b>bold</b> & <script>alert('x')</script>"
    ids = add_captions(client, {html: 3})
    (item,) = _items(client, q="script")
    assert item == {"id": ids[html], "text": html, "seen": 3, "labels": [], "override": None}
    assert client.get(f"/api/captions/{ids[html]}").json()["text"] == html


def test_sort_by_seen_breaks_ties_by_id_and_sort_by_text(client: TestClient) -> None:
    ids = add_captions(client, {"b": 5, "a": 9, "c": 5, "d": 0})
    assert [i["id"] for i in _items(client)] == [ids["a"], ids["c"], ids["b"], ids["d"]]
    assert _texts(client, sort="text") == ["a", "b", "c", "d"]


@pytest.mark.parametrize("sort", ["seen", "text"])
def test_cursor_pages_cover_every_caption_once(client: TestClient, sort: str) -> None:
    # Many ties in seen, so a page boundary falls inside a tie.
    ids = add_captions(client, {f"caption {i:02d}": i % 3 for i in range(23)})
    everything = [i["id"] for i in _items(client, sort=sort)]
    assert sorted(everything) == sorted(ids.values())

    paged: list[int] = []
    cursor = None
    for _ in range(10):
        params = {"sort": sort, "limit": 5, **({"cursor": cursor} if cursor else {})}
        page = client.get("/api/captions", params=params).json()
        paged += [item["id"] for item in page["items"]]
        cursor = page["next_cursor"]
        if cursor is None:
            break
    assert paged == everything  # same order, nothing twice, nothing missing
    assert len(page["items"]) == 3  # 23 = 4 * 5 + 3: the last page says there is no next one


def test_a_bad_cursor_is_a_422_naming_cursor(client: TestClient) -> None:
    add_captions(client, {"a": 1, "b": 2})
    seen_cursor = client.get("/api/captions", params={"limit": 1}).json()["next_cursor"]
    assert seen_cursor is not None
    forged = base64.urlsafe_b64encode(b'["seen","1; DROP TABLE captions",1]').decode()
    for params in (
        {"cursor": "not base64!"},
        {"cursor": base64.urlsafe_b64encode(b"{}").decode()},
        {"cursor": forged},
        {"cursor": seen_cursor, "sort": "text"},  # a cursor belongs to its sort
    ):
        assert _error_field(client.get("/api/captions", params=params)) == "cursor", params
    assert len(_items(client)) == 2  # the table is still there


@pytest.mark.parametrize(
    ("params", "field"),
    [
        ({"limit": 501}, "limit"),
        ({"limit": 0}, "limit"),
        ({"label": "maybe"}, "label"),
        ({"sort": "random"}, "sort"),
        ({"parse_status": "rejected"}, "parse_status"),
        ({"prompt_version_id": "x"}, "prompt_version_id"),
        ({"bogus": 1}, "bogus"),
    ],
)
def test_bad_query_is_a_422_naming_the_field(client: TestClient, params: dict, field: str) -> None:
    assert _error_field(client.get("/api/captions", params=params)) == field


def test_filters_compose(client: TestClient) -> None:
    v1 = label_version(client)
    v_combat = label_version(client, goal="combat")
    ids = add_captions(client, {"helpful": 4, "unhelpful": 3, "failed": 2, "fresh": 1, "soft": 5})
    add_label(client, ids["helpful"], v1, 1.0)
    add_label(client, ids["unhelpful"], v1, 0.0)
    add_label(client, ids["failed"], v1, None)
    add_label(client, ids["soft"], v1, 0.7, model="other-model")
    add_label(client, ids["fresh"], v_combat, 1.0)

    assert _texts(client, prompt_version_id=v1) == ["soft", "helpful", "unhelpful", "failed"]
    assert _texts(client, model="other-model") == ["soft"]
    assert _texts(client, model="Other-MODEL") == ["soft"]  # as a user types it
    assert _texts(client, label="helpful") == ["soft", "helpful", "fresh"]
    assert _texts(client, label="helpful", prompt_version_id=v1) == ["soft", "helpful"]
    assert _texts(client, label="helpful", prompt_version_id=v1, model="test-model") == ["helpful"]
    assert _texts(client, label="unhelpful") == ["unhelpful"]
    assert _texts(client, label="unlabelled", prompt_version_id=v1) == ["failed", "fresh"]
    assert _texts(client, label="unlabelled", prompt_version_id=v_combat) == [
        "soft", "helpful", "unhelpful", "failed"
    ]  # fmt: skip
    assert _texts(client, parse_status="parse_failure") == ["failed"]
    assert _texts(client, parse_status="ok", prompt_version_id=v_combat) == ["fresh"]
    assert _texts(client, q="HELP", label="unhelpful") == ["unhelpful"]

    # Items show the labels in the query's scope, the LLM's answer in full.
    (item,) = _items(client, q="failed", prompt_version_id=v1)
    (label,) = item["labels"]
    assert label["prompt_version_id"] == v1
    assert (label["value"], label["parse_status"], label["raw_response"]) == (
        None, "parse_failure", "no idea",
    )  # fmt: skip
    assert _items(client, q="failed", prompt_version_id=v_combat) == []


def test_run_filter_keeps_what_the_run_saw_or_labelled(client: TestClient) -> None:
    from backend.db.models import CaptionStat
    from backend.db.session import make_session_factory

    run_a, _ = create_run_row(client)
    run_b, _ = create_run_row(client)
    ids = add_captions(client, {"seen by a": 10, "labelled by a": 2, "only b": 7})
    with make_session_factory(client.app.state.engine)() as session:
        session.add(CaptionStat(run_id=run_a, caption_id=ids["seen by a"], count=10))
        session.add(CaptionStat(run_id=run_b, caption_id=ids["only b"], count=7))
        session.commit()
    add_label(client, ids["labelled by a"], label_version(client), 1.0, run_id=run_a)

    assert _texts(client, run_id=run_a) == ["seen by a", "labelled by a"]
    assert _texts(client, run_id=run_b) == ["only b"]
    assert _texts(client, run_id=run_a, label="unlabelled") == ["seen by a"]


def test_override_is_shown_beside_the_llm_label_and_used_by_the_label_filter(
    client: TestClient,
) -> None:
    v1 = label_version(client)
    ids = add_captions(client, {"You hear a door open.": 8, "never labelled": 1})
    caption_id = ids["You hear a door open."]
    add_label(client, caption_id, v1, 0.0)
    assert _texts(client, label="unhelpful") == ["You hear a door open."]

    admin = issue_token(client, "admin")
    body = {"caption_id": caption_id, "prompt_version_id": v1, "value": 1.0, "note": "doors!"}
    assert client.post("/api/overrides", json=body, headers=admin).status_code == 201

    (item,) = _items(client, q="door")
    assert item["labels"][0]["value"] == 0.0  # the LLM's answer stays
    override = item["override"]
    assert (override["value"], override["note"], override["author"]) == (
        1.0,
        "doors!",
        "test-admin",
    )
    assert _texts(client, label="helpful") == ["You hear a door open."]
    assert _texts(client, label="unhelpful") == []
    assert _texts(client, label="helpful", prompt_version_id=label_version(client, "gold")) == []

    # The newest override wins; one on a caption the LLM never labelled counts too.
    add_override(client, caption_id, v1, 0.2)
    add_override(client, ids["never labelled"], v1, 0.9)
    assert _texts(client, label="unhelpful") == ["You hear a door open."]
    assert _texts(client, label="helpful") == ["never labelled"]
    assert _texts(client, label="unlabelled", prompt_version_id=v1) == []
    assert client.get(f"/api/captions/{caption_id}").json()["override"]["value"] == 0.2


def test_get_one_caption(client: TestClient) -> None:
    v1, v_gold = label_version(client), label_version(client, "gold")
    ids = add_captions(client, {"You find a gold piece.": 4})
    caption_id = ids["You find a gold piece."]
    add_label(client, caption_id, v1, 0.0)
    add_label(client, caption_id, v_gold, 1.0)

    caption = client.get(f"/api/captions/{caption_id}").json()
    assert [(lab["prompt_version_id"], lab["value"]) for lab in caption["labels"]] == [
        (v1, 0.0), (v_gold, 1.0)
    ]  # fmt: skip
    scoped = client.get(f"/api/captions/{caption_id}", params={"prompt_version_id": v_gold})
    assert [lab["value"] for lab in scoped.json()["labels"]] == [1.0]
    assert client.get("/api/captions/999999").status_code == 404


# --- text search plans: the text index (FTS5 / pg_trgm) and the LIKE walk agree -------------

# How search_captions is made to take each plan (module constants, read at call time).
PLANS = {
    # LIKE alone, walking the sort index: the reference.
    "walk": {"MIN_INDEXED_CHARS": 10_000},
    # Candidates from the text index, then LIKE, filters and sort on them.
    "text index": {"DENSE_WINDOW": 0, "CANDIDATE_CAP": 10**9},
    # The dense-window check says walk (a page of 2 is within any window here).
    "dense walk": {"DENSE_WINDOW": 10**9},
    # The text index has more matches than the cap: walk after asking it.
    "over the cap": {"DENSE_WINDOW": 0, "CANDIDATE_CAP": 0},
}

SEARCH_SHAPES = {
    **SEARCHABLE,
    "NEWT soup": 2,
    "a newt-like thing": 3,
    "newtnewt": 1,
    "AND OR NOT near": 1,
    "a*b (paren) col:umn ^caret x - y": 1,
    "Über naïve café": 1,
    "    spaced   out  ": 1,
}
SEARCH_TERMS = [
    "newt", "NEWT", "ewt", "ne", "e", " ", "tnewt", '"hi"', 'say "', "0%", "%", "_", "a_b",
    "k\\s", "'s a", "a*b", "(paren)", "col:", "^caret", "x - y", "AND", "OR NOT", "NEAR",
    "über", "ÜBER", "naïve café", "   ", "zzz", "<script>", "newt!",
]  # fmt: skip


def _search_sequence(client: TestClient, **params: object) -> list[int]:
    """Every caption id of the search, page by page (2 a page), in order."""
    ids: list[int] = []
    cursor = None
    for _ in range(50):
        page = client.get(
            "/api/captions", params={"limit": 2, **params, **({"cursor": cursor} if cursor else {})}
        )
        assert page.status_code == 200, page.text
        ids += [item["id"] for item in page.json()["items"]]
        cursor = page.json()["next_cursor"]
        if cursor is None:
            return ids
    raise AssertionError("more pages than captions")


@pytest.mark.parametrize("sort", ["seen", "text"])
def test_every_search_plan_gives_the_same_pages(
    client: TestClient, monkeypatch: pytest.MonkeyPatch, sort: str
) -> None:
    from backend.services import captions

    v1 = label_version(client)
    ids = add_captions(client, SEARCH_SHAPES)
    for i, caption_id in enumerate(ids.values()):
        add_label(client, caption_id, v1, 1.0 if i % 2 else 0.0)
    text_of = {caption_id: text for text, caption_id in ids.items()}
    filters: list[dict[str, object]] = [{}, {"label": "helpful"}, {"label": "unlabelled"}]

    results: dict[str, dict[tuple[str, int], list[int]]] = {}
    for plan, constants in PLANS.items():
        with monkeypatch.context() as patch:
            for name, value in constants.items():
                patch.setattr(captions, name, value)
            results[plan] = {
                (q, n): _search_sequence(client, q=q, sort=sort, **extra)
                for q in SEARCH_TERMS
                for n, extra in enumerate(filters)
            }
    for plan, found in results.items():
        assert found == results["walk"], plan
    # And the reference is the literal substring (ASCII case folded on both databases).
    for q in SEARCH_TERMS:
        if q.isascii():
            expected = {i for i, text in text_of.items() if q.lower() in text.lower()}
            assert set(results["walk"][(q, 0)]) == expected, q
    assert len(results["walk"][("newt", 0)]) == 4


def test_the_text_index_follows_caption_updates_and_deletes(
    client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    from sqlalchemy import delete, update

    from backend.db.models import Caption
    from backend.db.session import make_session_factory
    from backend.services import captions

    for name, value in PLANS["text index"].items():
        monkeypatch.setattr(captions, name, value)
    ids = add_captions(client, {"You see a fountain.": 2, "You kill the jackal!": 1})
    with make_session_factory(client.app.state.engine)() as session:
        session.execute(
            update(Caption)
            .where(Caption.id == ids["You see a fountain."])
            .values(text="You see a sink.")
        )
        session.execute(delete(Caption).where(Caption.id == ids["You kill the jackal!"]))
        session.commit()
    add_captions(client, {"Another jackal.": 1})
    assert _texts(client, q="sink") == ["You see a sink."]
    assert _texts(client, q="fountain") == []
    assert _texts(client, q="jackal") == ["Another jackal."]


def test_captions_stored_before_the_search_migration_are_found(sqlite_url: str) -> None:
    """Migration 0005 fills the FTS5 table from the captions already stored."""
    from sqlalchemy import text

    from backend.db import migrate
    from backend.db.session import make_engine

    migrate.upgrade(sqlite_url, "0004")
    engine = make_engine(sqlite_url)
    try:
        with engine.begin() as conn:
            conn.execute(
                text("INSERT INTO captions (text, hash, seen) VALUES ('An old newt.', 'h1', 1)")
            )
        migrate.upgrade(sqlite_url)
        with engine.connect() as conn:
            match = "SELECT rowid FROM caption_search WHERE caption_search MATCH '\"NEWT\"'"
            assert conn.execute(text(match)).scalars().all() == [1]
    finally:
        engine.dispose()
