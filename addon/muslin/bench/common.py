"""What every `muslin bench <target>` shares: a progress logger, and the measure / print / JSON tail."""
from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Callable


def make_logger(target: str) -> Callable[[str], None]:
    """A stderr logger that stamps each message with the seconds since the benchmark started."""
    start = time.perf_counter()

    def log(message: str) -> None:
        print(f"[bench {target} {time.perf_counter() - start:6.1f} s] {message}", file=sys.stderr, flush=True)

    return log


def run_and_report(target: str, args: argparse.Namespace, measure: Callable[[], dict],
                   format_report: Callable[[dict], str]) -> int:
    """Runs `measure()`, prints its report, writes JSON if `args.json`; returns the exit status."""
    start = time.perf_counter()
    try:
        result = measure()
    except KeyboardInterrupt:
        print(f"muslin bench {target}: interrupted", file=sys.stderr)
        return 130
    result["meta"]["wall_seconds"] = time.perf_counter() - start
    print(format_report(result))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value
