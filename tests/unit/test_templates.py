import pytest

from oni_core.templates import TemplateError, render, validate_template


def test_label_template_needs_caption() -> None:
    with pytest.raises(TemplateError, match=r"missing placeholder \{caption\}"):
        validate_template("Rate this message.", "label")


def test_unknown_placeholder_is_named() -> None:
    with pytest.raises(TemplateError, match=r"unknown placeholder \{captoin\}"):
        validate_template("Rate {captoin} and {caption}", "label")


def test_pair_template_needs_both_captions() -> None:
    with pytest.raises(TemplateError, match=r"missing placeholder \{caption_2\}"):
        validate_template('{"description_1": "{caption_1}"}', "pair")
    with pytest.raises(TemplateError, match=r"unknown placeholder \{caption\}"):
        validate_template("{caption} {caption_1} {caption_2}", "pair")


def test_literal_braces_are_text() -> None:
    # The paper's prompts wrap captions in JSON-like braces; those are not placeholders.
    validate_template('Please rate this message: {"{caption}"}', "label")
    assert render('{"{caption}"}', {"caption": "5 gold pieces."}) == '{"5 gold pieces."}'


def test_render_inserts_values_verbatim_without_rescanning() -> None:
    rendered = render(
        "1: {caption_1} 2: {caption_2}", {"caption_1": "{caption_2} %s {}", "caption_2": "b"}
    )
    assert rendered == "1: {caption_2} %s {} 2: b"


def test_render_without_value_fails() -> None:
    with pytest.raises(TemplateError, match=r"no value for placeholder \{caption\}"):
        render("x {caption}", {})
