#!/usr/bin/python3
"""Adds a trail_bench_profile run to an existing bench-suite output, exactly as bench-suite
does when DIR/profile/ exists at the end of its runs: profile.md replaces the "Not in this
run" placeholder (or an earlier profile) in suite.md, profile.json becomes suite.json's
"profile" entry, and the goals table gains the speed goals at the profile's setting (one
estimator on an idle machine) beside the suite's own (bench-suite itself, finding
DIR/profile/, includes the section but not those rows: run this script after it either way).

  build/bench/profile/trail_bench_profile --out DIR/profile   # after (not during) the suite
  scripts/suite-add-profile.py DIR

Useful because the profile's timings are only meaningful on an otherwise idle machine, so it
runs after the suite rather than beside it.
"""
import json
import pathlib
import re
import sys


GOAL_TAG = "(Profile: idle machine,"


def add_profile_goals(md: str, suite: dict) -> str:
    """The speed goals at the target's setting (one estimator on an otherwise idle machine, the
    profile's 20k-point scaling row) beside the suite's own Table 5 rows, in suite.md's goals
    table and suite.json's goals; an earlier profile's rows are replaced."""
    prof = suite["profile"]
    rows = [r for r in prof.get("scaling", {}).get("points", []) if r.get("points") == 20000]
    if not rows:
        return md
    r = rows[0]
    threads = prof.get("estimator_threads", "?")
    setting = f"{GOAL_TAG} {threads} estimator threads)"
    goals = [
        (f"median total per scan, 20k raw points, >= 1500 plane matches {setting}",
         f"{r['total_median_ms']:.2f} ms ({r['plane_matches_median']} matches)", "<= 5 ms",
         r["total_median_ms"] <= 5.0 and r["plane_matches_median"] >= 1500),
        (f"median reweighting per scan {setting}", f"{r['reweight_median_ms']:.3f} ms", "<= 0.2 ms",
         r["reweight_median_ms"] <= 0.2),
    ]
    suite["goals"] = [g for g in suite.get("goals", []) if GOAL_TAG not in g.get("goal", "")]
    suite["goals"] += [{"goal": w, "value": v, "target": t, "met": ok} for w, v, t, ok in goals]
    lines = [line for line in md.split("\n") if not (line.startswith("| ") and GOAL_TAG in line)]
    text = [f"| {w} | {v} | {t} | {'met' if ok else '**missed**'} |" for w, v, t, ok in goals]
    # After the last row of the goals table.
    try:
        start = next(i for i, line in enumerate(lines) if line.startswith("### Goals"))
    except StopIteration:
        return "\n".join(lines)
    end = start + 1
    while end < len(lines) and not lines[end].startswith("|"):
        end += 1
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    return "\n".join(lines[:end] + text + lines[end:])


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
    md = add_profile_goals(md, suite)
    md_path.write_text(md)
    js_path.write_text(json.dumps(suite, indent=2) + "\n")
    print(f"suite-add-profile: added {prof_md} to {md_path} and {js_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
