"""Hostile YAML for the experiments' readers: scenario files, controller files, the
scenario node's parameter file and a bag's run.yaml (resolve_scenario). Each refuses
billion laughs, deep nesting, huge arrays and huge files with a one-line ScenarioError
naming the file; a seeded fuzz of byte flips and cuts of a valid file either parses or
raises ScenarioError, never anything else."""

from __future__ import annotations

import random
from collections.abc import Callable
from pathlib import Path

import pytest

from experiments.player import load_node_parameters
from experiments.scenario import ScenarioError
from experiments.scenario_file import load_controller_file, load_scenario, resolve_scenario

REPO = Path(__file__).resolve().parents[3]
SMOKE = REPO / "src" / "experiments" / "config" / "scenarios" / "smoke.yaml"
NODE_PARAMS = REPO / "src" / "experiments" / "config" / "scenario_node.yaml"
FUZZ_CASES = 150  # per reader; fixed seed


def _laughs() -> str:
    lines = ["l0: &l0 [" + ", ".join(["lol"] * 10) + "]"]
    lines += [f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]" for i in range(1, 9)]
    return "\n".join(lines) + "\n"


#: name -> hostile text
HOSTILE = {
    "billion-laughs": _laughs(),
    "nesting-10k": "a: " + "[" * 10_000 + "]" * 10_000 + "\n",
    "block-nesting-10k": "a:\n  " + "- " * 10_000 + "x\n",
    "array-60k": "a: [" + "0, " * 60_000 + "0]\n",
    "recursive-alias": "name: &a {name: *a}\n",
}


def _run_yaml(body: str) -> str:
    return "# run.yaml\nscenario:\n" + "".join(f"  {line}\n" for line in body.splitlines())


#: reader name -> (file name, text wrapper, reader)
READERS: dict[str, tuple[str, Callable[[str], str], Callable[[Path], object]]] = {
    "scenario": ("s.yaml", lambda t: t, load_scenario),
    "controller": ("c.yaml", lambda t: t, load_controller_file),
    "scenario_node params": ("p.yaml", lambda t: t, load_node_parameters),
    "run.yaml": ("run.yaml", _run_yaml, resolve_scenario),
}


@pytest.mark.parametrize("kind", sorted(HOSTILE))
@pytest.mark.parametrize("reader", sorted(READERS))
def test_hostile_yaml_is_refused_in_one_line_naming_the_file(tmp_path, reader, kind):
    name, wrap, read = READERS[reader]
    path = tmp_path / name
    path.write_text(wrap(HOSTILE[kind]), encoding="utf-8")
    with pytest.raises(ScenarioError) as err:
        read(path)
    message = str(err.value)
    assert message.startswith(str(path)) and "\n" not in message
    assert any(word in message for word in ("nodes", "nested", "nesting", "recursive")), message


@pytest.mark.parametrize("reader", sorted(READERS))
def test_a_file_larger_than_the_limit_is_refused_unread(tmp_path, reader):
    """A sparse 16 GiB file: refused after reading at most the limit."""
    name, _, read = READERS[reader]
    path = tmp_path / name
    with open(path, "wb") as fh:
        fh.write(b"a: 1\n")
        fh.truncate(16 << 30)
    with pytest.raises(ScenarioError, match=r"longer than \d+ bytes"):
        read(path)


def mutate(data: bytes, rng: random.Random) -> bytes:
    """One seeded damage: flipped bytes, a cut, inserted bytes or a repeated slice."""
    buf = bytearray(data)
    kind = rng.randrange(4)
    if kind == 0:
        for _ in range(rng.randint(1, 4)):
            buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
    elif kind == 1:
        del buf[rng.randrange(len(buf)):]
    elif kind == 2:
        at = rng.randrange(len(buf))
        buf[at:at] = bytes(rng.choice(b"[]{}&*!:-,'\"#|>\n \t\x00\xff") for _ in range(
            rng.randint(1, 8)))
    else:
        a = rng.randrange(len(buf))
        b = min(len(buf), a + rng.randint(1, 64))
        buf[b:b] = buf[a:b] * rng.randint(1, 50)
    return bytes(buf)


@pytest.mark.parametrize("reader", sorted(READERS))
def test_fuzzed_files_parse_or_raise_scenario_error(tmp_path, reader):
    name, wrap, read = READERS[reader]
    if reader == "scenario_node params":
        valid = NODE_PARAMS.read_text(encoding="utf-8").replace("exp2_constrained", str(SMOKE))
    elif reader == "controller":
        valid = "name: a\ntype: epsac\nparams: {strategy: selfish, constraints: clipping}\n"
    else:
        valid = wrap(SMOKE.read_text(encoding="utf-8"))
    path = tmp_path / name
    path.write_text(valid, encoding="utf-8")
    read(path)  # the seed file itself is valid
    rng = random.Random(f"hostile-{reader}")
    refused = 0
    for case in range(FUZZ_CASES):
        path.write_bytes(mutate(valid.encode("utf-8"), rng))
        try:
            read(path)
        except ScenarioError as err:
            refused += 1
            assert "\n" not in str(err), f"case {case}: {err}"
    assert 0 < refused <= FUZZ_CASES
