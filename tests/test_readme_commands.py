"""The README's CLI reference runs as written.

The rule (also stated in the README's conventions):

* The section is the README's ``## CLI reference``, up to the next ``## `` heading.
* An example is a line of a code block (indented by four spaces, or inside a ``` fence) that
  starts with ``robosand `` (or ``$ robosand ``). ``&&`` chains commands, run in order; a
  trailing `` \\`` joins the next line; `` # `` starts the comment.
* A fenced ``toml`` block whose first line is ``# NAME.toml ...`` is the file NAME.toml: it is
  written into the folder when the walk reaches it.
* The comment says what the test expects: ``exit N`` (the last command's exit status; 0 without
  it); ``slow: ...; tested with OPTIONS`` (the options are appended: click keeps the last value
  of an option, so ``--grid 4mm`` replaces a grid given before); ``needs hardware`` or ``needs a
  ... scheduler`` (skipped, with the comment as the reason).
* A line with ``[optional]`` parts is a synopsis: not run; each ``--option`` of it must be an
  option of the command it names.
* Net F/T examples (``robosand ft ...``) read an RDT responder on loopback
  (tests/test_netft.py's): their ``--address`` is replaced by the responder's.

Every runnable example runs in order, through the installed ``robosand`` executable, in one
scratch folder; every failure is reported at the end (one drifting example does not hide the
others).
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
TIMEOUT_S = 180


@dataclass
class Example:
    line: int  # 1-based line in the README
    text: str  # as written (without the comment)
    comment: str = ""
    commands: list[list[str]] = field(default_factory=list)
    kind: str = "run"  # run | synopsis | skip | file
    expect: int = 0
    extra: list[str] = field(default_factory=list)  # "tested with" options
    reason: str = ""
    body: str = ""  # kind == "file": the file's text
    name: str = ""  # kind == "file": its name


def _split_comment(text: str) -> tuple[str, str]:
    m = re.search(r"\s#\s", text)
    return (text[:m.start()].rstrip(), text[m.end():].strip()) if m else (text.rstrip(), "")


def parse_examples(markdown: str, first_line: int = 1) -> list[Example]:
    """The examples of a piece of Markdown, by the rule of this module's docstring."""
    out: list[Example] = []
    lines = markdown.splitlines()
    i = 0
    fence: str | None = None  # the open fence's language
    fence_start = 0
    fence_body: list[str] = []
    while i < len(lines):
        raw = lines[i]
        n = first_line + i
        stripped = raw.strip()
        if stripped.startswith("```"):
            if fence is None:
                fence, fence_start, fence_body = stripped[3:].strip().lower(), n, []
            else:
                if fence == "toml" and fence_body and re.match(r"#\s*(\S+\.toml)\b", fence_body[0].strip()):
                    name = re.match(r"#\s*(\S+\.toml)\b", fence_body[0].strip()).group(1)
                    out.append(Example(fence_start, name, kind="file", name=name, body="\n".join(fence_body) + "\n"))
                fence = None
            i += 1
            continue
        if fence is not None:
            fence_body.append(raw)
            if fence not in ("", "sh", "shell", "bash", "console"):
                i += 1
                continue
        elif not raw.startswith("    "):
            i += 1
            continue
        text = stripped[2:] if stripped.startswith("$ ") else stripped
        if not text.startswith("robosand "):
            i += 1
            continue
        while text.endswith("\\") and i + 1 < len(lines):  # continuation lines
            i += 1
            text = text[:-1].rstrip() + " " + lines[i].strip()
        cmd, comment = _split_comment(text)
        ex = Example(n, cmd, comment)
        m = re.search(r"\bexit (?:status )?(\d+)\b", comment)
        if m:
            ex.expect = int(m.group(1))
        m = re.search(r"\btested with (.+?)\s*(?:[;)]|$)", comment)
        if m:
            ex.extra = shlex.split(m.group(1))
        m = re.search(r"\bneeds (hardware|a [^;]*scheduler[^;]*)", comment)
        if m:
            ex.kind, ex.reason = "skip", comment
        elif re.search(r"\[[^\]]*\]", cmd):
            ex.kind = "synopsis"
        ex.commands = [shlex.split(part) for part in cmd.split("&&")]
        for c in ex.commands:
            assert c and c[0] == "robosand", f"README line {n}: every part of a chain is a robosand command: {cmd!r}"
        out.append(ex)
        i += 1
    return out


def readme_examples() -> list[Example]:
    text = README.read_text()
    start = text.index("\n## CLI reference")
    end = text.index("\n## ", start + 5)
    first = text[:start + 1].count("\n") + 1
    return parse_examples(text[start + 1:end], first)


EXAMPLES = readme_examples()


def _robosand() -> list[str]:
    exe = Path(sys.executable).parent / "robosand"
    if exe.exists():
        return [str(exe)]
    found = shutil.which("robosand")
    return [found] if found else [sys.executable, "-m", "robosand.cli"]


# --------------------------------------------------------------------------------------------
# the rule itself


def test_the_rule_on_a_small_readme():
    md = "\n".join([
        "text robosand not-a-command",
        "",
        "    robosand model --speed 0.18 --json   # exit 2: something",
        "    robosand twin sweep s.csv && robosand identify plant s.csv",
        "    robosand demo [--quick]",
        "    robosand simulate target --ideal   # slow: 16 s; tested with --grid 4mm",
        "    robosand arm status   # needs hardware (franka-sim)",
        "    dask worker tcp://x:1",
        "```toml",
        "# study.toml",
        "[sweep]",
        "```",
        "```toml",
        "[not a file]",
        "```",
        "    robosand model \\",
        "        --rpm 5946",
    ])
    ex = parse_examples(md, 10)
    assert [(e.line, e.kind) for e in ex] == [(12, "run"), (13, "run"), (14, "synopsis"), (15, "run"), (16, "skip"),
                                             (18, "file"), (25, "run")]
    assert ex[0].expect == 2 and ex[0].commands == [["robosand", "model", "--speed", "0.18", "--json"]]
    assert ex[1].commands == [["robosand", "twin", "sweep", "s.csv"], ["robosand", "identify", "plant", "s.csv"]]
    assert ex[3].extra == ["--grid", "4mm"] and ex[3].expect == 0
    assert ex[4].reason == "needs hardware (franka-sim)"
    assert ex[5].name == "study.toml" and ex[5].body == "# study.toml\n[sweep]\n"
    assert ex[6].commands == [["robosand", "model", "--rpm", "5946"]]


def test_the_reference_has_its_examples():
    kinds = [e.kind for e in EXAMPLES]
    assert kinds.count("run") >= 60 and kinds.count("file") == 2
    every = [ln for ln in README.read_text().split("\n## CLI reference", 1)[1].split("\n## ", 1)[0].splitlines()
             if re.match(r"^ {4,}(\$ )?robosand ", ln)]
    assert len(every) == len([e for e in EXAMPLES if e.kind != "file"])  # none slipped past the parser


# --------------------------------------------------------------------------------------------
# synopses and skipped examples


def _command(words: list[str]):
    """The click command a command line names, and the words after it."""
    import click

    from robosand.cli import cli

    cmd, ctx = cli, click.Context(cli, info_name="robosand")
    rest = words[1:]
    while isinstance(cmd, click.Group) and rest and not rest[0].startswith("-"):
        sub = cmd.get_command(ctx, rest[0])
        if sub is None:  # a group that runs its default command on other words (sweep SPEC -> sweep run SPEC)
            sub = cmd.get_command(ctx, "run")
            if sub is None:
                break
            cmd, ctx = sub, click.Context(sub, info_name="run", parent=ctx)
            break
        cmd, ctx, rest = sub, click.Context(sub, info_name=rest[0], parent=ctx), rest[1:]
    return cmd, rest


@pytest.mark.parametrize("ex", [e for e in EXAMPLES if e.kind == "synopsis"], ids=lambda e: f"line{e.line}")
def test_synopsis_options_exist(ex):
    for words in ex.commands:
        cmd, rest = _command([w.strip("[]|") for w in words])
        opts = {o for p in cmd.params for o in (*p.opts, *p.secondary_opts)}
        named = {w.split("=")[0] for w in rest if w.startswith("--")}
        assert named, f"README line {ex.line}: a synopsis without options"
        assert named <= opts, f"README line {ex.line}: {sorted(named - opts)} are not options of {cmd.name}"


@pytest.mark.parametrize("ex", [e for e in EXAMPLES if e.kind == "skip"], ids=lambda e: f"line{e.line}")
def test_examples_that_need_hardware(ex):
    for words in ex.commands:  # what can be checked without the hardware: the options exist
        cmd, rest = _command(words)
        opts = {o for p in cmd.params for o in (*p.opts, *p.secondary_opts)}
        assert {w for w in rest if w.startswith("--")} <= opts, f"README line {ex.line}"
    pytest.skip(f"README line {ex.line}: {ex.reason}")


# --------------------------------------------------------------------------------------------
# every runnable example, in order


def test_every_example_runs_as_documented(tmp_path):
    sys.path.insert(0, str(Path(__file__).parent))
    from test_netft import RdtResponder

    env = {**os.environ, "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy",
           "COLUMNS": "120"}
    exe = _robosand()
    failures: list[str] = []
    timings: list[tuple[float, int, str]] = []
    ran = 0
    for ex in EXAMPLES:
        if ex.kind == "file":
            (tmp_path / ex.name).write_text(ex.body)
            continue
        if ex.kind != "run":
            continue
        for k, words in enumerate(ex.commands):
            last = k == len(ex.commands) - 1
            args = list(words[1:]) + (ex.extra if last else [])
            responder = None
            if args[:1] == ["ft"] and "--address" in args:
                responder = RdtResponder(rate=2000.0, max_seconds=20.0)
                args[args.index("--address") + 1] = f"127.0.0.1:{responder.port}"
            t0 = time.perf_counter()
            try:
                p = subprocess.run(exe + args, cwd=tmp_path, env=env, stdin=subprocess.DEVNULL, capture_output=True,
                                   text=True, timeout=TIMEOUT_S)
                code, err = p.returncode, p.stderr.strip()
            except subprocess.TimeoutExpired:
                code, err = None, f"no answer within {TIMEOUT_S} s"
            finally:
                if responder is not None:
                    responder.close()
            timings.append((time.perf_counter() - t0, ex.line, " ".join(["robosand", *args])))
            ran += 1
            want = ex.expect if last else 0
            if code != want:
                failures.append(f"README line {ex.line}: `{' '.join(['robosand', *args])}` exited {code}, "
                                f"the README says {want}: {err.splitlines()[-1] if err else '(no message)'}")
                break
            if want == 2:
                lines = err.splitlines()
                if len(lines) != 1 or "Traceback" in err:
                    failures.append(f"README line {ex.line}: a refusal is one line on stderr, got {len(lines)}")
    slowest = sorted(timings, reverse=True)[:8]
    print(f"\n{ran} README commands in {sum(t for t, _, _ in timings):.1f} s; slowest:")
    for t, line, cmd in slowest:
        print(f"  {t:6.2f} s  line {line}: {cmd}")
    assert not failures, "\n".join(failures)
