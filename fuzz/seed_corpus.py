#!/usr/bin/env python3
"""Fills fuzz/corpus/toml_{run,rve,drive,prep}/ with the repository's example configs, their
relative file paths rebased onto the TOML targets' scratch case directory (a quoted relative
value ending in .toml/.inp/.msh/.vtu/.png becomes ../examples/<dir>/<value>), so that the
examples' meshes and images resolve there. Run it once before `cargo fuzz run toml_*`; the hand
seeds of fuzz/seeds/toml_* are already written for the case directory."""
import os
import re
import sys

FUZZ = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(FUZZ)
FILE = re.compile(r'"([^"\n]*\.(?:toml|inp|msh|vtu|png))"')

# Example configs left out of the corpora: validating them takes 0.1-0.3 s uninstrumented
# (`multifrac check`: a 178 000-DOF model, the fibre RVE homogenized for the hierarchical links)
# and 10-60 s instrumented, so their mutations took most of a run's time (libFuzzer's slow-unit
# reports, 2026-12-16); the smaller examples reach the same config code.
SLOW = {"periodic_block/dns.toml", "fe2_vs_dns/dns.toml", "fibre_beam/beam.toml", "fibre_beam/beam_A15.toml"}


def kind(text):
    """The subcommand a config is for, from its tables (None: not a standalone config)."""
    if re.search(r"^\[analysis\]", text, re.M):
        return "run"
    if re.search(r"^\[geometry\]", text, re.M):
        return "prep"
    if re.search(r"^\[history\]", text, re.M):
        return "drive"
    if re.search(r"^mesh\s*=", text, re.M):
        return "rve"
    return None


def rebase(text, folder):
    def one(m):
        value = m.group(1)
        if value.startswith("/"):
            return m.group(0)
        return '"' + os.path.normpath(os.path.join("..", "examples", folder, value)) + '"'

    return FILE.sub(one, text)


def main():
    count = {}
    examples = os.path.join(REPO, "examples")
    for folder in sorted(os.listdir(examples)):
        d = os.path.join(examples, folder)
        if not os.path.isdir(d):
            continue
        for name in sorted(os.listdir(d)):
            if not name.endswith(".toml") or f"{folder}/{name}" in SLOW:
                continue
            with open(os.path.join(d, name), encoding="utf-8") as f:
                text = f.read()
            k = kind(text)
            if k is None:
                continue
            out = os.path.join(FUZZ, "corpus", "toml_" + k)
            os.makedirs(out, exist_ok=True)
            with open(os.path.join(out, f"ex_{folder}_{name}"), "w", encoding="utf-8") as f:
                f.write(rebase(text, folder))
            count[k] = count.get(k, 0) + 1
    for k in sorted(count):
        print(f"fuzz/corpus/toml_{k}: {count[k]} example configs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
