#!/usr/bin/env python3
"""The architecture's checkable invariants (ARCHITECTURE.md, "Invariants"), run by .ci/run.

1. Dependencies point down: every crate depends (normal, build and dev dependencies alike) only on
   crates earlier in LAYERS.
2. Only the listed crates touch files, and in them only the listed files.
3. Results reach disk only through the one atomic write: outside zing3d-io no library or binary code
   writes, creates, renames or copies files (test code is exempt; SQLite writes its own file in the store).

Test code is exempt: files named tests.rs, tests/ and benches/ folders, and everything from a file's
first `#[cfg(test)]` on (tests sit at the bottom of a file). Comments are ignored.
Exits 1 with one line per violation.
"""

import pathlib
import re
import sys
import tomllib

ROOT = pathlib.Path(__file__).resolve().parent.parent
CRATES = ROOT / "crates"

# Lowest first. A crate may use only crates before it.
LAYERS = [
    "zing3d-io",
    "zing3d-vocab",
    "zing3d-testdata",
    "zing3d-store",
    "zing3d-geometry",
    "zing3d-ros",
    "zing3d-scene2d",
    "zing3d-datasets",
    "zing3d-graph",
    "zing3d-vlm",
    "zing3d-mapping",
    "zing3d-eval",
    "zing3d-viewer",
    "zing3d-query",
    "zing3d-pipeline",
    "zing3d-synth",
    "zing3d-server",
    "zing3d-cli",
    "zing3d-python",
]

# Crates that may touch files (None: any of their source files; else only these files).
TOUCH_FILES = {
    "zing3d-io": None,  # the atomic write
    "zing3d-datasets": None,  # the readers
    "zing3d-pipeline": None,  # the build's result files, checkpoints
    "zing3d-vlm": ["src/replay.rs", "src/cache.rs", "src/config.rs"],  # replays, the cache, its settings
    "zing3d-synth": None,  # the synthetic datasets it writes, their truth and answers
    "zing3d-store": None,  # its SQLite file
    "zing3d-eval": None,  # reviewer ground truth and scene truth files
    "zing3d-mapping": ["src/config.rs"],  # its settings file
    "zing3d-server": ["src/lib.rs", "src/api.rs"],  # `--graph` and its map, once at start
    "zing3d-cli": None,
    "zing3d-python": None,  # the Python API's files: what the CLI's commands read and write
    "zing3d-testdata": None,
}

TOUCH = re.compile(r"std::fs::|\bfs::(read|write|create|remove|rename|copy|open)|\bFile::(open|create)\b|OpenOptions")
WRITE = re.compile(r"\bfs::(write|rename|copy)\s*\(|\bFile::create\s*\(|OpenOptions")


def code_lines(path):
    """(line number, code) of a source file's non-test code, comments stripped."""
    out = []
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if line.strip().startswith("#[cfg(test)]"):
            break
        code = line.split("//", 1)[0]
        if code.strip():
            out.append((n, code))
    return out


def main():
    problems = []
    index = {name: i for i, name in enumerate(LAYERS)}
    members = sorted(p.parent for p in CRATES.glob("*/Cargo.toml"))
    for crate in members:
        manifest = tomllib.loads((crate / "Cargo.toml").read_text(encoding="utf-8"))
        name = manifest["package"]["name"]
        if name not in index:
            problems.append(f"{name}: not in .ci/structure.py's LAYERS (add it where it belongs)")
            continue
        for table in ("dependencies", "dev-dependencies", "build-dependencies"):
            for dep in manifest.get(table, {}):
                if dep.startswith("zing3d-") and index.get(dep, len(LAYERS)) >= index[name]:
                    problems.append(f"{name}: {table} on {dep}, which is not below it")
        allowed = TOUCH_FILES.get(name, [])
        for path in sorted((crate / "src").rglob("*.rs")):
            if path.name == "tests.rs":
                continue
            rel = path.relative_to(crate).as_posix()
            for n, code in code_lines(path):
                where = f"{path.relative_to(ROOT)}:{n}"
                if TOUCH.search(code) and allowed is not None and rel not in allowed:
                    problems.append(f"{where}: {name} touches files ({code.strip()})")
                if WRITE.search(code) and name != "zing3d-io":
                    problems.append(f"{where}: writes a file outside zing3d_io::write_atomic ({code.strip()})")
    for p in problems:
        print(p)
    if problems:
        print(f"{len(problems)} structure violation(s); see ARCHITECTURE.md, Invariants", file=sys.stderr)
        return 1
    print(f"structure: {len(members)} crates, dependencies point down, file access as listed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
