"""The shipped prompts, byte for byte, against the paper's listings (appendix "Prompts").

The listings are read from ``tests/fixtures/oni-paper-prompts.tex``, a verbatim copy of the
appendix (CI's clean clone has no ``shared/``); where ``shared/`` is present, the copy is checked
against the paper too. The only transformations allowed are the documented ones:

* the label and ranking listings are the authors' Python format strings (``{{``/``}}`` for a
  literal brace, ``{}`` for a caption slot); the shipped template is that string formatted with the
  named placeholders ``{caption}`` or ``{caption_1}``, ``{caption_2}`` (docs/prompts.md);
* the paper lists the ranking prompt for the default goal only; the combat and gold ranking
  prompts are it with the default goal string replaced by the goal's ELLM-BoW string
  (docs/prompts.md, "as the authors' code does").
"""

import re
import string

import pytest

from backend.settings import REPO_ROOT
from oni_core.prompts import shipped
from trainer.annotator.prompts import PromptSpec
from trainer.rewards.ellm_bow import GOALS

FIXTURE = REPO_ROOT / "tests" / "fixtures" / "oni-paper-prompts.tex"
PAPER = REPO_ROOT.parent / "shared" / "seed" / "oni-paper.tex"
PAPER_LINES = (1023, 1167)  # the fixture's source range, as its first line says

# (\subsubsection title, \textbf title) of each listing -> the shipped file it is.
LISTINGS = {
    ("", "System Prompt (used by all methods)"): "system",
    ("", r"Prompt for \oni-retrieval and \oni-classification"): "label_default",
    ("", r"Prompt for \oni-ranking"): "pair_default",
    (r"Prompt used for \texttt{ELLM-BoW}", "Default Goal"): "goal_default",
    (r"Prompt used for \texttt{ELLM-BoW}", "Combat Goal"): "goal_combat",
    (r"Prompt used for \texttt{ELLM-BoW}", "Gold Goal"): "goal_gold",
    (r"Prompt used for \oniretrieval", "Combat Goal"): "label_combat",
    (r"Prompt used for \oniretrieval", "Gold Goal"): "label_gold",
}
SLOTS = {"label": ("{caption}",), "pair": ("{caption_1}", "{caption_2}")}

# What LaTeX typesets for the escapes that may appear between escape characters.
_LATEX_ESCAPES = {
    r"\{": "{",
    r"\}": "}",
    r"\_": "_",
    r"\&": "&",
    r"\%": "%",
    r"\#": "#",
    r"\$": "$",
}
_BEGIN = re.compile(r"\\begin\{lstlisting\}(?:\[([^\]]*)\])?(.*)")
_TITLE = re.compile(r"\\(subsubsection|textbf)\{((?:[^{}]|\{[^{}]*\})*)\}")


def _escaped_text(latex: str) -> str:
    """The text typeset for a listing's escaped LaTeX; refuses anything beyond plain text."""
    escape = re.compile(r"\\[{}_&%#$]")
    if re.search(r"[\\{}$^_~%&#]", escape.sub("", latex)):
        raise ValueError(f"escaped LaTeX {latex!r} is more than plain text and escapes")
    return escape.sub(lambda m: _LATEX_ESCAPES[m.group()], latex)


def _listing_text(options: str, lines: list[str]) -> str:
    """What a listing typesets: its lines verbatim, escaped segments typeset as LaTeX."""
    body = "".join(line + "\n" for line in lines)
    settings = dict(opt.strip().split("=", 1) for opt in options.split(",") if opt.strip())
    if set(settings) - {"escapechar"}:
        raise ValueError(f"unhandled lstlisting options {options!r}")
    if "escapechar" not in settings:
        return body
    pieces = body.split(settings["escapechar"])
    if len(pieces) % 2 == 0:
        raise ValueError("unbalanced escape character in listing")
    return "".join(p if i % 2 == 0 else _escaped_text(p) for i, p in enumerate(pieces))


def extract_listings(tex: str) -> dict[tuple[str, str], str]:
    """Each lstlisting's text, keyed by the \\subsubsection and \\textbf titles before it."""
    listings: dict[tuple[str, str], str] = {}
    section = title = ""
    lines = tex.split("\n")
    i = 0
    while i < len(lines):
        begin = _BEGIN.search(lines[i])
        for kind, name in _TITLE.findall(lines[i][: begin.start()] if begin else lines[i]):
            if kind == "subsubsection":
                section, title = name, ""
            else:
                title = name
        if begin is None:
            i += 1
            continue
        if begin.group(2).strip():
            raise ValueError(f"text after \\begin{{lstlisting}} on line {i + 1}")
        end = lines.index(r"\end{lstlisting}", i + 1)  # ValueError if text precedes it
        if (section, title) in listings:
            raise ValueError(f"two listings under {(section, title)}")
        listings[(section, title)] = _listing_text(begin.group(1) or "", lines[i + 1 : end])
        i = end + 1
    return listings


@pytest.fixture(scope="module")
def paper() -> dict[str, str]:
    listings = extract_listings(FIXTURE.read_text())
    assert set(listings) == set(LISTINGS), "a listing was added to or dropped from the appendix"
    return {LISTINGS[key]: text for key, text in listings.items()}


def _format(listing: str, kind: str) -> str:
    """The authors' format string with our named placeholders in its caption slots."""
    fields = [f for _, f, _, _ in string.Formatter().parse(listing) if f is not None]
    assert fields == [""] * len(SLOTS[kind]), f"{kind} listing slots: {fields}"
    return listing.format(*SLOTS[kind])


def test_fixture_is_the_papers_appendix() -> None:
    if not PAPER.exists():
        pytest.skip(f"{PAPER} is not in this checkout")
    start, stop = PAPER_LINES
    copy = FIXTURE.read_text().split("\n", 1)[1]
    assert copy == "".join(PAPER.read_text().splitlines(keepends=True)[start - 1 : stop])


@pytest.mark.parametrize("name", ["system", "goal_default", "goal_combat", "goal_gold"])
def test_plain_prompts_are_the_listings(paper: dict[str, str], name: str) -> None:
    assert shipped(name) == paper[name]


@pytest.mark.parametrize("goal", ["default", "combat", "gold"])
def test_label_prompts_are_the_listings_with_a_named_slot(paper: dict[str, str], goal: str) -> None:
    assert shipped(f"label_{goal}") == _format(paper[f"label_{goal}"], "label")


def test_default_ranking_prompt_is_the_listing_with_named_slots(paper: dict[str, str]) -> None:
    assert shipped("pair_default") == _format(paper["pair_default"], "pair")


@pytest.mark.parametrize("goal", ["combat", "gold"])
def test_goal_ranking_prompts_swap_only_the_goal_string(paper: dict[str, str], goal: str) -> None:
    default_goal = paper["goal_default"].removesuffix("\n")
    ranking = _format(paper["pair_default"], "pair")
    assert ranking.count(default_goal) == 1
    expected = ranking.replace(default_goal, paper[f"goal_{goal}"].removesuffix("\n"))
    assert shipped(f"pair_{goal}") == expected


def test_ellm_bow_goal_strings_are_the_listings(paper: dict[str, str]) -> None:
    paper_goals = {g: paper[f"goal_{g}"].removesuffix("\n") for g in ("default", "combat", "gold")}
    assert paper_goals == GOALS


@pytest.mark.parametrize("goal", ["default", "combat", "gold"])
def test_rendered_label_prompt_is_what_the_authors_format_string_gives(
    paper: dict[str, str], goal: str
) -> None:
    # Braces and a placeholder-like word in game text: rendering must not treat them specially.
    caption = 'You read: "{caption} }{ {{}}".'
    messages = PromptSpec.shipped(goal, "label").messages(caption=caption)
    assert messages == [
        {"role": "system", "content": paper["system"]},
        {"role": "user", "content": paper[f"label_{goal}"].format(caption)},
    ]


def test_rendered_ranking_prompt_is_what_the_authors_format_string_gives(
    paper: dict[str, str],
) -> None:
    first, second = "You kill the newt!", 'It\'s a "{caption_2}".'
    messages = PromptSpec.shipped("default", "pair").messages(caption_1=first, caption_2=second)
    assert messages[1]["content"] == paper["pair_default"].format(first, second)


def test_extractor_typesets_escapes_and_refuses_what_it_cannot() -> None:
    tex = "\n".join(
        [
            r"\subsubsection{S}",
            r"\textbf{T} \begin{lstlisting}[escapechar=@]",
            r"a @\{b\_c\}@ {{d}}",
            r"\end{lstlisting}",
            r"\textbf{U}",
            r"\begin{lstlisting}",
            r"@x@ \textbf{y}",
            "",
            r"\end{lstlisting}",
        ]
    )
    assert extract_listings(tex) == {
        ("S", "T"): "a {b_c} {{d}}\n",
        ("S", "U"): "@x@ \\textbf{y}\n\n",
    }
    with pytest.raises(ValueError, match="more than plain text"):
        extract_listings(tex.replace(r"\_c", r"\textit{c}"))
    with pytest.raises(ValueError, match="unhandled lstlisting options"):
        extract_listings(tex.replace("[escapechar=@]", "[mathescape=true]"))
