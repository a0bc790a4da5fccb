"""Bag safety: ``biped bag recover`` never deletes or overwrites an original and keeps every
chunk that passes its CRC; ``biped bag check`` reports without changing anything; replay
skips a corrupt chunk with a warning and refuses a malformed bag in one line (exit 2) before
any ROS node starts.

The bags are written here with BagWriter (std_msgs/String, three topics, small chunks) and
damaged one byte at a time. The oracles are independent of the code under test: the mcap
library's stream reader (CRCs on) for what each chunk of the original holds, and rosbags for
what a recovered bag holds.
"""
import os
import shutil
import sqlite3
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ros_env

TOPICS = ("/chatter", "/status", "/rare")
T0_NS = 1_700_000_000_000_000_000
N_TICKS = 1200                      # /chatter every tick (1 ms), /status every 5th, /rare 50th
CUSTOM = {"run": "test_recover", "operator": "nobody"}


def _cdr_string(text: str) -> bytes:
    """std_msgs/msg/String as CDR (little endian): encapsulation, length, bytes, NUL."""
    raw = text.encode() + b"\0"
    body = struct.pack("<I", len(raw)) + raw
    return b"\x00\x01\x00\x00" + body + b"\0" * (-len(body) % 4)


def _make_bag(folder: Path, compression: str) -> Path:
    from biped_controller.bags.writer import BagWriter, qos_dict

    w = BagWriter(folder, compression=compression, chunk_size=4096, custom_data=CUSTOM)
    ids = {t: w.add_topic(t, "std_msgs/msg/String", [qos_dict(depth=10)]) for t in TOPICS}
    for i in range(N_TICKS):
        for topic, every in zip(TOPICS, (1, 5, 50), strict=True):
            if i % every == 0:
                w.write(ids[topic], T0_NS + i * 1_000_000,
                        _cdr_string(f"{topic} {i} " + "x" * (i % 17)))
    w.close()
    return folder


def _original(mcap: Path):
    """The mcap library's view of a whole file: chunk indexes in file order, and each chunk's
    messages (topic, log time, data), CRCs validated."""
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    with open(mcap, "rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    topic = {cid: ch.topic for cid, ch in summary.channels.items()}
    per_chunk = []
    with open(mcap, "rb") as f:
        for rec in StreamReader(f, emit_chunks=True, validate_crcs=True).records:
            if isinstance(rec, Chunk):
                per_chunk.append([(topic[m.channel_id], m.log_time, m.data)
                                  for m in breakup_chunk(rec, validate_crc=True)
                                  if isinstance(m, Message)])
    index = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(index) == len(per_chunk) >= 10
    return {"summary": summary, "index": index, "chunks": per_chunk,
            "messages": [m for chunk in per_chunk for m in chunk]}


def _rosbags_messages(bag: Path):
    """Every message of a finished bag folder, read by rosbags: sorted (topic, time, data)."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        return sorted((c.topic, t, bytes(raw)) for c, t, raw in reader.messages())


def _snapshot(folder: Path) -> dict:
    """Every file under ``folder``: relative path -> bytes (what "nothing changed" compares)."""
    return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None
            for p in sorted(folder.rglob("*"))}


def _flip(path: Path, offset: int, mask: int = 0xFF) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= mask
    path.write_bytes(bytes(data))


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """One healthy bag per compression (zstd, none) and the oracle's view of it."""
    root = tmp_path_factory.mktemp("source")
    out = {}
    for compression in ("zstd", "none"):
        bag = _make_bag(root / f"src_{compression}", compression)
        out[compression] = {"bag": bag, "mcap": bag / f"src_{compression}_0.mcap",
                            **_original(bag / f"src_{compression}_0.mcap")}
    return out


def _copy(source, tmp_path: Path, name: str = "bag", compression: str = "zstd") -> Path:
    """A copy of the source bag as ``tmp_path/name`` (file renamed ``<name>_0.mcap``)."""
    src = source[compression]
    bag = tmp_path / name
    bag.mkdir()
    shutil.copyfile(src["mcap"], bag / f"{name}_0.mcap")
    meta = (src["bag"] / "metadata.yaml").read_text().replace(src["mcap"].name, f"{name}_0.mcap")
    (bag / "metadata.yaml").write_text(meta)
    return bag


def _truncated(source, tmp_path: Path, name: str = "cut") -> Path:
    """A killed recorder's bag: the file cut in the middle of a chunk, no metadata.yaml."""
    src = source["zstd"]
    ci = src["index"][len(src["index"]) // 2]
    bag = tmp_path / name
    bag.mkdir()
    (bag / f"{name}_0.mcap").write_bytes(
        src["mcap"].read_bytes()[:ci.chunk_start_offset + ci.chunk_length // 2])
    return bag


def _recover_main(argv, capsys):
    from biped_controller.bags.recover import main

    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


# ----------------------------------------------------------------------------- item 1
def test_recover_twice_keeps_the_original(source, tmp_path, capsys):
    """The second run used to overwrite <file>.damaged with the first run's output."""
    bag = _truncated(source, tmp_path)
    original = (bag / "cut_0.mcap").read_bytes()
    rc, out, err = _recover_main([bag], capsys)
    assert rc == 0 and "recovered" in out, err
    assert (bag / "cut_0.mcap.damaged").read_bytes() == original
    first = _snapshot(bag)
    rc, out, err = _recover_main([bag], capsys)
    assert rc == 0 and out.startswith("nothing to recover"), out + err
    assert _snapshot(bag) == first                       # the original is still there
    assert (bag / "cut_0.mcap.damaged").read_bytes() == original


@pytest.mark.parametrize("taken", ["cut_0.mcap.damaged", "metadata.yaml.damaged"])
def test_recover_refuses_when_a_damaged_name_is_taken(source, tmp_path, capsys, taken):
    bag = _truncated(source, tmp_path)
    (bag / "metadata.yaml").write_text("not: [rosbag2\n")      # a broken one, to be replaced
    (bag / taken).write_text("the user's own file\n")
    before = _snapshot(tmp_path)
    rc, out, err = _recover_main([bag], capsys)
    assert rc == 2 and out == "", out
    assert len(err.splitlines()) == 1 and taken in err and "exists" in err, err
    assert _snapshot(tmp_path) == before                 # nothing changed, nothing left over


def test_a_failed_recovery_changes_nothing_and_the_new_file_is_fsynced(source, tmp_path, capsys,
                                                                       monkeypatch):
    """The new file is written beside the bag, fsynced, then renamed in; a failure midway
    (here the disk fills up after 100 messages) leaves the bag as it was and nothing of ours
    behind (the old code left its ``.<bag>.recovering/`` folder)."""
    import errno

    from biped_controller.bags import writer as writer_module

    bag = _truncated(source, tmp_path)
    before = _snapshot(tmp_path)
    real_write = writer_module.BagWriter.write
    calls = []

    def failing_write(self, *args, **kwargs):
        calls.append(1)
        if len(calls) > 100:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(self, *args, **kwargs)
    monkeypatch.setattr(writer_module.BagWriter, "write", failing_write)
    rc, _out, err = _recover_main([bag], capsys)
    assert rc == 2 and "No space left on device" in err and len(err.splitlines()) == 1, err
    assert _snapshot(tmp_path) == before
    monkeypatch.setattr(writer_module.BagWriter, "write", real_write)

    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        return real_fsync(fd)

    def replace(src, dst, *a, **k):
        events.append(("replace", str(src), str(dst)))
        return real_replace(src, dst, *a, **k)
    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    rc, _out, err = _recover_main([bag], capsys)
    assert rc == 0, err
    target = str(bag / "cut_0.mcap")
    swap = next(i for i, e in enumerate(events) if e[0] == "replace" and e[2] == target)
    new = events[swap][1]
    assert Path(new).parent.parent == tmp_path and Path(new).parent != bag  # beside the bag
    assert ("fsync", new) in events[:swap]                                 # fsynced first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut"]           # nothing left over


# ----------------------------------------------------------------------------- item 2
def test_recover_leaves_a_users_recovering_folder_alone(source, tmp_path, capsys):
    bag = _truncated(source, tmp_path)
    users = tmp_path / ".cut.recovering"
    users.mkdir()
    (users / "notes.txt").write_text("mine\n")
    rc, _out, err = _recover_main([bag], capsys)
    assert rc == 0, err
    assert (users / "notes.txt").read_text() == "mine\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".cut.recovering", "cut"]


# ----------------------------------------------------------------------------- item 3
def test_a_healthy_bag_is_left_alone_and_check_says_so(source, tmp_path, capsys):
    bag = _copy(source, tmp_path)
    before = _snapshot(tmp_path)
    mtimes = {p: p.stat().st_mtime_ns for p in bag.iterdir()}
    for argv in ([bag], [bag, "--out", tmp_path / "copy"], [bag / "bag_0.mcap"]):
        rc, out, err = _recover_main(argv, capsys)
        assert rc == 0 and out.startswith("nothing to recover"), out + err
    assert _snapshot(tmp_path) == before and {p: p.stat().st_mtime_ns for p in bag.iterdir()} \
        == mtimes
    assert yaml_info(bag)["custom_data"] == CUSTOM
    from biped_controller.bags.check import check
    from biped_controller.bags.check import main as check_main

    report = check(bag)
    src = source["zstd"]
    assert report.healthy and report.messages == len(src["messages"])
    assert len(report.chunks) == len(src["index"]) and all(c.ok for c in report.chunks)
    assert report.topics == {t: sum(1 for m in src["messages"] if m[0] == t) for t in TOPICS}
    assert (report.start_ns, report.end_ns) == (T0_NS, T0_NS + (N_TICKS - 1) * 1_000_000)
    assert check_main([str(bag)]) == 0
    out = capsys.readouterr().out
    assert out.rstrip().endswith("healthy")
    assert f"chunks: {len(src['index'])} ({len(src['index'])} pass their CRC, 0 damaged)" in out


def yaml_info(bag: Path) -> dict:
    import yaml

    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def _foreign_mcap(path: Path) -> int:
    """A whole MCAP file written with the mcap library alone (no rosbag2 metadata record);
    returns its message count."""
    from mcap.writer import Writer

    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=2048)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
        cid = w.register_channel("/chatter", "cdr", sid, {"offered_qos_profiles": ""})
        for i in range(300):
            w.add_message(cid, T0_NS + i * 1_000_000, _cdr_string(f"foreign {i}"),
                          T0_NS + i * 1_000_000)
        w.finish()
    return 300


@pytest.mark.parametrize("metadata", ["missing", "broken", "stale name", "foreign file"])
def test_a_whole_mcap_file_only_gets_a_new_metadata_yaml(source, tmp_path, capsys, metadata):
    """The MCAP file is whole, metadata.yaml is not: the file is not touched (the old code
    rewrote it and labelled the good original .damaged); a new metadata.yaml is written,
    custom_data carried over (from the file's own rosbag2 record when metadata.yaml is gone);
    a broken one is kept as metadata.yaml.damaged. "foreign file": no rosbag2 record in the
    file, its metadata.yaml is that of the file's records."""
    bag = _copy(source, tmp_path)
    total = len(source["zstd"]["messages"])
    if metadata == "foreign file":
        total = _foreign_mcap(bag / "bag_0.mcap")
    mcap_bytes = (bag / "bag_0.mcap").read_bytes()
    old = None
    if metadata in ("missing", "foreign file"):
        (bag / "metadata.yaml").unlink()
    elif metadata == "broken":
        old = b"rosbag2_bagfile_information: {version: 9, [\n"
        (bag / "metadata.yaml").write_bytes(old)
    else:
        old = (bag / "metadata.yaml").read_bytes().replace(b"bag_0.mcap", b"other_0.mcap")
        (bag / "metadata.yaml").write_bytes(old)
    before = tmp_path / "before"
    shutil.copytree(bag, before)
    rc, out, err = _recover_main([bag], capsys)
    assert rc == 0 and out.startswith("wrote"), out + err
    assert (bag / "bag_0.mcap").read_bytes() == mcap_bytes          # untouched
    assert not (bag / "bag_0.mcap.damaged").exists()
    if old is not None:
        assert (bag / "metadata.yaml.damaged").read_bytes() == old
    info = yaml_info(bag)
    assert info["relative_file_paths"] == ["bag_0.mcap"] and info["message_count"] == total
    assert info["files"][0]["path"] == "bag_0.mcap"
    assert info["custom_data"] == (None if metadata == "foreign file" else CUSTOM)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag", "before"]   # nothing left
    assert len(_rosbags_messages(bag)) == total
    from biped_controller.bags.check import check

    report = check(before)
    assert report.mcap_healthy and not report.healthy and report.metadata_problem
    assert check(bag).healthy


# ----------------------------------------------------------------------------- item 4
def _not_mcap(kind: str, path: Path, rng) -> str:
    """Write a file that is not MCAP; return what the one-line refusal must say."""
    if kind == "random":
        path.write_bytes(rng.integers(0, 256, 4096, dtype="uint8").tobytes())
        return "not an MCAP file"
    if kind == "empty":
        path.write_bytes(b"")
        return "empty (0 bytes)"
    if kind == "ten bytes":
        path.write_bytes(rng.integers(0, 256, 10, dtype="uint8").tobytes())
        return "not an MCAP file"
    if kind == "magic and 2 bytes":
        path.write_bytes(b"\x89MCAP0\r\n\x01\x00")
        return "holds no readable message"
    if kind == "sqlite":
        with sqlite3.connect(path) as db:
            db.execute("CREATE TABLE messages (id INTEGER, data BLOB)")
        return "rosbag2 sqlite3 storage is not supported; convert it with `rosbags-convert` " \
               "or `ros2 bag convert`"
    raise AssertionError(kind)


@pytest.mark.parametrize("where", ["file", "folder"])
@pytest.mark.parametrize("kind", ["random", "empty", "ten bytes", "magic and 2 bytes", "sqlite"])
def test_recover_and_check_refuse_what_is_not_mcap(tmp_path, capsys, rng, kind, where):
    """The old recover wrote an empty, valid-looking bag with rc 0."""
    target = tmp_path / "x.mcap" if where == "file" else tmp_path / "x"
    if where == "folder":
        target.mkdir()
    says = _not_mcap(kind, target if where == "file" else target / "x_0.mcap", rng)
    before = _snapshot(tmp_path)
    rc, out, err = _recover_main([target], capsys)
    assert rc == 2 and out == "" and len(err.splitlines()) == 1, out + err
    assert says in err and "x" in err, err
    assert _snapshot(tmp_path) == before                     # no x_recovered/, nothing moved
    from biped_controller.bags.check import main as check_main

    assert check_main([str(target)]) == (1 if kind == "magic and 2 bytes" else 2)
    _out, err = capsys.readouterr()
    assert "Traceback" not in err


# ----------------------------------------------------------------------------- item 5
def _damage(bag: Path, src: dict, where: str, k: int) -> None:
    """One byte flipped (or, "framing", a chunk's first 49 bytes overwritten) in chunk ``k``
    of the bag's file, or in its summary."""
    mcap = next(bag.glob("*_0.mcap"))
    ci = src["index"][k]
    body = ci.chunk_start_offset + 9
    clen = len(ci.compression)
    if where == "payload":
        _flip(mcap, body + 40 + clen + 8 + ci.compressed_size // 2)
    elif where == "record length":
        _flip(mcap, ci.chunk_start_offset + 1, 0x40)          # the length is off by 64
    elif where == "data length":          # its lowest set bit cleared: the data is cut short
        at = body + 32 + clen
        (dlen,) = struct.unpack_from("<Q", mcap.read_bytes(), at)
        bit = (dlen & -dlen).bit_length() - 1
        _flip(mcap, at + bit // 8, 1 << (bit % 8))
    elif where == "framing":
        data = bytearray(mcap.read_bytes())
        data[ci.chunk_start_offset:body + 40] = b"\xaa" * (body + 40 - ci.chunk_start_offset)
        mcap.write_bytes(bytes(data))
    elif where == "summary":
        start = src["summary_start"]
        _flip(mcap, start + (mcap.stat().st_size - start) // 2)
    else:
        raise AssertionError(where)


def _summary_start(mcap: Path) -> int:
    data = mcap.read_bytes()
    return struct.unpack_from("<Q", data, len(data) - 8 - 29 + 9)[0]


@pytest.mark.parametrize("where,compression,footer", [
    (where, compression, footer)
    for where, compression in [("payload", "zstd"), ("payload", "none"), ("record length", "zstd"),
                               ("data length", "zstd"), ("framing", "zstd")]
    for footer in ("with footer", "no footer")] + [("summary", "zstd", "with footer")])
def test_recover_skips_a_bad_chunk_and_keeps_every_chunk_that_passes(source, tmp_path, capsys,
                                                                     where, compression, footer):
    """The old recover stopped at the first bad record (it kept the chunks before it only).
    "no footer": the file is cut before its data end, as a killed recorder leaves it."""
    src = dict(source[compression], summary_start=_summary_start(source[compression]["mcap"]))
    bag = _copy(source, tmp_path, compression=compression)
    k = len(src["index"]) // 2
    _damage(bag, src, where, k)
    if footer == "no footer":                 # a killed recorder: cut before the data end
        mcap = bag / "bag_0.mcap"
        mcap.write_bytes(mcap.read_bytes()[:src["summary_start"] - 13])
    lost = where in ("payload", "data length", "framing")
    expected = sorted(m for i, chunk in enumerate(src["chunks"]) for m in chunk
                      if not (lost and i == k))
    ci = src["index"][k]
    damaged = tmp_path / "damaged"
    shutil.copytree(bag, damaged)

    rc, out, err = _recover_main([bag], capsys)
    assert rc == 0, err
    print(f"\n{where}, {compression}, {footer}: kept {len(expected)} of "
          f"{len(src['messages'])} messages; " + " | ".join(out.splitlines()[-3:]))
    assert _rosbags_messages(bag) == expected
    assert (f"dropped {len(src['chunks'][k])} messages" in out
            or (where == "framing" and footer == "no footer")) if lost \
        else "nothing was lost" in out
    from biped_controller.bags.check import check

    assert check(bag).healthy
    report = check(damaged)
    assert not report.healthy
    assert report.messages == len(expected)
    if lost:
        assert len(report.dropped) == 1, report.lines()
        drop = report.dropped[0]
        n_k = len(src["chunks"][k])
        if where == "framing" and footer == "no footer":   # found by scanning forward
            assert drop.messages is None and drop.bounded
            assert drop.start_ns <= ci.message_start_time and drop.end_ns >= ci.message_end_time
        else:                                  # its message index (or the summary) counts it
            assert drop.messages == n_k
            assert (drop.start_ns, drop.end_ns) == (ci.message_start_time, ci.message_end_time)
        assert drop.offset == ci.chunk_start_offset
    else:
        assert report.dropped == []


def test_a_file_cut_inside_a_message_index_loses_no_message(source, tmp_path, capsys):
    """Cut just after a chunk (inside the message index records that follow it): the chunk
    and every one before it are kept and nothing is reported dropped."""
    from biped_controller.bags.check import check

    src = source["zstd"]
    k = len(src["index"]) // 2
    ci = src["index"][k]
    bag = tmp_path / "cut"
    bag.mkdir()
    (bag / "cut_0.mcap").write_bytes(
        src["mcap"].read_bytes()[:ci.chunk_start_offset + ci.chunk_length + 5])
    report = check(bag)
    kept = sorted(m for chunk in src["chunks"][:k + 1] for m in chunk)
    assert report.truncated and report.dropped == [] and report.messages == len(kept)
    assert any("ends inside a message_index record" in p for p in report.problems)
    rc, out, err = _recover_main([bag], capsys)
    assert rc == 0 and "nothing was lost" in out, out + err
    assert _rosbags_messages(bag) == kept


# ----------------------------------------------------------------------------- item 6
def _flip_one_message(bag: Path, tick: int) -> int:
    """In an uncompressed bag, turn ``/chatter <tick>`` into ``/chatter <tick - 100>``'s
    text: a valid-looking, different message. Returns the file offset changed."""
    mcap = next(bag.glob("*_0.mcap"))
    data = mcap.read_bytes()
    at = data.index(f"/chatter {tick} ".encode()) + len("/chatter ")
    assert data.count(f"/chatter {tick} ".encode()) == 1
    _flip(mcap, at, ord(str(tick)[0]) ^ ord(str(tick - 100)[0]))
    return at


def test_replay_skips_a_corrupt_chunk_with_a_warning(source, tmp_path):
    """The old player played the changed bytes as if they were the recording."""
    from biped_controller.bags.replay import Player, iter_messages

    src = source["none"]
    bag = _copy(source, tmp_path, compression="none")
    at = _flip_one_message(bag, 700)
    k = next(i for i, ci in enumerate(src["index"])
             if ci.chunk_start_offset < at < ci.chunk_start_offset + ci.chunk_length)
    expected = [(topic, data) for i, chunk in enumerate(src["chunks"]) if i != k
                for topic, _time, data in chunk]
    warnings = []
    kwargs = {"on_warning": warnings.append} if "on_warning" in Player.__init__.__code__ \
        .co_varnames else {}                   # (the old Player has no such argument)
    player = Player(bag, rate=1000.0, **kwargs)
    virtual = [0.0]

    def sleep(dt):
        virtual[0] += dt
        return False
    played = []
    player.run(lambda topic, data: played.append((topic, data)), now=lambda: virtual[0],
               sleep=sleep)
    assert len(played) == len(expected) and played == expected
    assert len(warnings) == 1 and warnings == player.skipped and "CRC mismatch" in warnings[0]
    assert player.skipped_messages == len(src["chunks"][k])
    assert f"skipped {len(src['chunks'][k])} messages" in warnings[0]
    from biped_controller.bags.check import ChunkError

    with pytest.raises(ChunkError, match="CRC mismatch"):          # never silently
        list(iter_messages(bag))


def _malformed(case: str, tmp_path: Path, source, rng) -> tuple:
    """A malformed bag for ``case``; returns (path, extra argv, what the one line says)."""
    src = source["zstd"]
    data = src["mcap"].read_bytes()
    p = tmp_path / case.replace(" ", "_")
    if case == "missing":
        return p, [], "no such file"
    if case.endswith("folder") or case.startswith("metadata") or case in ("split", "truncated"):
        p.mkdir()
    if case == "empty folder":
        return p, [], "no .mcap file"
    if case == "metadata only folder":
        shutil.copyfile(src["bag"] / "metadata.yaml", p / "metadata.yaml")
        return p, [], "no .mcap file"
    if case == "sqlite folder":
        with sqlite3.connect(p / "x_0.db3") as db:
            db.execute("CREATE TABLE t (x)")
        return p, [], "sqlite3 storage is not supported"
    if case == "folder named .mcap":
        p = tmp_path / "y.mcap"
        p.mkdir()
        return p, [], "no .mcap file"
    if case == "split":
        for i in range(2):
            (p / f"split_{i}.mcap").write_bytes(data)
        return p, [], "split into 2 files"
    if case == "truncated":
        (p / "truncated_0.mcap").write_bytes(data[:len(data) // 2])
        return p, [], "biped bag recover"
    if case.startswith("metadata"):
        (p / "m_0.mcap").write_bytes(data)
        text = {"metadata not yaml": b"rosbag2_bagfile_information: [\n  : :",
                "metadata not a mapping": b"- 1\n- 2\n",
                "metadata not utf-8": b"\xff\xfe\x00\x01"}[case]
        (p / "metadata.yaml").write_bytes(text)
        return p, [], {"metadata not yaml": "not valid YAML",
                       "metadata not a mapping": "not rosbag2 metadata",
                       "metadata not utf-8": "not UTF-8"}[case]
    p = p.with_suffix(".mcap")
    header_end = 8 + 9 + struct.unpack_from("<Q", data, 9)[0]
    if case == "sqlite file":
        _not_mcap("sqlite", p, rng)
        return p, [], "rosbags-convert"
    files = {"empty file": b"", "ten bytes": bytes(range(10)),
             "random bytes": rng.integers(0, 256, 5000, dtype="uint8").tobytes(),
             "text file": b"hello world\n" * 100, "magic only": data[:8],
             "header only": data[:header_end]}
    if case in files:
        p.write_bytes(files[case])
        return p, [], {"empty file": "empty (0 bytes)", "magic only": "footer missing",
                       "header only": "footer missing"}.get(case, "not an MCAP file")
    p.write_bytes(data)
    if case == "damaged footer":
        _flip(p, len(data) - 8 - 29)                   # its opcode
        return p, [], "footer damaged"
    if case == "damaged summary":
        start = _summary_start(p)
        _flip(p, start + 20)
        return p, [], "summary CRC mismatch"
    if case == "unknown topic":
        return p, ["--topics", "/nope"], "topics: not in the bag: /nope"
    if case == "rate nan":
        return p, ["--rate", "nan"], "rate"
    raise AssertionError(case)


MALFORMED = ["missing", "empty folder", "metadata only folder", "sqlite folder",
             "folder named .mcap", "split", "truncated", "metadata not yaml",
             "metadata not a mapping", "metadata not utf-8", "sqlite file", "empty file",
             "ten bytes", "random bytes", "text file", "magic only", "header only",
             "damaged footer", "damaged summary", "unknown topic"]


@pytest.mark.parametrize("case", MALFORMED)
def test_replay_of_a_malformed_bag_is_one_line_before_any_node(source, tmp_path, capsys,
                                                               monkeypatch, rng, case):
    """11 of 17 such bags gave a traceback (the mcap reader's errors escaped)."""
    from biped_controller.app import cli
    from biped_controller.app import replay as replay_app

    def no_ros(*_a, **_k):
        raise AssertionError("a ROS context was started for a malformed bag")
    monkeypatch.setattr(replay_app, "ros_context", no_ros)
    path, extra, says = _malformed(case, tmp_path, source, rng)
    rc = cli.main(["replay", str(path), *extra])
    out, err = capsys.readouterr()
    assert rc == 2 and out == "", out + err
    assert len(err.splitlines()) == 1 and err.startswith("biped replay: error: "), err
    assert says in err, err


def test_replay_refuses_rate_nan(source, tmp_path, capsys, rng):
    from biped_controller.app import cli

    path, extra, _says = _malformed("rate nan", tmp_path, source, rng)
    with pytest.raises(SystemExit) as exc:
        cli.main(["replay", str(path), *extra])
    assert exc.value.code == 2
    assert "rate: must be finite, got nan" in capsys.readouterr().err


def test_replay_and_check_commands_on_damaged_bags(source, tmp_path, domain):
    """Through the real command lines, on the test's own domain: a corrupt chunk is a
    warning and exit code 1 (played: the rest); a truncated bag one line and exit code 2,
    for ``biped replay`` and for the node executable; ``bag check`` exits 1."""
    bag = _copy(source, tmp_path, compression="none")
    _flip_one_message(bag, 700)
    cut = _truncated(source, tmp_path)
    env = ros_env(domain)
    runs = {
        "replay": [sys.executable, "-m", "biped_controller.app.cli", "replay", str(bag),
                   "--rate", "20"],
        "check": [sys.executable, "-m", "biped_controller.bags.check", str(bag)],
        "truncated": [sys.executable, "-m", "biped_controller.app.cli", "replay", str(cut)],
        "node": [sys.executable, "-m", "biped_controller.nodes.replay_node", "--ros-args",
                 "-p", f"bag:={cut}"],
    }
    r = {name: subprocess.run(argv, capture_output=True, text=True, timeout=120, env=env)
         for name, argv in runs.items()}
    for name, res in r.items():
        assert "Traceback" not in res.stderr, (name, res.stderr)
    assert r["replay"].returncode == 1, r["replay"].stderr
    assert "CRC mismatch" in r["replay"].stderr and "messages not played" in r["replay"].stderr
    assert "replayed" in r["replay"].stdout
    assert r["check"].returncode == 1 and "CRC mismatch" in r["check"].stdout
    for name in ("truncated", "node"):
        assert r[name].returncode == 2, (name, r[name].stderr)
        errors = [line for line in r[name].stderr.splitlines() if "error" in line]
        assert len(errors) == 1 and "biped bag recover" in errors[0], r[name].stderr
