"""ssmr_bag on random, truncated and bit-flipped MCAP files (Hypothesis; see props.py).

Every command (info, report, export, recover) exits 0 (the damage was harmless: a flipped
bit in a message's payload, say) or 1 with one line naming what is wrong, never a
traceback, never the catch-all "error: <exception>" line; and ``recover`` never writes a
message that was not in the original: each recovered message is one of the original's,
on its topic, with its type, time stamps, sequence number and bytes.
"""

from __future__ import annotations

import contextlib
import io
import shutil
import tempfile
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from mcap.reader import make_reader
from test_bag import _msgs, write_ours

from ssmr_bag import cli as bagcli
from ssmr_study.experiment import load_params, simulate

from conftest import ROOT
from props import examples

MAGIC = b"\x89MCAP0\r\n"


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    """A small bag of a real run, in 2 KiB chunks (many chunks, as a long recording has)."""
    ctrl, sim = load_params([str(ROOT / "config" / "paper_gamma8.yaml")])
    res = simulate(ctrl, sim, 0.2, 250.0)
    path = write_ours(tmp_path_factory.mktemp("orig") / "run", _msgs(res), chunk_size=2048)
    mcap = next(path.glob("*.mcap"))
    return path, mcap.read_bytes(), messages(mcap)


def messages(mcap: Path) -> Counter:
    """(topic, type, log time, publish time, sequence, bytes) of every message, strictly read."""
    out: Counter = Counter()
    with open(mcap, "rb") as f:
        for schema, channel, m in make_reader(f, validate_crcs=True).iter_messages():
            out[(channel.topic, schema.name, m.log_time, m.publish_time, m.sequence,
                 bytes(m.data))] += 1
    return out


#: How a file is damaged, as a short description (so that a failure prints small):
#: ("cut", at), ("flip", [(at, bit), ...]), ("splice", from, to, at), ("junk", bytes),
#: ("junk_magic", bytes); positions are fractions of the file's length.
fraction = st.floats(0.0, 1.0, exclude_max=True)
damages = st.one_of(
    st.tuples(st.just("cut"), fraction),
    st.tuples(st.just("flip"), st.lists(st.tuples(fraction, st.integers(0, 7)), min_size=1,
                                        max_size=4)),
    st.tuples(st.just("splice"), fraction, fraction, fraction),
    st.tuples(st.just("junk"), st.binary(max_size=300)),
    st.tuples(st.just("junk_magic"), st.binary(max_size=300)))


def damage(data: bytes, how) -> bytes:
    b = bytearray(data)
    n = len(b)
    kind = how[0]
    if kind == "cut":
        del b[int(how[1] * n):]
    elif kind == "flip":
        for at, bit in how[1]:
            b[int(at * n)] ^= 1 << bit
    elif kind == "splice":
        i, j = sorted((int(how[1] * n), int(how[2] * n)))
        k = int(how[3] * n)
        b[k:k] = b[i:j]
    elif kind == "junk":
        b = bytearray(how[1])
    else:
        b = bytearray(MAGIC + how[1])
    return bytes(b)


def run(*argv, out: io.StringIO | None = None) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out or io.StringIO()):
        code = bagcli.main([str(a) for a in argv])
    return code, err.getvalue()


def check_outcome(code: int, err: str) -> None:
    assert code in (0, 1), (code, err)
    assert "Traceback" not in err
    if code == 1:
        lines = [x for x in err.splitlines() if x.strip()]
        assert len(lines) == 1 and lines[0].startswith("ssmr_bag: "), err
        assert not lines[0].startswith("ssmr_bag: error: "), err  # the catch-all


@pytest.mark.slow
@examples(60)
@given(how=damages, as_dir=st.booleans())
def test_every_command_on_a_damaged_bag_exits_0_or_1_with_one_line(original, how, as_dir):
    path, raw, _ = original
    bad = damage(raw, how)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        target = tmp / "bag"
        target.mkdir()
        (target / "bag_0.mcap").write_bytes(bad)
        if as_dir:  # the bag's own metadata, only the MCAP file damaged
            shutil.copy(path / "metadata.yaml", target / "metadata.yaml")
            meta = (target / "metadata.yaml").read_text().replace("run_0.mcap", "bag_0.mcap")
            (target / "metadata.yaml").write_text(meta)
        else:
            target = target / "bag_0.mcap"
        for argv in (("info", target), ("report", target, "--json"),
                     ("export", target, "--topics", "odom", "-o", tmp / "csv"),
                     ("recover", target, "-o", tmp / "rec")):
            check_outcome(*run(*argv))


def _record(raw: bytes, opcode: int, nth: int = 0) -> tuple[int, int]:
    """(offset, length) of the ``nth`` record of ``opcode`` outside the chunks."""
    offset = 8  # after the magic: records of opcode (1 byte), length (uint64), body
    while True:
        length = int.from_bytes(raw[offset + 1:offset + 9], "little")
        if raw[offset] == opcode:
            if nth == 0:
                return offset, length
            nth -= 1
        offset += 9 + length


def _opcode_flip(raw: bytes) -> bytes:
    """The first MessageIndex record (opcode 0x07) turned into a Message record (0x05)."""
    offset, _ = _record(raw, 0x07)
    b = bytearray(raw)
    b[offset] ^= 0x02
    return bytes(b)


@examples(60)
@given(how=damages)
def test_recover_never_writes_a_message_that_was_not_in_the_original(original, how):
    _, raw, want = original
    check_recovered(damage(raw, how), want)


def test_recover_ignores_a_record_that_turned_into_a_message(original):
    """A flipped opcode outside any chunk (no CRC there) makes a message of the garbage."""
    _, raw, want = original
    check_recovered(_opcode_flip(raw), want)


def test_recover_leaves_out_a_topic_whose_type_was_lost(original):
    """The second chunk holds the third topic's schema, the third chunk its channel: with the
    second damaged, that topic's messages have no type any more."""
    _, raw, want = original
    offset, length = _record(raw, 0x06, 1)
    b = bytearray(raw)
    b[offset + 9 + length // 2] ^= 0x10
    out = check_recovered(bytes(b), want)
    assert "1 damaged chunk(s) left out" in out and "1 topic(s) left out" in out, out


def check_recovered(bad: bytes, want: Counter) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "bad.mcap"
        src.write_bytes(bad)
        out = io.StringIO()
        code, err = run("recover", src, "-o", Path(tmp) / "rec", out=out)
        check_outcome(code, err)
        if code == 0:
            got = messages(next((Path(tmp) / "rec").glob("*.mcap")))
            assert not got - want, sorted(got - want)[:3]
    return out.getvalue()


@example(b"")
@given(st.binary(max_size=64))
@examples(20)
def test_random_bytes_are_refused(blob):
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "x.mcap"
        f.write_bytes(blob)
        for argv in (("info", f), ("report", f), ("recover", f, "-o", Path(tmp) / "r")):
            code, err = run(*argv)
            check_outcome(code, err)
            assert code == 1
