"""The README's CLI reference runs as written.

The rule (also stated in the README's conventions):

* The section is the README's ``## CLI reference``, up to the next ``## `` heading.
* An example is a line of a code block (indented by four spaces, or inside a ``` fence) that
  starts with ``robosand `` (or ``$ robosand ``). ``&&`` chains commands, run in order; a
  trailing `` \\`` joins the next line; `` # `` starts the comment.
* A fenced ``toml`` block whose first line is ``# NAME.toml ...`` is the file NAME.toml: it is
  written into the folder when the walk reaches it.
* The comment says what the test expects: ``exit N`` (the last command's exit status; 0 without
  it; ``exit N: MESSAGE``: MESSAGE is on its stderr); ``slow: ...; tested with OPTIONS`` (the options are appended: click keeps the last value
  of an option, so ``--grid 4mm`` replaces a grid given before); ``needs hardware`` or ``needs a
  ... scheduler`` (skipped, with the comment as the reason).
* A line with ``[optional]`` parts is a synopsis: not run; each ``--option`` of it must be an
  option of the command it names.
* Net F/T examples (``robosand ft ...``) read an RDT responder on loopback
  (tests/test_netft.py's): their ``--address`` is replaced by the responder's.

Every runnable example runs in order in one scratch folder, through the installed CLI: the
``robosand`` console script's entry point (``robosand.cli:main``, found through the package's
metadata, as the script finds it), called in one child process for all examples, so that numpy,
scipy and matplotlib are imported once: as one process per example the imports alone cost about
40 s of CPU. ``test_the_installed_script_runs`` runs the executable itself. Every failure is
reported at the end (one drifting example does not hide the others).
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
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
    message: str = ""  # "exit N: MESSAGE": on stderr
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
        m = re.search(r"\bexit (?:status )?(\d+)\b(?::\s*(.+))?", comment)
        if m:
            ex.expect, ex.message = int(m.group(1)), (m.group(2) or "").strip()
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
    assert ex[0].expect == 2 and ex[0].message == "something" and ex[0].commands == [["robosand", "model", "--speed", "0.18", "--json"]]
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


RUNNER = r"""
import contextlib, io, json, os, resource, sys, time
from importlib.metadata import entry_points
main = entry_points(group="console_scripts", name="robosand")[0].load()  # what the robosand script runs
out = os.fdopen(int(sys.argv[1]), "w", buffering=1)
def cpu():
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime
for line in sys.stdin:
    args = json.loads(line)
    so, se = io.StringIO(), io.StringIO()
    c0, t0 = cpu(), time.perf_counter()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        try:
            code = main(args)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException as exc:
            code, _ = None, print(f"{type(exc).__name__}: {exc}", file=sys.stderr)
    out.write(json.dumps({"code": code, "stderr": se.getvalue(), "stdout": so.getvalue()[-2000:],
                          "cpu": cpu() - c0, "wall": time.perf_counter() - t0}) + "\n")
"""


class Runner:
    """One child process that runs robosand command lines through the console script's entry point."""

    def __init__(self, cwd: Path, env: dict):
        r, w = os.pipe()
        self.proc = subprocess.Popen([sys.executable, "-c", RUNNER, str(w)], cwd=cwd, env=env, pass_fds=(w,),
                                     stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                     text=True)
        os.close(w)
        self.results = os.fdopen(r)

    def run(self, args: list[str], timeout: float) -> dict:
        import json
        import select

        self.proc.stdin.write(json.dumps(args) + "\n")
        self.proc.stdin.flush()
        ready, _, _ = select.select([self.results], [], [], timeout)
        line = self.results.readline() if ready else ""
        if not line:
            self.close()
            return {"code": None, "stderr": f"no answer within {timeout:.0f} s (or the process died)", "cpu": 0.0,
                    "wall": timeout}
        return json.loads(line)

    def close(self):
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def test_the_installed_script_runs(tmp_path):
    """The executable itself, once: the first runnable example of the reference, and --help."""
    exe = _robosand()
    first = next(e for e in EXAMPLES if e.kind == "run")
    for args in (first.commands[0][1:], ["--help"]):
        p = subprocess.run(exe + args, cwd=tmp_path, capture_output=True, text=True, timeout=60)
        assert p.returncode == first.expect if args != ["--help"] else p.returncode == 0, p.stderr


def test_every_example_runs_as_documented(tmp_path):
    sys.path.insert(0, str(Path(__file__).parent))
    from test_netft import RdtResponder

    env = {**os.environ, "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy",
           "COLUMNS": "120"}
    runner = Runner(tmp_path, env)
    failures: list[str] = []
    timings: list[tuple[float, int, str]] = []
    ran, wall = 0, 0.0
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
            try:
                res = runner.run(args, TIMEOUT_S)
            finally:
                if responder is not None:
                    responder.close()
            code, err = res["code"], res["stderr"].strip()
            if runner.proc.poll() is not None:  # it hung or died: a fresh one for the rest
                runner = Runner(tmp_path, env)
            timings.append((res["cpu"], ex.line, " ".join(["robosand", *args])))
            wall += res["wall"]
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
            if last and ex.message and ex.message not in err:
                failures.append(f"README line {ex.line}: stderr does not say {ex.message!r}: {err!r}")
    runner.close()
    slowest = sorted(timings, reverse=True)[:8]
    print(f"\n{ran} README commands: {sum(t for t, _, _ in timings):.1f} s of CPU, {wall:.1f} s of wall time; "
          "the most CPU:")
    for t, line, cmd in slowest:
        print(f"  {t:6.2f} s  line {line}: {cmd}")
    assert not failures, "\n".join(failures)
