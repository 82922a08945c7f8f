"""The bag tools' bad-input corpus: every damaged bag and bad flag is one clean refusal.

Each case makes its input in the test's folder (a copy of one good bag, then damaged: emptied,
cut, overwritten with garbage, its metadata.yaml broken, ...), runs a CLI and checks with
`bad_input.assert_refused`: exit status 2, no traceback, the message names the file or flag and
the rule, one line, and nothing was written or changed. ``analyze`` and ``recover`` (no ROS
node) run in process through their ``main``. ``replay`` and ``recorder`` start rclpy, and a
new process costs about 2 s here: their cases run what their ``main`` runs before it makes its
node (parse, ``check_args``) in process through `lf_nav.errors.cli_main`, and a subset
(`SUBPROCESS_IDS`, one of each kind) also as the real command on the test's own ROS domain.
The good bag is written with the project's `BagWriter` from the ground truth of
tests/test_bag_analysis.py, with that world stored in it, so ``analyze`` accepts it.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import re
import shutil
import subprocess
from pathlib import Path
from typing import Callable

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.serialization import serialize_message  # noqa: E402

from bad_input import Case, assert_refused, run_cli  # noqa: E402
from test_bag_analysis import WORLD, ground_truth_messages  # noqa: E402

from lf_sim.bag.msgdefs import MessageDefinitions  # noqa: E402
from lf_sim.bag.writer import BagWriter, QosProfileSpec, TopicSpec  # noqa: E402
from lf_nav.errors import cli_main  # noqa: E402
from lf_sim.bag import recover as recover_cli  # noqa: E402
from lf_sim.nodes import analyze as analyze_cli  # noqa: E402
from lf_sim.nodes import recorder as recorder_cli  # noqa: E402
from lf_sim.nodes import replay as replay_cli  # noqa: E402

MCAP = "bag/bag_0.mcap"
REPLAY = ("python", "-m", "lf_sim.nodes.replay")
RECORDER = ("python", "-m", "lf_sim.nodes.recorder")


def write_good_bag(path: Path, *, chunk_size: int = 1024, close: bool = True,
                   compression: str = "zstd") -> BagWriter:
    """Three robots' ground truth (tests/test_bag_analysis.py) with the world stored in it;
    small chunks, so that a cut file still holds complete ones."""
    from lf_sim.model.world_description import describe_world, world_from_description
    defs = MessageDefinitions()
    w = BagWriter(path, chunk_size=chunk_size, compression=compression)
    w.add_metadata("lf_sim", {"world_description": describe_world(
        world_from_description(WORLD))})
    for k, (topic, msg) in enumerate(ground_truth_messages()):
        if not w.has_topic(topic):
            text, h = defs.get("nav_msgs/msg/Odometry")
            w.add_topic(TopicSpec(topic, "nav_msgs/msg/Odometry", h,
                                  [QosProfileSpec(history="keep_last", depth=10)]), text)
        t = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        w.write(topic, serialize_message(msg), t, t)
    if close:
        w.close()
    return w


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory) -> Path:
    """The pristine bag (copied by every case that needs one)."""
    bag = tmp_path_factory.mktemp("good") / "bag"
    write_good_bag(bag)
    return bag


@pytest.fixture(scope="module")
def torn_bag(tmp_path_factory) -> Path:
    """The bag as a recorder killed after a flush leaves it: complete chunks, no summary."""
    root = tmp_path_factory.mktemp("torn")
    w = write_good_bag(root / "bag", close=False)
    w.flush()
    shutil.copytree(root / "bag", root / "copy")
    w.close()
    return root / "copy"


# --------------------------------------------------------------------------- damaged inputs
# Each makes {tmp}/bag (and other inputs) from the good bag.


def _copy(good: Path, tmp: Path) -> Path:
    shutil.copytree(good, tmp / "bag")
    return tmp / MCAP


def _cut(fraction: float | None = None, keep: int | None = None) -> Callable:
    def make(good: Path, tmp: Path) -> None:
        mcap = _copy(good, tmp)
        data = mcap.read_bytes()
        mcap.write_bytes(data[:keep if keep is not None else int(len(data) * fraction)])
    return make


def _overwrite(start: float, length: int) -> Callable:
    """Garbage over ``length`` bytes from ``start`` (a fraction of the file; < 0: from the end,
    before the closing magic)."""
    def make(good: Path, tmp: Path) -> None:
        mcap = _copy(good, tmp)
        data = bytearray(mcap.read_bytes())
        at = int(len(data) * start) if start >= 0 else len(data) - 8 - length
        data[at:at + length] = bytes((k * 37 + 11) % 256 for k in range(length))
        mcap.write_bytes(bytes(data))
    return make


def _invert_chunk(k: int, at: float, length: int, compression: str = "zstd") -> Callable:
    """Bytes inverted in chunk ``k`` (from ``at``, a fraction of its length) of a good bag
    written with ``compression``: the footer and summary intact, one chunk damaged."""
    def make(good: Path, tmp: Path) -> None:
        from mcap.reader import make_reader
        if compression == "zstd":
            mcap = _copy(good, tmp)
        else:
            write_good_bag(tmp / "bag", compression=compression)
            mcap = next((tmp / "bag").glob("*.mcap"))
        data = bytearray(mcap.read_bytes())
        with open(mcap, "rb") as f:
            chunks = sorted(make_reader(f).get_summary().chunk_indexes,
                            key=lambda c: c.chunk_start_offset)
        c = chunks[k % len(chunks)]
        start = c.chunk_start_offset + 9 + int(at * (c.chunk_length - 9))
        data[start:start + length] = bytes(255 - b for b in data[start:start + length])
        mcap.write_bytes(bytes(data))
    return make


def _replace_mcap(content: bytes) -> Callable:
    def make(good: Path, tmp: Path) -> None:
        _copy(good, tmp).write_bytes(content)
    return make


def _metadata(content: bytes | None) -> Callable:
    def make(good: Path, tmp: Path) -> None:
        _copy(good, tmp)
        meta = tmp / "bag" / "metadata.yaml"
        meta.write_bytes(content) if content is not None else meta.unlink()
    return make


def _nothing(good: Path, tmp: Path) -> None:
    pass


def _good(good: Path, tmp: Path) -> None:
    _copy(good, tmp)


def _empty_dir(good: Path, tmp: Path) -> None:
    (tmp / "bag").mkdir()


def _metadata_only(good: Path, tmp: Path) -> None:
    _copy(good, tmp).unlink()


def _file(name: str, content: bytes) -> Callable:
    def make(good: Path, tmp: Path) -> None:
        _copy(good, tmp)
        (tmp / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp / name).write_bytes(content)
    return make


def _dir(name: str) -> Callable:
    def make(good: Path, tmp: Path) -> None:
        _copy(good, tmp)
        (tmp / name).mkdir(parents=True)
    return make


GARBAGE = bytes((k * 131 + 7) % 256 for k in range(4096))
PNG = b"\x89PNG\r\n\x1a\n" + bytes(64)
NOT_ROSBAG = b"name: a_world\nrobots: []\n"

# (id, make, words the message must name): a bag that is not a bag, refused by every reader
DAMAGED_BAGS = [
    ("missing", _nothing, ("bag", "no such bag")),
    ("empty-directory", _empty_dir, ("bag", "no .mcap file", "no metadata.yaml")),
    ("metadata-without-mcap", _metadata_only, ("bag", "no .mcap file")),
    ("mcap-0-bytes", _replace_mcap(b""), ("bag_0.mcap", "empty", "0 bytes")),
    ("mcap-5-bytes", _replace_mcap(b"\x89MCAP"), ("bag_0.mcap", "not an MCAP file")),
    ("mcap-garbage", _replace_mcap(GARBAGE), ("bag_0.mcap", "not an MCAP file")),
    ("mcap-is-a-png", _replace_mcap(PNG), ("bag_0.mcap", "not an MCAP file")),
    ("cut-after-magic", _cut(keep=12), ("bag_0.mcap", "truncated", "nothing to recover")),
    ("cut-at-30%", _cut(0.3), ("bag_0.mcap", "truncated", "python -m lf_sim.bag.recover")),
    ("cut-at-70%", _cut(0.7), ("bag_0.mcap", "truncated", "python -m lf_sim.bag.recover")),
    ("cut-in-summary", _cut(0.97), ("bag_0.mcap", "truncated", "lf_sim.bag.recover")),
    ("cut-last-byte", _cut(keep=-1), ("bag_0.mcap", "truncated", "lf_sim.bag.recover")),
    ("garbage-footer", _overwrite(-1, 40), ("bag_0.mcap", "damaged MCAP summary",
                                             "lf_sim.bag.recover")),
    ("metadata-binary", _metadata(GARBAGE), ("metadata.yaml", "not a text file")),
    ("metadata-not-yaml", _metadata(b"rosbag2_bagfile_information: [unclosed\n"),
     ("metadata.yaml", "not valid YAML", "line")),
    ("metadata-not-rosbag2", _metadata(NOT_ROSBAG),
     ("metadata.yaml", "no rosbag2_bagfile_information", "lf_sim.bag.recover")),
    ("metadata-bad-file-list", _metadata(
        b"rosbag2_bagfile_information: {relative_file_paths: 7}\n"),
     ("metadata.yaml", "relative_file_paths must be a list")),
    ("bag-is-the-metadata-file", _good, ("metadata.yaml", "not an MCAP file")),
]


def _analyze_case(cid, names, bag="{tmp}/bag"):
    return Case(cid, ("analyze", bag, "--out", "{tmp}/out", "--no-progress"), names,
                not_written=("{tmp}/out",))


ANALYZE_BAGS = [(make, _analyze_case(
    f"analyze-{cid}", names, "{tmp}/bag/metadata.yaml" if cid.startswith("bag-is") else
    "{tmp}/bag")) for cid, make, names in DAMAGED_BAGS]
ANALYZE_BAGS += [
    (_overwrite(0.35, 200), _analyze_case("analyze-garbage-in-a-chunk",
                                          ("bag_0.mcap", "damaged MCAP data"))),
]
# one chunk damaged, footer intact (OverflowError, MemoryError, lz4's RuntimeError, CRC and
# decoding failures before): refused before any work, naming the chunk and the recovery
INVERTED_CHUNKS = [(f"{k}-{int(at * 100)}%-{n}b-{comp}", _invert_chunk(k, at, n, comp))
                   for k, at, n, comp in ((3, 0.3, 16, "zstd"), (5, 0.5, 400, "zstd"),
                                          (-1, 0.9, 1, "zstd"), (2, 0.2, 16, "lz4"),
                                          (4, 0.6, 400, "lz4"), (3, 0.4, 16, "none"))]
ANALYZE_BAGS += [(make, _analyze_case(f"analyze-inverted-chunk-{cid}", (
    "bag_0.mcap", "damaged MCAP data", "chunks damaged", "lf_sim.bag.recover")))
    for cid, make in INVERTED_CHUNKS]

ANALYZE_FLAGS = [
    (_file("out", b"x"), Case("analyze-out-is-a-file", (
        "analyze", "{tmp}/bag", "--out", "{tmp}/out"), ("--out", "is a file, not a folder"))),
    (_file("f", b"x"), Case("analyze-out-below-a-file", (
        "analyze", "{tmp}/bag", "--out", "{tmp}/f/out"), ("--out", "lies below", "is a file"),
        not_written=("{tmp}/f/out",))),
    (_good, Case("analyze-out-cannot-be-created", (
        "analyze", "{tmp}/bag", "--out", "/proc/x"),
        ("--out", "'/proc/x'", "cannot be created"), not_written=("/proc/x",))),
    (_good, Case("analyze-out-empty", ("analyze", "{tmp}/bag", "--out", ""),
                 ("--out", "must not be empty"))),
    (_good, Case("analyze-snapshots-0", (
        "analyze", "{tmp}/bag", "--out", "{tmp}/out", "--snapshots", "0"),
        ("--snapshots", ">= 1", "got 0"), not_written=("{tmp}/out",))),
    (_good, Case("analyze-snapshots-negative", (
        "analyze", "{tmp}/bag", "--out", "{tmp}/out", "--snapshots", "-3"),
        ("--snapshots", ">= 1", "got -3"), not_written=("{tmp}/out",))),
    (_good, Case("analyze-snapshots-not-int", (
        "analyze", "{tmp}/bag", "--out", "{tmp}/out", "--snapshots", "1.5"),
        ("--snapshots", "invalid int"), not_written=("{tmp}/out",))),
    (_good, Case("analyze-world-missing", (
        "analyze", "{tmp}/bag", "--out", "{tmp}/out", "--world", "{tmp}/nope.yaml"),
        ("--world", "nope.yaml", "does not exist"), not_written=("{tmp}/out",))),
    (_dir("w"), Case("analyze-world-is-a-folder", (
        "analyze", "{tmp}/bag", "--out", "{tmp}/out", "--world", "{tmp}/w"),
        ("--world", "is a folder"), not_written=("{tmp}/out",))),
    (_file("w.yaml", b"name: w\nrobots: 3\n"), Case("analyze-world-invalid", (
        "analyze", "{tmp}/bag", "--out", "{tmp}/out", "--world", "{tmp}/w.yaml"),
        ("w.yaml", "robots"), not_written=("{tmp}/out",))),
    (_good, Case("analyze-grid-unknown", (
        "analyze", "{tmp}/bag", "--out", "{tmp}/out", "--grid", "hourly"),
        ("--grid", "invalid choice"), not_written=("{tmp}/out",))),
]

RECOVER_CASES = [
    (_nothing, Case("recover-missing", ("recover", "{tmp}/bag"), ("bag", "no such bag"))),
    (_empty_dir, Case("recover-empty-directory", ("recover", "{tmp}/bag"),
                      ("bag", "no .mcap file"))),
    (_replace_mcap(b""), Case("recover-0-bytes", ("recover", "{tmp}/bag"),
                              ("bag_0.mcap", "empty", "0 bytes"))),
    (_replace_mcap(GARBAGE), Case("recover-garbage", ("recover", "{tmp}/bag"),
                                  ("bag_0.mcap", "not an MCAP file"))),
    (_cut(keep=12), Case("recover-nothing-complete", ("recover", "{tmp}/bag"),
                         ("bag_0.mcap", "no complete chunk", "nothing to recover"))),
    (lambda good, tmp: (_cut(0.5)(good, tmp), (tmp / (MCAP + ".torn")).write_bytes(b"old")),
     Case("recover-torn-file-exists", ("recover", "{tmp}/bag"),
          ("bag_0.mcap.torn", "exists already", "overwritten"))),
]

REPLAY_FLAGS = [
    ("rate-0", ("--rate", "0"), ("--rate", "> 0", "got 0")),
    ("rate-negative", ("--rate", "-1"), ("--rate", "> 0", "got -1")),
    ("rate-nan", ("--rate", "nan"), ("--rate", "finite", "got nan")),
    ("rate-inf", ("--rate", "inf"), ("--rate", "finite", "got inf")),
    ("clock-hz-negative", ("--clock-hz", "-1"), ("--clock-hz", ">= 0", "got -1")),
    ("clock-hz-huge", ("--clock-hz", "1e9"), ("--clock-hz", "<= 10000", "got 1000000000")),
    ("start-negative", ("--start", "-2"), ("--start", ">= 0", "got -2")),
    ("start-past-the-end", ("--start", "60"), ("--start", "past the end", "s long")),
    ("delay-negative", ("--delay", "-1"), ("--delay", ">= 0", "got -1")),
    ("delay-nan", ("--delay", "nan"), ("--delay", "finite")),
    ("topic-not-in-bag", ("--topics", "/robot_9/ground_truth"), ("/robot_9/ground_truth",
                                                                 "no topic")),
    ("topic-not-absolute", ("--topics", "robot_1/x"), ("--topics", "robot_1/x",
                                                       "absolute topic name")),
    ("timing-unknown", ("--timing", "fast"), ("--timing", "invalid choice")),
]
REPLAY_CASES = [(_good, Case(f"replay-{cid}", REPLAY + ("{tmp}/bag", "--delay", "0") + argv,
                             names)) for cid, argv, names in REPLAY_FLAGS]
REPLAY_CASES += [(make, Case(f"replay-{cid}", REPLAY + ("{tmp}/bag",), names))
                 for cid, make, names in DAMAGED_BAGS
                 if cid in ("mcap-0-bytes", "cut-at-30%", "metadata-not-yaml", "missing")]
REPLAY_CASES += [(make, Case(f"replay-inverted-chunk-{cid}", REPLAY + ("{tmp}/bag",), (
    "bag_0.mcap", "damaged MCAP data", "chunks damaged", "lf_sim.bag.recover")))
    for cid, make in INVERTED_CHUNKS[:2]]

RECORDER_FLAGS = [
    ("depth-negative", ("--depth", "-5"), ("--depth", ">= 1", "got -5")),
    ("depth-0", ("--depth", "0"), ("--depth", ">= 1", "got 0")),
    ("depth-too-large", ("--depth", str(2**31)), ("--depth", "<= 1000000", str(2**31))),
    ("chunk-size-too-large", ("--chunk-size", str(2**40)), ("--chunk-size", "<= 1073741824")),
    ("chunk-size-negative", ("--chunk-size", "-1"), ("--chunk-size", ">= 1", "got -1")),
    ("discovery-period-negative", ("--discovery-period", "-1"),
     ("--discovery-period", "> 0", "got -1")),
    ("flush-period-0", ("--flush-period", "0"), ("--flush-period", "> 0", "got 0")),
    ("flush-period-nan", ("--flush-period", "nan"), ("--flush-period", "finite")),
    ("topic-not-absolute", ("--topics", "cmd_vel"), ("--topics", "cmd_vel", "absolute")),
    ("compression-unknown", ("--compression", "zip"), ("--compression", "invalid choice")),
]
RECORDER_CASES = [(_nothing, Case(f"recorder-{cid}", RECORDER + ("--out", "{tmp}/rec") + argv,
                                  names, not_written=("{tmp}/rec",)))
                  for cid, argv, names in RECORDER_FLAGS]
RECORDER_CASES += [
    (_dir("rec"), Case("recorder-out-exists", RECORDER + ("--out", "{tmp}/rec"),
                       ("--out", "rec", "exists already"))),
    (_file("rec", b"x"), Case("recorder-out-is-a-file", RECORDER + ("--out", "{tmp}/rec"),
                              ("--out", "is a file"))),
    (_file("f", b"x"), Case("recorder-out-below-a-file", RECORDER + ("--out", "{tmp}/f/rec"),
                            ("--out", "lies below"), not_written=("{tmp}/f/rec",))),
    (_nothing, Case("recorder-out-cannot-be-created", RECORDER + ("--out", "/proc/x/bag"),
                    ("--out", "'/proc/x/bag'", "cannot be created"),
                    not_written=("/proc/x",))),
    (_nothing, Case("recorder-out-empty", RECORDER + ("--out", ""), ("--out", "must not be "
                                                                     "empty"))),
]


def _checks_of(cli) -> Callable:
    """What a node CLI's ``main`` does before it makes its node: parse, ``check_args``."""
    tool = cli.build_parser().prog.split()[-1]
    return lambda argv: cli_main(tool, lambda: cli.check_args(cli.build_parser().parse_args(
        argv)))


IN_PROCESS = {"analyze": analyze_cli.main, "recover": recover_cli.main,
              "replay": _checks_of(replay_cli), "recorder": _checks_of(recorder_cli)}
# run as the real command too: one of each kind of refusal
SUBPROCESS_IDS = {"replay-rate-0", "replay-start-past-the-end", "replay-cut-at-30%",
                  "recorder-depth-negative", "recorder-out-exists",
                  "replay-inverted-chunk-3-30%-16b-zstd", "recorder-out-cannot-be-created"}


def run_in_process(argv: tuple[str, ...], tmp: Path) -> subprocess.CompletedProcess:
    """``main(argv)`` of an in-process CLI, its output captured as `run_cli` captures it."""
    args = [a.replace("{tmp}", str(tmp)) for a in argv]
    if args[0] == "python":                       # python -m lf_sim.nodes.<tool> ...
        args = [args[2].rpartition(".")[2]] + args[3:]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = IN_PROCESS[args[0]](args[1:])
        except SystemExit as e:                   # argparse's refusal
            code = e.code
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def _snapshot(tmp: Path) -> dict[str, str]:
    """Every file below ``tmp`` and its content hash (to show nothing changed)."""
    return {str(p.relative_to(tmp)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(tmp.rglob("*")) if p.is_file()}


def _check(make, case: Case, good: Path, tmp: Path, run) -> None:
    make(good, tmp)
    before = _snapshot(tmp)
    result = run(case.argv, tmp)
    assert_refused(result, case.names, case.code,
                   [Path(p.replace("{tmp}", str(tmp))) for p in case.not_written])
    lines = [line for line in (result.stdout + result.stderr).splitlines()
             if line.strip() and not line.startswith(("usage:", " "))]  # argparse's usage
    assert len(lines) == 1, "a refusal is one line:\n" + "\n".join(lines)
    assert _snapshot(tmp) == before, "a refused run changed or wrote files"


IN_PROCESS_CASES = ANALYZE_BAGS + ANALYZE_FLAGS + RECOVER_CASES + REPLAY_CASES + RECORDER_CASES
SUBPROCESS_CASES = [(m, c) for m, c in REPLAY_CASES + RECORDER_CASES if c.id in SUBPROCESS_IDS]


@pytest.mark.parametrize("make,case", IN_PROCESS_CASES, ids=[c.id for _, c in IN_PROCESS_CASES])
def test_refused_in_process(make, case, good_bag, tmp_path):
    _check(make, case, good_bag, tmp_path, run_in_process)


@pytest.mark.parametrize("make,case", SUBPROCESS_CASES, ids=[c.id for _, c in SUBPROCESS_CASES])
def test_refused_by_the_node_cli(make, case, good_bag, tmp_path, ros_domain):
    _check(make, case, good_bag, tmp_path, lambda argv, tmp: run_cli(
        argv, tmp, timeout=60, env={"ROS_DOMAIN_ID": str(ros_domain)}))


def test_the_corpus_is_large_enough():
    assert len(IN_PROCESS_CASES) >= 40
    assert len(SUBPROCESS_CASES) == len(SUBPROCESS_IDS)


# ------------------------------------------------------------------- what is not refused


def test_the_good_bag_is_accepted(good_bag, tmp_path):
    """The corpus' base bag analyses: the refusals above are the damage, not the bag."""
    shutil.copytree(good_bag, tmp_path / "bag")
    result = run_in_process(("analyze", "{tmp}/bag", "--out", "{tmp}/out", "--no-progress"),
                            tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out" / "metrics.json").is_file()


def test_recover_repairs_a_torn_bag_and_leaves_a_complete_one_alone(torn_bag, tmp_path):
    from lf_sim.bag.reader import BagReader
    bag = tmp_path / "bag"
    shutil.copytree(torn_bag, bag)
    result = run_in_process(("recover", "{tmp}/bag"), tmp_path)
    assert result.returncode == 0, result.stderr
    assert "recovered" in result.stdout and (bag / "bag_0.mcap.torn").is_file()
    with BagReader(bag) as r:
        assert r.message_count > 0
    before = _snapshot(tmp_path)
    again = run_in_process(("recover", "{tmp}/bag"), tmp_path)
    assert again.returncode == 0 and "nothing to do" in again.stdout, again.stdout
    assert _snapshot(tmp_path) == before


@pytest.mark.parametrize("cid,make", INVERTED_CHUNKS[1:4],
                         ids=[c for c, _ in INVERTED_CHUNKS[1:4]])
def test_recover_rebuilds_a_bag_with_a_damaged_chunk_from_the_readable_ones(cid, make, good_bag,
                                                                            tmp_path):
    """Footer intact, one chunk damaged: recover keeps the other chunks, says what it lost,
    keeps the damaged file; analyze then accepts the bag, and recover has nothing more to do."""
    from lf_sim.bag.reader import BagReader
    make(good_bag, tmp_path)
    with BagReader(tmp_path / "bag") as r:
        before = r.message_count
    result = run_in_process(("recover", "{tmp}/bag"), tmp_path)
    assert result.returncode == 0, result.stderr
    assert re.search(r"recovered \d+ messages .*\d+ of \d+ chunks damaged", result.stdout), \
        result.stdout
    assert (tmp_path / (MCAP + ".torn")).is_file()
    with BagReader(tmp_path / "bag") as r:
        r.check_chunks()
        assert 0 < r.message_count < before
    analysed = run_in_process(("analyze", "{tmp}/bag", "--out", "{tmp}/out", "--no-progress"),
                              tmp_path)
    assert analysed.returncode == 0, analysed.stderr
    again = run_in_process(("recover", "{tmp}/bag"), tmp_path)
    assert again.returncode == 0 and "nothing to do" in again.stdout, again.stdout


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_no_inverted_bytes_anywhere_make_a_traceback(compression, tmp_path):
    """Bytes inverted at offsets spread over the whole file (chunks, indexes, summary, footer):
    analyze's checks either accept the bag or refuse it cleanly, never a bug (exit 70)."""
    from lf_sim.bag.analysis import check_inputs
    write_good_bag(tmp_path / "good", compression=compression)
    data = next((tmp_path / "good").glob("*.mcap")).read_bytes()
    for k, at in enumerate(range(9, len(data) - 8, len(data) // 12)):
        bag = tmp_path / f"b{k}"
        shutil.copytree(tmp_path / "good", bag)
        bad = bytearray(data)
        bad[at:at + 16] = bytes(255 - b for b in bad[at:at + 16])
        next(bag.glob("*.mcap")).write_bytes(bytes(bad))
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            code = cli_main("analyze", lambda: check_inputs(bag, tmp_path / f"o{k}") and 0)
        assert code in (0, 2), f"offset {at}: exit {code}\n{err.getvalue()}"
        assert not (tmp_path / f"o{k}").exists()


def test_recover_rebuilds_a_damaged_metadata_yaml_from_a_complete_mcap(good_bag, tmp_path):
    from lf_sim.bag.reader import read_metadata
    _metadata(GARBAGE)(good_bag, tmp_path)
    result = run_in_process(("recover", "{tmp}/bag"), tmp_path)
    assert result.returncode == 0, result.stderr
    assert "metadata rebuilt" in result.stdout
    assert read_metadata(tmp_path / "bag") == read_metadata(good_bag)
    assert not (tmp_path / "bag" / "bag_0.mcap.torn").exists()


@pytest.mark.parametrize("cli,rules", [
    (replay_cli, ("--rate", "(> 0; default 1)", "(>= 0; default 0)", "--clock-hz",
                  "(>= 0 and <= 10000; default 100)", "(>= 0; default 1)", "finite", "recover",
                  "past the bag's end")),
    (recorder_cli, ("--depth", "(>= 1 and <= 1000000; default 1000)", "--chunk-size",
                    "--flush-period",
                    "(> 0; default 1.0)", "exists", "absolute topic name", "finite")),
    (analyze_cli, ("(>= 1; default 6)", "--out", "is a file", "--world", "recover")),
    (recover_cli, ("0-byte", "MCAP magic", "complete chunk", ".mcap.torn")),
], ids=["replay", "recorder", "analyze", "recover"])
def test_help_lists_the_rules(cli, rules):
    text = cli.build_parser().format_help()
    flat = " ".join(text.split())
    for rule in rules:
        assert rule in flat, f"--help does not state {rule!r}:\n{text}"


def test_help_is_what_the_command_prints(tmp_path):
    result = run_cli(REPLAY + ("--help",), tmp_path, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "(> 0; default 1)" in " ".join(result.stdout.split())
