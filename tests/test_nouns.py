"""Noun vectors: every file kind, the GloVe default and its cache, encoding, noisy nouns."""

import os
from collections import Counter

import numpy as np
import pytest
from gensim.models import KeyedVectors

from predictor import nouns as nouns_module
from predictor.nouns import (
    NounEncoder,
    WordVectorsError,
    cache_dir,
    corrupt_nouns,
    load_word_vectors,
    noun_words,
    read_word_index,
)

WORDS = ["knife", "bread", "pan", "frying", "olive", "oil", "Board"]


@pytest.fixture
def tiny_kv():
    """Seven 4-d vectors: word i is 10*i + (0, 1, 2, 3), easy to average by hand."""
    kv = KeyedVectors(vector_size=4)
    kv.add_vectors(WORDS, np.array([[10 * i + j for j in range(4)] for i in range(7)], np.float32))
    return kv


def vec(word):
    i = WORDS.index(word)
    return np.array([10 * i + j for j in range(4)], np.float32)


def test_every_file_kind_loads_the_same_vectors(tmp_path, tiny_kv):
    tiny_kv.save_word2vec_format(str(tmp_path / "w.bin"), binary=True)
    tiny_kv.save_word2vec_format(str(tmp_path / "w.txt"), binary=False)
    tiny_kv.save(str(tmp_path / "w.kv"))
    with open(tmp_path / "glove.txt", "w") as f:  # GloVe text: no header line
        for word in WORDS:
            f.write(word + " " + " ".join(str(x) for x in vec(word)) + "\n")
    os.replace(tmp_path / "glove.txt", tmp_path / "glove.vec")
    for name in ("w.bin", "w.txt", "w.kv", "glove.vec"):
        kv = load_word_vectors(tmp_path / name)
        assert kv.index_to_key == WORDS, name
        assert np.array_equal(kv["oil"], vec("oil")), name
    for name in ("w.bin", "w.txt", "glove.vec"):
        assert load_word_vectors(tmp_path / name, limit=3).index_to_key == WORDS[:3], name


def test_bad_vector_files_name_the_path(tmp_path):
    with pytest.raises(WordVectorsError, match=r"nowhere\.bin: file not found"):
        load_word_vectors(tmp_path / "nowhere.bin")
    (tmp_path / "v.pdf").write_text("x")
    with pytest.raises(WordVectorsError, match=r"v\.pdf: unknown kind \.pdf"):
        load_word_vectors(tmp_path / "v.pdf")
    (tmp_path / "broken.bin").write_bytes(b"3 4\nknife \x00\x01")
    with pytest.raises(WordVectorsError, match=r"broken\.bin: unreadable"):
        load_word_vectors(tmp_path / "broken.bin")
    assert issubclass(WordVectorsError, ValueError)


def test_noun_words_split_epic_and_multiword_forms():
    assert noun_words("pan:frying") == ["pan", "frying"]
    assert noun_words("olive oil") == ["olive", "oil"]
    assert noun_words("olive_oil") == ["olive", "oil"]
    assert noun_words(" knife ") == ["knife"]


def test_encoder_averages_words_then_nouns_and_counts_oov(tiny_kv):
    enc = NounEncoder(tiny_kv)
    assert enc.dim == 4
    assert np.array_equal(enc.encode("knife"), vec("knife"))
    assert np.allclose(enc.encode("oil:olive"), (vec("oil") + vec("olive")) / 2)
    pan = (vec("pan") + vec("frying")) / 2
    both = enc.encode(["pan:frying", "bread"])
    assert both.dtype == np.float32 and np.allclose(both, (pan + vec("bread")) / 2)
    # An OOV word drops out of its noun; an all-OOV noun drops out of the clip.
    assert np.allclose(enc.encode(["knife:blunt", "spork"]), vec("knife"))
    assert np.array_equal(enc.encode(["spork", "zzz"]), np.zeros(4, np.float32))
    assert np.array_equal(enc.encode([]), np.zeros(4, np.float32))
    assert enc.oov_counts == Counter({"spork": 2, "blunt": 1, "zzz": 1})
    assert enc.report().startswith("4 of 11 noun words out of vocabulary (36.4%): spork (2)")


def test_encoder_case_fallback(tiny_kv):
    assert np.array_equal(NounEncoder(tiny_kv).encode("Knife"), vec("knife"))
    assert np.array_equal(NounEncoder(tiny_kv).encode("Board"), vec("Board"))
    strict = NounEncoder(tiny_kv, lowercase_fallback=False)
    assert not strict.encode("Knife").any() and strict.oov_counts["Knife"] == 1


def test_corrupt_nouns_replaces_exactly_that_fraction():
    clips = [["knife", "bread"], ["pan"], ["oil"], ["board"], ["cup"]] * 4
    vocab = ["knife", "bread", "pan", "oil", "board", "cup", "spoon"]
    out = corrupt_nouns(clips, 0.2, vocab, rng=3)
    changed = [i for i, (a, b) in enumerate(zip(clips, out, strict=True)) if a != b]
    assert len(changed) == 4
    for i in changed:
        assert len(out[i]) == len(clips[i])
        assert not set(out[i]) & set(clips[i]) and set(out[i]) <= set(vocab)
    assert clips[0] == ["knife", "bread"]  # the input is untouched
    assert out == corrupt_nouns(clips, 0.2, vocab, rng=3)
    assert corrupt_nouns(clips, 0.0, vocab, rng=0) == clips
    assert all(a != b for a, b in zip(clips, corrupt_nouns(clips, 1.0, rng=1), strict=True))
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        corrupt_nouns(clips, 1.5, vocab)
    with pytest.raises(ValueError, match="no other noun"):
        corrupt_nouns([["knife"]], 1.0, ["knife"])


def test_default_glove_is_converted_once_and_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("MCK_CACHE_DIR", str(tmp_path / "cache"))
    assert cache_dir() == tmp_path / "cache"
    kv = load_word_vectors()
    assert kv.vector_size == 50 and len(kv) == 400_000
    assert kv.index_to_key[:4] == ["the", ",", ".", "of"]
    assert kv.most_similar("knife", topn=1)[0][0] == "scissors"
    enc = NounEncoder(kv)
    assert np.allclose(enc.encode("oil:olive"), (kv["oil"] + kv["olive"]) / 2)
    folder = tmp_path / "cache" / "glove-6B-50d"
    assert sorted(p.name for p in folder.iterdir()) == [
        "glove-6B-50d.kv",
        "glove-6B-50d.kv.vectors.npy",
    ]
    assert [p.name for p in (tmp_path / "cache").iterdir()] == ["glove-6B-50d"]

    def no_conversion():
        raise AssertionError("converted again")

    monkeypatch.setattr(nouns_module, "glove_from_wheel", no_conversion)
    assert load_word_vectors()["knife"].tolist() == kv["knife"].tolist()


def test_word_index_reads_the_wheels_parquet(tmp_path, monkeypatch):
    index = nouns_module.glove_source_dir() / "glove_6B_index.parquet"
    words = read_word_index(index)
    assert len(words) == 400_000 and words[:3] == ["the", ",", "."]
    with pytest.raises(KeyError, match=r"no column 'word'"):
        read_word_index(index, "word")
    (tmp_path / "glove_6B_index.parquet").write_bytes(b"not parquet at all")
    np.save(tmp_path / "glove_6B_50d_emb.npy", np.zeros((2, 50), np.float32))
    monkeypatch.setattr(nouns_module, "glove_source_dir", lambda: tmp_path)
    with pytest.raises(WordVectorsError, match="glove_6B_index.parquet"):
        nouns_module.glove_from_wheel()
