#!/usr/bin/env python3
"""Checks the lock annotations (ABSL_GUARDED_BY and friends) with clang.

    scripts/check-thread-safety.py BUILD_DIR      (make thread-safety, and
                                                   the thread_safety_check
                                                   test of make test)

GCC ignores the annotations, so on their own they are comments. This parses
every translation unit of base/, core/, storage/, server/, client/ and bench/
that takes a lock (its .cc or its .h names absl::Mutex or an
ABSL_*LOCK*/GUARDED annotation) with clang++ -fsyntax-only -Wthread-safety
-Werror=thread-safety and the include paths and defines CMake gave the real
compiler (BUILD_DIR/compile_commands.json). A guarded member touched without
its mutex, a *Locked method called without it, or a lock left held fails.
absl::Mutex carries the capability annotations; std::mutex in libstdc++
does not, which is why locked code uses absl::Mutex.

First it checks itself: a snippet that reads a guarded member without its
mutex must fail with these flags, or the analysis is not running and the
check would pass anything.

Exit 0: clean; 1: a thread-safety warning (printed), or the snippet passed;
2: no clang++ (install
Debian's `clang`: scripts/bootstrap.sh does) or no compile_commands.json.
"""
import concurrent.futures
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile

FOLDERS = ("base", "core", "storage", "server", "client", "bench")
LOCKING = re.compile(r"absl::Mutex|ABSL_GUARDED_BY|ABSL_\w*LOCKS_\w*")
CANARY = """#include "absl/synchronization/mutex.h"
class Counter {
 public:
  int Read() { return value_; }  // no lock: the analysis must reject this
 private:
  absl::Mutex mutex_;
  int value_ ABSL_GUARDED_BY(mutex_) = 0;
};
int Use() { Counter c; return c.Read(); }
"""
# Flags that only concern code generation or GCC's warnings.
DROP = re.compile(r"^-(W|O|g|fPIC$|march=|mtune=)")


def takes_a_lock(source):
    stem, _ = os.path.splitext(source)
    for path in (source, stem + ".h"):
        try:
            with open(path, encoding="utf-8") as f:
                if LOCKING.search(f.read()):
                    return True
        except FileNotFoundError:
            pass
    return False


def clang_args(entry, clang, source=None):
    args = entry.get("arguments") or shlex.split(entry["command"])
    out = [clang]
    skip = False
    for arg in args[1:]:
        if skip:
            skip = False
            continue
        if arg in ("-o", "-c"):
            skip = arg == "-o"
            continue
        if arg == entry["file"] or DROP.match(arg):
            continue
        out.append(arg)
    return out + ["-fsyntax-only", "-Wthread-safety", "-Werror=thread-safety",
                  "-Wno-unknown-warning-option", source or entry["file"]]


def main():
    if len(sys.argv) != 2:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    build_dir = sys.argv[1]
    clang = shutil.which("clang++")
    if clang is None:
        print("check-thread-safety: clang++ not found (apt-get install clang)", file=sys.stderr)
        return 2
    try:
        with open(os.path.join(build_dir, "compile_commands.json"), encoding="utf-8") as f:
            entries = json.load(f)
    except OSError as e:
        print(f"check-thread-safety: {e}", file=sys.stderr)
        return 2
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    wanted = {}
    for entry in entries:
        rel = os.path.relpath(entry["file"], root)
        if rel.split(os.sep)[0] in FOLDERS and takes_a_lock(entry["file"]):
            wanted[rel] = entry  # one entry per file (a file may be in two targets)
    if not wanted:
        print("check-thread-safety: no locking translation unit found", file=sys.stderr)
        return 2

    first = next(iter(wanted.values()))
    with tempfile.NamedTemporaryFile("w", suffix=".cc") as canary:
        canary.write(CANARY)
        canary.flush()
        probe = subprocess.run(clang_args(first, clang, canary.name), cwd=first["directory"],
                               capture_output=True, text=True)
    if probe.returncode == 0 or "requires holding mutex" not in probe.stderr:
        print("check-thread-safety: clang accepted an unguarded read; the analysis is not "
              f"running with these flags:\n{probe.stderr}", file=sys.stderr)
        return 1

    def check(item):
        rel, entry = item
        done = subprocess.run(clang_args(entry, clang), cwd=entry["directory"],
                              capture_output=True, text=True)
        return rel, done.returncode, done.stderr

    failed = 0
    jobs = max(1, min(2, os.cpu_count() or 1))
    with concurrent.futures.ThreadPoolExecutor(jobs) as pool:
        for rel, code, stderr in pool.map(check, sorted(wanted.items())):
            if code != 0:
                failed += 1
                print(f"check-thread-safety: {rel}:\n{stderr}", file=sys.stderr)
    print(f"check-thread-safety: {len(wanted)} translation units, {failed} with warnings")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
