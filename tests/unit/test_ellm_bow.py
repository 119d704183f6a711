"""ELLM-BoW: the cosine against hand values, BoW on a tiny table, and the real packaged table."""

import numpy as np
import pytest

from trainer.rewards.ellm_bow import GOALS, EllmBowReward, bag_of_words, cosine
from trainer.rewards.embeddings import (
    TokenEmbeddings,
    load_token_embeddings,
    split_words,
    wordpiece_ids,
)


def _tiny_table() -> TokenEmbeddings:
    tokens = ["[UNK]", "gold", "wall", "kill", "new", "##t", "the"]
    vectors = np.array([[9, 9], [1, 0], [0, 1], [1, 1], [2, 0], [0, 2], [5, 5]], dtype=np.float32)
    return TokenEmbeddings(vectors=vectors, vocab={t: i for i, t in enumerate(tokens)})


def test_cosine_on_hand_vectors() -> None:
    assert cosine(np.array([1.0, 0.0]), np.array([3.0, 0.0])) == pytest.approx(1.0)
    assert cosine(np.array([1.0, 0.0]), np.array([0.0, 2.0])) == pytest.approx(0.0)
    assert cosine(np.array([1.0, 1.0]), np.array([-1.0, -1.0])) == pytest.approx(-1.0)
    # (1,2).(3,1) = 5; |(1,2)| |(3,1)| = sqrt(5) sqrt(10)
    assert cosine(np.array([1.0, 2.0]), np.array([3.0, 1.0])) == pytest.approx(5 / np.sqrt(50))
    assert cosine(np.zeros(2), np.array([1.0, 0.0])) == 0.0


def test_bag_of_words_sums_words_and_averages_pieces() -> None:
    table = _tiny_table()
    # "newt" -> new + ##t, averaged to (1, 1), one word; "the" is a stop-word; "xyz" has no split.
    vector, n_words, n_pieced, n_skipped = bag_of_words("You kill THE newt, gold! xyz", table)
    np.testing.assert_allclose(vector, [1 + 1 + 1, 1 + 1 + 0])
    assert (n_words, n_pieced, n_skipped) == (4, 2, 1)
    vector, n_words, _, _ = bag_of_words("", table)
    assert n_words == 0 and not vector.any()


def test_split_words_and_wordpiece_follow_bert() -> None:
    assert split_words("You're hit! Élbereth_x 12") == ["you", "re", "hit", "elbereth", "x", "12"]
    vocab = _tiny_table().vocab
    assert wordpiece_ids("newt", vocab) == [vocab["new"], vocab["##t"]]
    assert wordpiece_ids("tnew", vocab) is None


def test_real_table_loads_from_the_package() -> None:
    table = load_token_embeddings()
    assert table.vectors.shape == (30522, 384)
    assert table.vectors.dtype == np.float32
    assert len(table.vocab) == 30522 and table.vocab["gold"] < 30522
    assert load_token_embeddings() is table


def test_gold_caption_scores_higher_for_the_gold_goal() -> None:
    r = EllmBowReward("gold")
    gold, wall = r.rewards(["You see here 12 gold pieces.", "It's a wall."])
    assert gold > wall


def test_rewards_shape_dtype_and_empty_caption() -> None:
    r = EllmBowReward()
    captions = ["", "You kill the newt!", "", "5 gold pieces.", "It is."]
    out = r.rewards(captions)
    assert out.dtype == np.float32 and out.shape == (5,)
    assert out[0] == 0.0 and out[2] == 0.0 and out[4] == 0.0  # "It is." has only stop-words
    assert np.all(np.abs(out) <= 1.0)
    np.testing.assert_array_equal(r.rewards(captions), out)  # from the cache, same values
    assert not r.wants_annotation("You kill the newt!")
    stats = r.stats()
    assert 0.0 <= stats["oni_bow_unknown_word_fraction"] <= 1.0
    assert stats["oni_bow_cache_size"] == 4.0


def test_unknown_goal_names_it_and_the_known_ones() -> None:
    with pytest.raises(ValueError, match="'descend'") as err:
        EllmBowReward("descend")
    for goal in GOALS:
        assert goal in str(err.value)


def test_cache_is_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("trainer.rewards.ellm_bow.CACHE_LIMIT", 2)
    r = EllmBowReward()
    first = r.rewards(["5 gold pieces.", "It's a wall.", "You kill the newt!"])
    assert r.stats()["oni_bow_cache_size"] == 1.0  # cleared when full, then refilled
    np.testing.assert_array_equal(r.rewards(["5 gold pieces."]), first[:1])
