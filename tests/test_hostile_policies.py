"""Policy files made to hurt the reader: each is refused in one line that names the file, within 2 s
and 300 MB of memory, before anything is built from it; and policies that would play nonsense (NaN
weights, a zero input span, another env's network, another algorithm) are refused, not played."""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from mjcyl.cli import main
from mjcyl.control.policy_file import MAX_MEMBER_BYTES, UnsafePolicyError, read_policy
from mjcyl.control.shipped import shipped_policy
from mjcyl.control.trained import load_policy

H2V = math.pi / 2


def rewrite(target: Path, change, source: Path | None = None) -> Path:
    """A copy of a shipped policy (h2v's DQN) with change(name, bytes) -> bytes | None on each member."""
    with zipfile.ZipFile(source or shipped_policy("h2v")) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            content = change(name, old.read(name))
            if content is not None:
                new.writestr(name, content)
    return target


def with_data(target: Path, edit, source: Path | None = None) -> Path:
    """A copy whose `data` JSON is edit(data) (edited in place)."""

    def change(name: str, content: bytes) -> bytes:
        if name != "data":
            return content
        data = json.loads(content)
        edit(data)
        return json.dumps(data).encode()

    return rewrite(target, change, source)


def with_weights(target: Path, edit, source: Path | None = None) -> Path:
    """A copy whose weights are edit(state) (a dict of tensors, edited in place)."""

    def change(name: str, content: bytes) -> bytes:
        if name != "policy.pth":
            return content
        state = torch.load(io.BytesIO(content), weights_only=True)
        edit(state)
        buffer = io.BytesIO()
        torch.save(state, buffer)
        return buffer.getvalue()

    return rewrite(target, change, source)


def write_zeros(archive: zipfile.ZipFile, name: str, size: int) -> None:
    """A deflated member of `size` zero bytes, streamed: a few MB in memory however large."""
    info = zipfile.ZipInfo(name)
    info.compress_type = zipfile.ZIP_DEFLATED
    with archive.open(info, "w", force_zip64=True) as f:
        chunk = bytes(2**22)
        for _ in range(size // len(chunk)):
            f.write(chunk)


def deflated(target: Path, member: str, size: int, declared: int | None = None) -> Path:
    """A copy in which `member` is `size` deflated zeros; `declared` rewrites the size the central
    directory gives (a lie: zipfile trusts it)."""
    with zipfile.ZipFile(shipped_policy("h2v")) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            if name == member:
                write_zeros(new, name, size)
            else:
                new.writestr(name, old.read(name))
    if declared is not None:
        raw = bytearray(target.read_bytes())
        with zipfile.ZipFile(target) as archive:
            entry = archive.start_dir
        while True:  # the central directory's entry of `member`
            length = int.from_bytes(raw[entry + 28 : entry + 30], "little")
            if raw[entry + 46 : entry + 46 + length].decode() == member:
                break
            entry = raw.index(b"PK\x01\x02", entry + 4)
        raw[entry + 24 : entry + 28] = declared.to_bytes(4, "little")  # its uncompressed size
        target.write_bytes(bytes(raw))
    return target


def compressed_weights(target: Path, size: int) -> Path:
    """policy.pth with a storage record deflated inside it: torch.load inflates it to what it declares."""

    def change(name: str, content: bytes) -> bytes:
        if name != "policy.pth":
            return content
        inner = zipfile.ZipFile(io.BytesIO(content))
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w") as new:
            for info in inner.infolist():
                if info.filename.endswith("/data/0"):
                    write_zeros(new, info.filename, size)
                else:
                    new.writestr(info, inner.read(info.filename))
        return buffer.getvalue()

    return rewrite(target, change)


def hostile_files(folder: Path) -> dict[str, Path]:
    """The issue's files that took gigabytes before they were refused, and their kin."""
    td3 = shipped_policy("h2v", "td3")

    def arch(widths):
        return lambda data: data["policy_kwargs"].update(net_arch=widths)

    def critics(data):
        data["policy_kwargs"]["n_critics"] = 100_000

    return {
        "wide": with_data(folder / "wide.zip", arch([65536, 65536])),
        "wide-32k": with_data(folder / "wide-32k.zip", arch([32768, 32768])),
        "deep": with_data(folder / "deep.zip", arch([4096] * 300)),
        "large-within-caps": with_data(folder / "large.zip", arch([4096] * 16)),  # 250 M numbers, 68 k in the file
        "critics": with_data(folder / "critics.zip", critics, td3),
        "compressed-record": compressed_weights(folder / "record.zip", 256 * 2**20),
        "declares-200-MB": deflated(folder / "declares.zip", "policy.pth", 256 * 2**20, declared=200 * 2**20),
        "declares-under-the-bound": deflated(folder / "under.zip", "policy.pth", 256 * 2**20, declared=2**20),
        "inflates-beyond-the-bound": deflated(folder / "bomb.zip", "data", 2 * MAX_MEMBER_BYTES),
    }


@pytest.fixture(scope="module")
def hostile(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The files, written once for the tests below (4 s of compressing)."""
    return hostile_files(tmp_path_factory.mktemp("hostile"))


READ = """
import json, math, resource, sys, time
from mjcyl.control.shipped import shipped_policy
from mjcyl.control.trained import load_policy
load_policy(shipped_policy("h2v", "td3"), "h2v", math.pi / 2)  # imports and first allocations done
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
results = {}
for name, path in json.loads(sys.argv[1]).items():
    start = time.perf_counter()
    try:
        load_policy(path, "h2v", math.pi / 2)
        error = None
    except Exception as exc:
        error = f"{type(exc).__name__}: {exc}"
    peak = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base) / 1024  # kB -> MB
    results[name] = {"seconds": time.perf_counter() - start, "error": error, "peak_mb": peak}
print(json.dumps(results))
"""


@pytest.mark.slow
def test_files_that_took_gigabytes_are_refused_in_one_line_within_2_s_and_300_mb(hostile):
    paths = {name: str(path) for name, path in hostile.items()}
    out = subprocess.run([sys.executable, "-c", READ, json.dumps(paths)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    results = json.loads(out.stdout.splitlines()[-1])
    for name, result in results.items():
        assert result["error"] is not None, f"{name} was read"
        error = result["error"]
        assert error.startswith(("ValueError", "UnsafePolicyError")) and "\n" not in error, (name, error)
        assert paths[name] in error, (name, error)  # it names the file
        assert result["seconds"] < 2.0, (name, result)
        # the peak is a high-water mark over the files in turn: each stayed under it
        assert result["peak_mb"] < 300, (name, result)


@pytest.mark.slow
def test_each_refusal_says_what_is_wrong(hostile):
    expected = {
        "wide": "at most 16 layers of 4096 units",
        "deep": "at most 16 layers",
        "large-within-caps": "do not fit the network",
        "critics": "n_critics 100000",
        "compressed-record": "compressed or oversized records",
        "declares-200-MB": "over 32 MB inflated",
        "declares-under-the-bound": "cannot be read",  # zipfile stops at the declared size: the CRC fails
        "inflates-beyond-the-bound": "over 32 MB inflated",
    }
    for name, words in expected.items():
        with pytest.raises(ValueError, match=words):
            read_policy(hostile[name])


def test_the_cli_says_one_line_for_every_damaged_or_mistyped_file(tmp_path, capsys):
    shipped = shipped_policy("h2v").read_bytes()
    damaged = bytearray(shipped)
    start = shipped.index(b"PK\x03\x04", shipped.index(b"policy.pth") - 40)
    damaged[start + 2000 : start + 2100] = bytes(100)  # inside policy.pth's stored bytes: the CRC fails
    (tmp_path / "damaged.zip").write_bytes(bytes(damaged))
    (tmp_path / "empty.zip").write_bytes(b"")
    (tmp_path / "truncated.zip").write_bytes(shipped[: len(shipped) // 2])
    mistyped = {
        "kwargs-a-string": lambda d: d.update(policy_kwargs="x"),
        "arch-a-number": lambda d: d["policy_kwargs"].update(net_arch=5),
        "arch-of-strings": lambda d: d["policy_kwargs"].update(net_arch=["64"]),
        "arch-of-flags": lambda d: d["policy_kwargs"].update(net_arch=[True]),
        "space-a-list": lambda d: d.update(observation_space=[]),
        "shape-a-string": lambda d: d["observation_space"].update(_shape="3"),
        "class-a-list": lambda d: d.update(policy_class=[1]),
        "actions-a-dict": lambda d: d["action_space"].update(n={}),
        "kwargs-of-a-list": lambda d: d["policy_kwargs"].update(features_extractor_kwargs=[1]),
        "data-a-list": lambda d: (d.clear(), d.update()),
    }
    for name, edit in mistyped.items():
        with_data(tmp_path / f"{name}.zip", edit)
    (tmp_path / "data-a-list.zip").unlink()
    rewrite(tmp_path / "data-a-list.zip", lambda name, content: b"[1, 2]" if name == "data" else content)
    unsupported = bytearray(shipped)
    with zipfile.ZipFile(shipped_policy("h2v")) as archive:
        entry = archive.start_dir  # the first central-directory entry: `data`'s
        assert archive.infolist()[0].filename == "data"
    unsupported[entry + 10 : entry + 12] = (9).to_bytes(2, "little")  # Deflate64: zipfile cannot inflate it
    (tmp_path / "unsupported.zip").write_bytes(bytes(unsupported))
    names = ["damaged", "empty", "truncated", "unsupported", *mistyped]
    for name in names:
        path = tmp_path / f"{name}.zip"
        rc = main(["evaluate", "--controller", "dqn", "--task", "h2v", "--policy", str(path), "--backend", "analytic"])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and len(err.splitlines()) == 1 and str(path) in err, (name, err)
        assert "Traceback" not in err and "unforeseen" not in err, (name, err)


def test_policies_that_would_play_nonsense_are_refused(tmp_path):
    def nan(state):
        state["q_net.q_net.0.weight"][0, 0] = float("nan")

    def inf(state):
        state["q_net.q_net.2.bias"][0] = float("inf")

    cases = {
        "nan": (with_weights(tmp_path / "nan.zip", nan), "NaN or infinite"),
        "inf": (with_weights(tmp_path / "inf.zip", inf), "NaN or infinite"),
        "zero-span": (
            with_data(tmp_path / "span.zip", lambda d: d["policy_kwargs"]["features_extractor_kwargs"].update(span=0)),
            "zero or negative",
        ),
        "negative-speed-scale": (
            with_data(
                tmp_path / "omega.zip",
                lambda d: d["policy_kwargs"]["features_extractor_kwargs"].update(omega_scale=-1.0),
            ),
            "zero or negative",
        ),
    }
    for name, (path, words) in cases.items():
        with pytest.raises(ValueError, match=words):
            load_policy(path, "h2v", H2V)
        assert name


def test_a_network_of_another_env_or_algorithm_is_refused(tmp_path):
    from stable_baselines3 import A2C, DQN

    cartpole = DQN("MlpPolicy", gym.make("CartPole-v1"), device="cpu")
    cartpole.save(tmp_path / "cartpole.zip")
    with pytest.raises(ValueError, match=r"observes \(4,\)|has 2 actions"):
        load_policy(tmp_path / "cartpole.zip", "h2v", H2V)

    def two_actions(state):
        for key in [k for k in state if k.endswith(".4.weight") or k.endswith(".4.bias")]:
            state[key] = state[key][:2].clone()

    two = with_weights(tmp_path / "two.zip", two_actions)
    two = with_data(tmp_path / "two-actions.zip", lambda d: d["action_space"].update(n=2), two)
    with pytest.raises(ValueError, match="has 2 actions; this env has 3"):
        load_policy(two, "h2v", H2V)
    space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
    env = gym.make("Pendulum-v1")
    env.observation_space, env.action_space = space, gym.spaces.Box(-1.0, 1.0, (1,), np.float32)  # mjcyl's spaces
    A2C("MlpPolicy", env, device="cpu").save(tmp_path / "a2c.zip")
    with pytest.raises(UnsafePolicyError, match="another algorithm than PPO"):
        load_policy(tmp_path / "a2c.zip", "h2v", H2V)


def test_the_shipped_policies_still_read(tmp_path):
    """The bounds sit well above what the project's own policies need (the caps' margin)."""
    from mjcyl.control.policy_file import parameter_count
    from mjcyl.control.shipped import policies_folder

    for path in sorted(policies_folder().glob("*.zip")):
        safe = read_policy(path)
        network = safe.q_net if hasattr(safe, "q_net") else safe.policy
        assert parameter_count(safe.spec) == sum(p.numel() for p in network.parameters()), path.name
        with zipfile.ZipFile(path) as archive:
            assert archive.getinfo("policy.pth").file_size < MAX_MEMBER_BYTES / 10
