"""Fuzzing the rosbridge side: the link's reader and the message parsers on arbitrary input (hypothesis).
Whatever arrives, the reader keeps reading (a later good message still reaches its callback) and never
dies on a message; the parsers either parse or raise an ordinary error the reader's callback guard logs."""

from __future__ import annotations

import json
import string

import pytest
from fuzzing import fuzz_examples
from hypothesis import given, settings
from hypothesis import strategies as st

from gws.hal.fetch import messages
from gws.hal.fetch.transport import RosbridgeLink

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(string.printable, max_size=12),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(
        st.sampled_from(["op", "topic", "msg", "name", "position", "velocity", "effort", "status_list", "status",
                         "goal_id", "id", "text", "result", "level", "x"]), children, max_size=5),
    max_leaves=20)

raw_messages = st.one_of(
    json_values.map(json.dumps),
    st.fixed_dictionaries({"op": st.just("publish"), "topic": st.just("/joint_states"), "msg": json_values}).map(
        json.dumps),
    st.text(max_size=40),
    st.binary(max_size=40),
)

GOOD = json.dumps({"op": "publish", "topic": "/joint_states", "msg": {"name": ["a"], "position": [1.5]}})


class FakeSocket(list):
    def __exit__(self, *exc: object) -> None:
        pass


@pytest.mark.fuzz
@settings(max_examples=fuzz_examples(300), deadline=None, derandomize=True)
@given(st.lists(raw_messages, max_size=6))
def test_the_reader_survives_any_message_and_keeps_reading(raws: list) -> None:
    link = RosbridgeLink("ws://127.0.0.1:1")
    seen: list[dict] = []

    def on_joint_state(msg: dict) -> None:
        messages.parse_joint_state(msg)  # may raise on junk: the reader's guard logs it
        seen.append(msg)

    link.subscribe("/joint_states", "sensor_msgs/JointState", on_joint_state)
    ws = FakeSocket([*raws, GOOD])
    link._ws = ws
    link._read(ws)  # returns at the end of the stream; raises nothing
    assert seen and seen[-1] == {"name": ["a"], "position": [1.5]}
    assert link.lost.is_set()  # the stream ended: the link says it dropped


@pytest.mark.fuzz
@settings(max_examples=fuzz_examples(400), deadline=None, derandomize=True)
@given(json_values)
def test_the_parsers_return_their_types_or_raise_ordinary_errors(value: object) -> None:
    msg = value if isinstance(value, dict) else {"x": value}
    for parse in (messages.parse_joint_state, messages.parse_status_array, messages.parse_result):
        try:
            out = parse(msg)
        except (TypeError, ValueError, AttributeError, KeyError, IndexError, OverflowError):
            continue
        if parse is messages.parse_joint_state:
            assert all(isinstance(k, str) and isinstance(v, messages.JointSample) for k, v in out.items())
        elif parse is messages.parse_status_array:
            assert all(isinstance(v, messages.GoalState) for v in out.values())
        else:
            assert isinstance(out[1], messages.GoalState)
