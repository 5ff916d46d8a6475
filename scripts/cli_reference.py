"""Write docs/cli.md: every command's --help, as the installed nbvplan prints it.

Usage: python scripts/cli_reference.py [--out docs/cli.md]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from typer.testing import CliRunner

from nbvplan.cli import app

COMMANDS = (["plan"], ["evaluate"], ["next"], ["capture"], ["generate", "houses"], ["train", "data"], ["train", "fit"], ["train", "all"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "cli.md")
    a = ap.parse_args()
    parts = ["# Command reference", "", "Every option of every command, as `nbvplan COMMAND --help` prints it.", ""]
    for cmd in COMMANDS:
        res = CliRunner().invoke(app, [*cmd, "--help"], terminal_width=100, env={"COLUMNS": "100"})
        if res.exit_code != 0:
            raise SystemExit(f"nbvplan {' '.join(cmd)} --help failed: {res.output}")
        parts += [f"## nbvplan {' '.join(cmd)}", "", "```text", res.stdout.rstrip(), "```", ""]
    tmp = a.out.with_name(f".{a.out.name}.tmp")
    tmp.write_text("\n".join(parts))
    tmp.replace(a.out)
    print(f"-> {a.out}")


if __name__ == "__main__":
    main()
