"""The motion-code taxonomy: parsing, components, validation, and the paper's verb table."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given
from hypothesis import strategies as st

import mcenv
from mcenv import InvalidMotionCode, MotionCode, codes_for, verbs_for
from mcenv.taxonomy import COMPONENT_TITLES, NUM_CLASSES

ALL = MotionCode.all()
codes = st.sampled_from(ALL)


def test_there_are_180_distinct_valid_codes():
    assert len(ALL) == 180 == len(set(ALL))
    assert NUM_CLASSES == (5, 2, 3, 3, 2)


@given(codes)
def test_parse_of_str_is_identity(code):
    assert MotionCode.parse(str(code)) == code
    assert MotionCode.parse(str(code).replace("-", "")) == code
    assert MotionCode.parse(list(code.bits)) == code


@given(codes)
def test_from_components_inverts_components(code):
    c = code.components
    assert MotionCode.from_components(*c) == code
    assert all(0 <= v < n for v, n in zip(c, NUM_CLASSES, strict=True))


def test_components_are_a_bijection_onto_the_grid():
    grid = set(itertools.product(*map(range, NUM_CLASSES)))
    assert {c.components for c in ALL} == grid


def test_hyphenated_form_and_examples():
    code = MotionCode.parse("101-0-01-01-0")
    assert str(code) == "101-0-01-01-0"
    assert code.bits == (1, 0, 1, 0, 0, 1, 0, 1, 0)
    assert code.components == (2, 0, 1, 1, 0)
    assert MotionCode.parse("101001010") == code
    assert hash(code) == hash(MotionCode.parse((1, 0, 1, 0, 0, 1, 0, 1, 0)))
    assert MotionCode.parse("000-0-00-00-0") < code


@given(codes, codes)
def test_hamming_counts_differing_bits(a, b):
    expected = sum(x != y for x, y in zip(a.bits, b.bits, strict=True))
    assert a.hamming(b) == expected == b.hamming(str(a))
    assert a.hamming(a) == 0


def _all_nine_bit_strings():
    return ["".join(p) for p in itertools.product("01", repeat=9)]


def test_every_invalid_nine_bit_string_is_rejected_naming_a_component():
    valid = {str(c).replace("-", "") for c in ALL}
    invalid = [s for s in _all_nine_bit_strings() if s not in valid]
    assert len(invalid) == 512 - 180 == 332
    names = tuple(COMPONENT_TITLES.values())
    for s in invalid:
        with pytest.raises(InvalidMotionCode) as info:
            MotionCode.parse(s)
        msg = str(info.value)
        assert any(msg.startswith(n + " '") for n in names), msg


@given(st.sampled_from(_all_nine_bit_strings()))
def test_parse_accepts_exactly_the_valid_strings(s):
    valid = {str(c).replace("-", "") for c in ALL}
    try:
        MotionCode.parse(s)
        assert s in valid
    except InvalidMotionCode:
        assert s not in valid


def test_messages_name_the_component_and_value():
    with pytest.raises(
        InvalidMotionCode, match=r"interaction '010': a non-contact code must be 000"
    ):
        MotionCode.parse("010-0-00-00-0")
    with pytest.raises(InvalidMotionCode, match=r"active prismatic '10'"):
        MotionCode.parse("101-0-10-00-0")
    with pytest.raises(InvalidMotionCode, match=r"active revolute '10'"):
        MotionCode.parse("101-0-00-10-0")
    with pytest.raises(ValueError, match="9 bits"):
        MotionCode.parse("1010")
    with pytest.raises(InvalidMotionCode, match="0 or 1"):
        MotionCode.parse("1a1-0-00-00-0")
    with pytest.raises(InvalidMotionCode, match="3-1-2-2-1"):
        MotionCode.parse("10-10-00-00-0")
    with pytest.raises(InvalidMotionCode, match="0 or 1"):
        MotionCode.parse([1, 0, 2, 0, 0, 0, 0, 0, 0])
    with pytest.raises(InvalidMotionCode, match="passive index 2"):
        MotionCode.from_components(0, 0, 0, 0, 2)


PAPER_TABLE = {
    "000-0-00-01-0": ["pour"],
    "000-0-01-00-0": ["sprinkle"],
    "100-0-00-01-0": ["rotate"],
    "100-0-01-00-1": ["switch", "press", "turn on"],
    "100-0-11-01-1": ["turn on", "switch"],
    "101-0-01-00-0": ["pull", "push", "move", "wipe", "spread"],
    "101-0-01-01-0": ["turn over", "flip"],
    "101-0-11-00-0": ["put", "take", "remove", "pick", "place"],
    "101-0-11-00-1": ["open", "close"],
    "101-1-00-01-0": ["shake"],
    "101-1-01-00-0": ["shake"],
    "101-1-11-01-1": ["shake", "wash", "move"],
    "110-0-11-01-0": ["dry", "shake"],
    "111-0-00-00-0": ["squeeze"],
    "111-0-01-00-0": ["dip", "insert", "pierce", "crack"],
    "111-0-01-00-1": ["peel", "break", "cut", "chop", "slice", "scrape"],
    "111-0-01-01-0": ["squeeze"],
    "111-0-01-01-1": ["dry"],
    "111-0-11-00-0": ["fold", "break", "spread", "squeeze"],
    "111-1-11-00-0": ["mix", "stir", "beat", "whisk"],
}


@pytest.mark.parametrize("code,verbs", sorted(PAPER_TABLE.items()))
def test_paper_table_maps_both_ways(code, verbs):
    c = MotionCode.parse(code)
    got = verbs_for(c)
    for v in verbs:
        assert v in got
        assert c in codes_for(v)
        assert c in codes_for(v.upper())


def test_table_has_20_rows_and_is_many_to_many():
    assert len(mcenv.VERB_TABLE) == 20
    assert len({row.code for row in mcenv.VERB_TABLE}) == 20
    assert len(codes_for("shake")) == 4
    assert len(codes_for("squeeze")) == 3
    assert codes_for("Turn-Over") == [MotionCode.parse("101-0-01-01-0")]
    assert codes_for("juggle") == []
    assert verbs_for("000-0-00-00-0") == []
