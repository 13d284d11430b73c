#!/usr/bin/env python3
"""Longest functions in the library code (not tests): `fn` bodies by brace matching.

usage: tools/longest/longest.py [REPO_DIR] [--top N]
Prints the N longest functions (lines from `fn` to its closing brace), and the
count of functions over 60 and over 100 lines. Test modules (`#[cfg(test)]`
blocks, `tests.rs`, `tests/` folders) are left out: the figure is about the code
a reader carries on. Strings and comments are skipped when matching braces.
"""
import os
import re
import sys

FN = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?(extern\s+\"C\"\s+)?fn\s+(\w+)")


def strip(line, state):
    """The line with strings, chars and comments blanked; state carries block comments."""
    out, i, n = [], 0, len(line)
    while i < n:
        if state["block"]:
            j = line.find("*/", i)
            if j < 0:
                return "".join(out), state
            state["block"], i = False, j + 2
            continue
        c = line[i]
        if line.startswith("//", i):
            break
        if line.startswith("/*", i):
            state["block"], i = True, i + 2
            continue
        if c == '"':
            j = i + 1
            while j < n and line[j] != '"':
                j += 2 if line[j] == "\\" else 1
            i = j + 1
            continue
        if c == "'" and re.match(r"'(\\.|[^\\'])'", line[i:]):
            i += len(re.match(r"'(\\.|[^\\'])'", line[i:]).group(0))
            continue
        out.append(c)
        i += 1
    return "".join(out), state


def functions(path):
    lines = open(path, encoding="utf-8").read().split("\n")
    state = {"block": False}
    clean = []
    for line in lines:
        s, state = strip(line, state)
        clean.append(s)
    found, skip_until = [], -1
    for i, line in enumerate(clean):
        if i < skip_until:
            continue
        if re.match(r"^\s*#\[cfg\(test\)\]", lines[i]):
            skip_until = block_end(clean, i + 1) or i
            continue
        m = FN.match(line)
        if not m:
            continue
        end = block_end(clean, i)
        if end is not None:
            found.append((end - i + 1, path, i + 1, m.group(7)))
    return found


def block_end(clean, start):
    """Index of the line closing the first brace block opened at or after start (None for `fn f();`)."""
    depth, opened = 0, False
    for j in range(start, len(clean)):
        for c in clean[j]:
            if c == "{":
                depth, opened = depth + 1, True
            elif c == "}":
                depth -= 1
                if opened and depth == 0:
                    return j
            elif c == ";" and not opened and depth == 0:
                return None
    return None


def main():
    args = sys.argv[1:]
    top = 15
    if "--top" in args:
        k = args.index("--top")
        top = int(args[k + 1])
        del args[k : k + 2]
    repo = args[0] if args else "."
    all_fns = []
    for root in ("src", "runtime/src", "runtime/capi/src"):
        for d, dirs, files in os.walk(os.path.join(repo, root)):
            dirs[:] = [x for x in dirs if x != "tests"]
            for f in files:
                if f.endswith(".rs") and f != "tests.rs":
                    all_fns += functions(os.path.join(d, f))
    all_fns.sort(reverse=True)
    for n, path, line, name in all_fns[:top]:
        print(f"{n:5} {os.path.relpath(path, repo)}:{line} {name}")
    print(f"functions: {len(all_fns)}; over 60 lines: {sum(1 for f in all_fns if f[0] > 60)}; "
          f"over 100 lines: {sum(1 for f in all_fns if f[0] > 100)}")


if __name__ == "__main__":
    main()
