#!/usr/bin/python3
"""Adds a trail_bench_profile run to an existing bench-suite output, exactly as bench-suite
does when DIR/profile/ exists at the end of its runs: profile.md replaces the "Not in this
run" placeholder (or an earlier profile) in suite.md, profile.json becomes suite.json's
"profile" entry.

  build/bench/profile/trail_bench_profile --out DIR/profile   # after (not during) the suite
  scripts/suite-add-profile.py DIR

Useful because the profile's timings are only meaningful on an otherwise idle machine, so it
runs after the suite rather than beside it.
"""
import json
import pathlib
import re
import sys


def main() -> int:
    out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "out/suite")
    md_path, js_path = out / "suite.md", out / "suite.json"
    prof_md, prof_js = out / "profile" / "profile.md", out / "profile" / "profile.json"
    for p in (md_path, js_path, prof_md, prof_js):
        if not p.is_file():
            print(f"suite-add-profile: {p} not found", file=sys.stderr)
            return 1
    md = md_path.read_text()
    profile = prof_md.read_text()
    placeholder = re.compile(r"\n### Profile\n\nNot in this run:.*?\n(?=\n### |\Z)", re.S)
    if placeholder.search(md):
        md = placeholder.sub(lambda _: "\n" + profile.rstrip("\n") + "\n", md, count=1)
    elif "\n### Profile" in md:
        # A later profile run replaces the earlier one (its section runs to the next "### ").
        section = re.compile(r"\n### Profile.*?(?=\n### |\Z)", re.S)
        md = section.sub(lambda _: "\n" + profile.rstrip("\n") + "\n", md, count=1)
        print("suite-add-profile: replaced the profile section of suite.md", file=sys.stderr)
    else:
        md = md.rstrip("\n") + "\n\n" + profile
    suite = json.loads(js_path.read_text())
    suite["profile"] = json.loads(prof_js.read_text())
    md_path.write_text(md)
    js_path.write_text(json.dumps(suite, indent=2) + "\n")
    print(f"suite-add-profile: added {prof_md} to {md_path} and {js_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
