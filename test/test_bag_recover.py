"""``ridc-bag recover``: every option and every field of a recovered bag (publish times,
sequences, metadata.yaml's custom_data, the MCAP metadata), ``--force``, ``--no-backup``, the
refusal when a backup exists, and that no failure leaves a ``.recovering`` file behind."""
import errno
import os
import shutil
import struct

import numpy as np
import pytest
import yaml

import bag_helpers as bh
from ridc_control.bag import BagWriter, load_bag
from ridc_control.bag import recover as recover_mod
from ridc_control.tools.bag_cli import main as bag_main

META = {"law": "fbc", "scenario": "study", "note": "publish != log"}


def _killed_bag(tmp_path, name="k", n=700, flush_at=(199, 449), t0_ns=5_000_000_000, kill=True):
    """What a SIGKILLed recorder leaves: the directory as it was after the last flush. Every
    message has publish_time = log_time - 1234 - k ns and sequence 10 + k; the first at
    ``t0_ns``. ``kill=False``: the directory of the writer closed (a complete file)."""
    w = BagWriter(tmp_path / "live" / name, metadata=META)
    cj = w.add_topic("/joint_states", "sensor_msgs/msg/JointState", bh.QOS)
    cc = w.add_topic("/clock", "rosgraph_msgs/msg/Clock", [])
    stamps, q, qd, *_rest, effort = bh.synthetic_run(n)
    for k in range(n):
        ns = t0_ns + int(stamps[k])
        w.write(cj, bh.joint_state(ns, q[k], qd[k], effort[k]), ns, ns - 1234 - k, 10 + k)
        w.write(cc, bh.clock(ns), ns + 1, ns + 1, k)
        if k in flush_at:
            w.flush()
    if not kill:
        w.close()
    killed = tmp_path / name
    shutil.copytree(tmp_path / "live" / name, killed)
    w.close()
    shutil.rmtree(tmp_path / "live")
    return killed, (q[:flush_at[-1] + 1] if kill else q)


def _info(bag_dir):
    return yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_recover_keeps_every_field(tmp_path, capsys):
    bag_dir, q = _killed_bag(tmp_path)
    mcap = bag_dir / "k_0.mcap"
    original = mcap.read_bytes()
    with pytest.warns(Warning, match="no summary/footer"):
        before = load_bag(bag_dir)
    assert bag_main(["recover", str(bag_dir)]) == 0
    out = capsys.readouterr().out
    assert f"recovered {mcap}: 900 messages (/joint_states 450, /clock 450)" in out
    assert f"original kept as {mcap}.orig" in out
    after = load_bag(bag_dir)
    assert after.complete and not after.problems
    js = after["/joint_states"]
    k = np.arange(450)
    np.testing.assert_array_equal(js["position"], q)
    # publish times as written, not the log times
    np.testing.assert_array_equal(js["log_time_ns"] - js["publish_time_ns"], 1234 + k)
    np.testing.assert_array_equal(js["sequence"], 10 + k)
    for topic in ("/joint_states", "/clock"):
        for col in ("log_time_ns", "publish_time_ns", "sequence"):
            np.testing.assert_array_equal(after[topic][col], before[topic][col])
    assert after.metadata == META                        # the MCAP metadata record
    # the rosbag2 metadata record in the file (what `ros2 bag info` of the bare file shows)
    serialized = yaml.safe_load(after.mcap_metadata["rosbag2"]["serialized_metadata"])
    assert serialized["custom_data"] == META and serialized["message_count"] == 900
    info = _info(bag_dir)
    assert info["custom_data"] == META                   # metadata.yaml's custom_data
    assert info["message_count"] == 900
    listed = {t["topic_metadata"]["name"]: t["message_count"]
              for t in info["topics_with_message_count"]}
    assert listed == {"/joint_states": 450, "/clock": 450}
    assert (bag_dir / "k_0.mcap.orig").read_bytes() == original
    assert not list(bag_dir.glob("*.recovering"))
    # rosbags reads the publish times as the bag holds them
    from rosbags.rosbag2 import Reader
    with Reader(bag_dir) as reader:
        conn = [c for c in reader.connections if c.topic == "/joint_states"]
        assert sum(1 for _ in reader.messages(connections=conn)) == 450


def _split(bag_dir, later):
    """The bag ``bag_dir`` (k_0.mcap) as a split recording whose second file, k_1.mcap, is
    the bag ``later``'s m_0.mcap."""
    (later / "m_0.mcap").rename(bag_dir / "k_1.mcap")
    meta = yaml.safe_load((bag_dir / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["relative_file_paths"] = ["k_0.mcap", "k_1.mcap"]
    (bag_dir / "metadata.yaml").write_text(yaml.safe_dump(meta))


def test_a_split_bag_gets_one_metadata_yaml_of_all_its_files(tmp_path, capsys):
    """A bag of two files as a split recording leaves them when killed: the first complete,
    the second (later) unfinished. The second is recovered, the first left as it is, and
    metadata.yaml lists both, with the first file's topic records (QoS included), each topic's
    counts summed over the files, and the span from the first message to the last."""
    bag_dir, q_first = _killed_bag(tmp_path, "k", n=300, kill=False)   # 300 + 300, from 5 s
    later, q_later = _killed_bag(tmp_path, "m", t0_ns=60_000_000_000)  # 450 + 450 kept
    _split(bag_dir, later)
    complete = (bag_dir / "k_0.mcap").read_bytes()
    assert bag_main(["recover", "--no-backup", str(bag_dir)]) == 0
    assert f"recovered {bag_dir / 'k_1.mcap'}: 900 messages" in capsys.readouterr().out
    assert (bag_dir / "k_0.mcap").read_bytes() == complete
    info = _info(bag_dir)
    assert info["relative_file_paths"] == ["k_0.mcap", "k_1.mcap"]
    assert [(f["path"], f["message_count"]) for f in info["files"]] == \
        [("k_0.mcap", 600), ("k_1.mcap", 900)]
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert {name: t["message_count"] for name, t in topics.items()} == \
        {"/joint_states": 750, "/clock": 750} and info["message_count"] == 1500
    qos = topics["/joint_states"]["topic_metadata"]["offered_qos_profiles"]
    assert qos == yaml.safe_load(load_bag(bag_dir / "k_0.mcap")["/joint_states"].qos) != []
    start = 5_000_000_000 + int(bh.synthetic_run(300)[0][0])     # the first /joint_states
    end = 60_000_000_000 + int(bh.synthetic_run(700)[0][449]) + 1   # the last /clock kept
    assert info["starting_time"]["nanoseconds_since_epoch"] == start
    assert info["duration"]["nanoseconds"] == end - start
    assert info["custom_data"] == META and info["ros_distro"] == "jazzy"
    after = load_bag(bag_dir)
    assert after.complete and not after.problems
    np.testing.assert_array_equal(after["/joint_states"]["position"],
                                  np.concatenate([q_first, q_later]))


def test_a_split_bag_without_messages_spans_nothing(tmp_path, capsys):
    """A split bag killed before its first message: metadata.yaml's start and duration are
    those of each of its empty files (0, 0), not a span made up from no messages."""
    def empty(name, kill):
        w = BagWriter(tmp_path / "live" / name, metadata=META)
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState", bh.QOS)
        w.flush()
        if not kill:
            w.close()
        shutil.copytree(tmp_path / "live" / name, tmp_path / name)
        w.close()
        shutil.rmtree(tmp_path / "live")
        return tmp_path / name

    bag_dir = empty("k", kill=False)
    _split(bag_dir, empty("m", kill=True))
    assert bag_main(["recover", "--no-backup", str(bag_dir)]) == 0
    assert f"recovered {bag_dir / 'k_1.mcap'}: 0 messages" in capsys.readouterr().out
    info = _info(bag_dir)
    assert [f["message_count"] for f in info["files"]] == [0, 0] and info["message_count"] == 0
    for f in info["files"]:
        assert f["starting_time"] == info["starting_time"] == {"nanoseconds_since_epoch": 0}
        assert f["duration"] == info["duration"] == {"nanoseconds": 0}


def test_the_recovered_file_keeps_its_header(tmp_path, capsys):
    """The MCAP header's profile and library come through the recovery as the file had them
    (here a profile other than the suite's "ros2", written into the killed file's header)."""
    bag_dir, _q = _killed_bag(tmp_path)
    mcap = bag_dir / "k_0.mcap"
    data = bytearray(mcap.read_bytes())
    # magic (8), the Header record's opcode 0x01 and length (8), then its profile string
    assert data[8] == 0x01 and data[17:25] == struct.pack("<I", 4) + b"ros2"
    data[21:25] = b"test"
    mcap.write_bytes(bytes(data))
    before = recover_mod._scan_file(mcap)
    before.close()
    assert before.header.profile == "test" and before.header.library
    assert bag_main(["recover", "--no-backup", str(bag_dir)]) == 0
    after = recover_mod._scan_file(mcap)
    after.close()
    assert after.complete and not after.problems
    assert (after.header.profile, after.header.library) == ("test", before.header.library)


def test_no_backup_leaves_no_original(tmp_path, capsys):
    bag_dir, q = _killed_bag(tmp_path)
    assert bag_main(["recover", "--no-backup", str(bag_dir)]) == 0
    assert "original kept" not in capsys.readouterr().out
    assert sorted(p.name for p in bag_dir.iterdir()) == ["k_0.mcap", "metadata.yaml"]
    after = load_bag(bag_dir)
    assert after.complete and not after.problems
    np.testing.assert_array_equal(after["/joint_states"]["position"], q)
    assert _info(bag_dir)["custom_data"] == META


def test_a_complete_bag_is_left_alone_unless_forced(tmp_path, capsys):
    bag_dir, _q = _killed_bag(tmp_path)
    assert bag_main(["recover", "--no-backup", str(bag_dir)]) == 0
    mcap = bag_dir / "k_0.mcap"
    done = mcap.read_bytes()
    capsys.readouterr()
    assert bag_main(["recover", str(bag_dir)]) == 0
    assert "complete already, nothing to do (--force rewrites it)" in capsys.readouterr().out
    assert mcap.read_bytes() == done and not (bag_dir / "k_0.mcap.orig").exists()
    os.utime(mcap, (0, 0))
    assert bag_main(["recover", "--force", str(bag_dir)]) == 0
    assert f"recovered {mcap}: 900 messages" in capsys.readouterr().out
    assert mcap.stat().st_mtime > 0                     # rewritten
    assert (bag_dir / "k_0.mcap.orig").read_bytes() == done
    after = load_bag(bag_dir)
    assert after.complete and after["/joint_states"].count == 450
    assert _info(bag_dir)["custom_data"] == META
    # one record per metadata name (read with the mcap package): the old rosbag2 record of the
    # complete file is replaced by the recovered one, not kept beside it
    from mcap.reader import make_reader
    with open(mcap, "rb") as fh:
        names = [m.name for m in make_reader(fh).iter_metadata()]
    assert "rosbag2" in names and len(names) == len(set(names)), names


def test_an_existing_backup_is_refused_and_nothing_is_left(tmp_path, capsys):
    bag_dir, _q = _killed_bag(tmp_path)
    assert bag_main(["recover", str(bag_dir)]) == 0     # makes k_0.mcap.orig
    files = {p.name: p.read_bytes() for p in bag_dir.iterdir()}
    capsys.readouterr()
    assert bag_main(["recover", "--force", str(bag_dir)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "k_0.mcap.orig exists" in err and "--no-backup" in err
    # untouched, and no .recovering left
    assert {p.name: p.read_bytes() for p in bag_dir.iterdir()} == files
    assert bag_main(["recover", "--force", "--no-backup", str(bag_dir)]) == 0


def _full_disk_after_the_copy(monkeypatch):
    """Make recover's rewrite write its copy, then fail as a full disk; returns the real one."""
    real = recover_mod._rewrite

    def full_disk(src, dst, custom):
        real(src, dst, custom)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(recover_mod, "_rewrite", full_disk)
    return real


def test_a_failed_rewrite_leaves_the_bag_as_it_was(tmp_path, capsys, monkeypatch):
    bag_dir, _q = _killed_bag(tmp_path)
    files = {p.name: p.read_bytes() for p in bag_dir.iterdir()}
    real = _full_disk_after_the_copy(monkeypatch)
    assert bag_main(["recover", str(bag_dir)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err
    assert {p.name: p.read_bytes() for p in bag_dir.iterdir()} == files

    def fail_replace(src, dst):         # the backup link is made, then the rename fails
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    monkeypatch.setattr(recover_mod, "_rewrite", real)
    monkeypatch.setattr(recover_mod.os, "replace", fail_replace)
    assert bag_main(["recover", str(bag_dir)]) == 1
    assert {p.name: p.read_bytes() for p in bag_dir.iterdir()} == files


def test_a_failed_recovery_without_backup_keeps_an_earlier_backup(tmp_path, capsys,
                                                                 monkeypatch):
    """--no-backup takes no backup, so a failure must not remove the ``.orig`` of an earlier
    recovery either: the directory stays as it was, byte for byte."""
    bag_dir, _q = _killed_bag(tmp_path)
    assert bag_main(["recover", str(bag_dir)]) == 0     # makes k_0.mcap.orig
    files = {p.name: p.read_bytes() for p in bag_dir.iterdir()}
    assert "k_0.mcap.orig" in files
    capsys.readouterr()
    _full_disk_after_the_copy(monkeypatch)
    assert bag_main(["recover", "--force", "--no-backup", str(bag_dir)]) == 1
    assert "No space left on device" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in bag_dir.iterdir()} == files


def test_messages_on_a_channel_never_defined_are_dropped_and_counted(tmp_path, capsys):
    """A chunk may hold messages of a channel whose Channel record never reached the file: the
    recovery keeps the others, says how many it dropped, and counts only what it kept."""
    w = BagWriter(tmp_path / "live" / "u", metadata=META)
    cj = w.add_topic("/joint_states", "sensor_msgs/msg/JointState", bh.QOS)
    stamps, q, qd, *_rest, effort = bh.synthetic_run(20)
    w._writer._counts[cj + 40] = 0   # the file writer takes a channel id it never registered
    for k in range(20):
        ns = 1_000_000_000 + int(stamps[k])
        w.write(cj, bh.joint_state(ns, q[k], qd[k], effort[k]), ns, ns, k)
        if k % 5 == 0:   # four messages on a channel id no Channel record defines
            w._writer.add_message(cj + 40, ns, b"\x00\x01\x00\x00", ns, k)
    w.flush()
    shutil.copytree(tmp_path / "live" / "u", tmp_path / "u")
    w.close()
    with pytest.warns(Warning):
        load_bag(tmp_path / "u")
    assert bag_main(["recover", str(tmp_path / "u")]) == 0
    out = capsys.readouterr().out
    assert "recovered" in out and ": 20 messages (/joint_states 20)" in out, out
    assert "note: 4 messages on channels that were never defined; dropped" in out, out
    assert load_bag(tmp_path / "u")["/joint_states"].count == 20
