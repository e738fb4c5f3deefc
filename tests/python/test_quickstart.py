"""The README's quick start runs to the end, pipelines and all (issue: quick start exits 141).

`scripts/quickstart.sh` ran `occwm inspect | head -n 12` under `set -o pipefail`: `head` closed
the pipe after 12 lines while `inspect` was still writing, `inspect` died of SIGPIPE and the
script exited 141 in 3 of 5 fresh runs. Two checks keep it from coming back:
- the script itself, run the way the README runs it (bash, `set -euo pipefail` from its own
  first lines), on a tiny split with the already built CLI (OCCWM_BIN skips install + build),
  must exit 0 and print every stage;
- no script in scripts/ pipes into a reader that may stop early (head, grep -q/-m, sed ...q).
"""
import os
import re
import subprocess
from pathlib import Path

REPO = Path(os.environ.get("OCCWM_SOURCE_DIR", Path(__file__).resolve().parents[2]))

# `cmd | head`, `| grep -q`, `| grep -m N`, `| sed -n 1,5p;5q`-style early readers.
EARLY_READER = re.compile(r"\|\s*(head\b|grep\s+(-\w*[qm]\w*)\b|sed\b[^|]*\bq\b|awk\b[^|]*\bexit\b)")


def occwm_bin() -> str:
    b = os.environ.get("OCCWM_BIN", str(REPO / "build" / "tools" / "cli" / "occwm"))
    assert Path(b).exists(), f"{b}: build the CLI first"
    return b


def test_no_script_pipes_into_an_early_reader():
    offenders = []
    for script in sorted((REPO / "scripts").glob("*.sh")) + [REPO / ".ci" / "run"]:
        for n, line in enumerate(script.read_text().splitlines(), 1):
            code = line.split("#", 1)[0] if not line.lstrip().startswith("#") else ""
            if EARLY_READER.search(code):
                offenders.append(f"{script.relative_to(REPO)}:{n}: {line.strip()}")
    assert not offenders, "pipelines that fail under pipefail when the reader stops early:\n" + \
        "\n".join(offenders)


def test_lint_catches_the_old_pipeline():
    # The check above must be able to fail: the line that broke the quick start is caught.
    assert EARLY_READER.search('"$occwm" inspect "$model" | head -n 12')
    assert EARLY_READER.search('dpkg-query -W "$p" | grep -q "ok installed"')
    assert not EARLY_READER.search('grep -E "a|b" "$log" | tail -2')


def test_quickstart_runs_to_the_end(tmp_path):
    env = dict(os.environ, OCCWM_BIN=occwm_bin(), DATA=str(tmp_path / "data"), SPLIT="tiny",
               VIEW_DATA=str(tmp_path / "data-view"),
               OUT=str(tmp_path / "out"), BENCH_REPS="1")
    r = subprocess.run(["bash", str(REPO / "scripts" / "quickstart.sh")], env=env, cwd=REPO,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=900)
    assert r.returncode == 0, f"exit {r.returncode}\nstdout:\n{r.stdout[-4000:]}\nstderr:\n{r.stderr[-4000:]}"
    for stage in ["== statistics", "== the default model", "== next on tiny val",
                  "== autoregressive on tiny val", "== next on the tiny-view track",
                  "== autoregressive on the tiny-view track", "== forecasting", "== latency",
                  "== quick start done"]:
        assert stage in r.stdout, f"stage {stage!r} missing from the quick start's output"
    assert "checksum" in r.stdout and "(verified)" in r.stdout
    assert any((tmp_path / "out").rglob("*.png")), "no renders written"
