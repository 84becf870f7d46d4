"""Run every bench/bench_*.py, each writing its own JSON, then merge them into summary.json.

Benchmarks are whole measurements (medians, percentiles, ratios from one run), never timed tests.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out-dir", type=Path, default=HERE / "results")
    parser.add_argument("--only", nargs="*", default=None, help="benchmark names (e.g. solver montecarlo)")
    args = parser.parse_args()
    args.out_dir.mkdir(parents=True, exist_ok=True)
    scripts = sorted(HERE.glob("bench_*.py"))
    if args.only:
        scripts = [s for s in scripts if s.stem.removeprefix("bench_") in args.only]
    if not scripts:
        print("bench: no benchmarks found", file=sys.stderr)
        return 1
    summary: dict[str, object] = {
        "machine": {"python": platform.python_version(), "machine": platform.machine(), "node": platform.node()},
        "results": {},
    }
    failed = []
    for script in scripts:
        name = script.stem.removeprefix("bench_")
        out = args.out_dir / f"{name}.json"
        print(f"[bench] {name}", flush=True)
        proc = subprocess.run([sys.executable, str(script), "--out", str(out)])
        if proc.returncode != 0 or not out.exists():
            failed.append(name)
            continue
        summary["results"][name] = json.loads(out.read_text())  # type: ignore[index]
    (args.out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary, indent=2))
    if failed:
        print(f"bench: failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
