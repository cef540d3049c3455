"""``graspapp schema``: the JSON Schema of task files, for editor completion."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from app.cli_io import write_output
from trees.task_model import Document


def task_schema() -> dict:
    schema = Document.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "graspapp task file"
    # A single file holds only some sections; the rest come from includes.
    schema.pop("required", None)
    return schema


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("schema", help="write the task-file JSON Schema",
                       description="Write the JSON Schema of task and library files. Task files "
                       "start with '# yaml-language-server: $schema=...' so editors use it.")
    p.add_argument("-o", "--output", type=Path, help="write to this file (default: stdout)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    text = json.dumps(task_schema(), indent=2) + "\n"
    if args.output:
        write_output(args.output, "-o", text)
        print(f"wrote {args.output}")
    else:
        print(text, end="")
    return 0
