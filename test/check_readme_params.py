#!/usr/bin/env python3
"""README's parameter reference against the code and the shipped configuration.

Every parameter hand_ik_node reads (hand_ik/src/ros/*.cpp but retarget_*, and the tracker's
parameters: the entries of hand::forEachParameter's table in
hand_ik/include/hand_ik/hand/tracker_params.hpp, which config.cpp reads in one loop) has one
line in README.md's "Parameters" section, of the form

    - `~name` (type, default): meaning, unit.

and every default there equals config/hand_ik.yaml's value for the parameter; every
parameter of config/hand_ik.yaml is read by the node; neither lists an internal setting of
the tracker (the entries of hand::forEachInternalParameter, which the node does not read:
docs/method.md, "Internal settings"); every parameter hand_ik_retarget
reads (retarget_*.cpp) has such a line in README's retargeting section. Prints what
differs; exit 1 if any.
Usage: check_readme_params.py [REPO_ROOT]
"""
import pathlib
import re
import sys

import yaml

root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).parent.parent)
problems = []

# Parameters a node reads: the first string argument of the config helpers, and
# NodeHandle param/getParam/hasParam/searchParam calls on the private handle.
call = re.compile(r'\b[A-Za-z_]+\(\s*pnh_?\s*,\s*"([A-Za-z0-9_/]+)"')
member = re.compile(r'\bpnh_?\s*\.\s*(?:param|getParam|hasParam|searchParam)\s*(?:<[^>]*>)?\(\s*"([A-Za-z0-9_/]+)"')


def params_read(sources):
    read = set()
    for src in sources:
        text = src.read_text()
        for rx in (call, member):
            for m in rx.finditer(text):
                name = m.group(1).rstrip("/")
                if name == "markers" or name.startswith("markers/"):
                    name = "markers"
                read.add(name)
    return read


def tracker_params(header, table="forEachParameter"):
    """The paths of a table (forEachParameter: the node's tracker parameters;
    forEachInternalParameter: the internal settings): each entry's first string argument."""
    text = header.read_text()
    body = re.search(r"void " + table + r"\(.*?\n}\n", text, re.S)
    if not body:
        problems.append(f"{header}: no {table} table")
        return set()
    paths = re.findall(r'\bI::[A-Za-z]+\(\s*"([A-Za-z0-9_/]+)"', body.group(0))
    if not paths:
        problems.append(f"{header}: {table} lists no parameter")
    for path in sorted({p for p in paths if paths.count(p) > 1}):
        problems.append(f"{header}: {table} lists {path} twice")
    return set(paths)


line_rx = re.compile(r"^- `(~?)([A-Za-z0-9_/]+)` \(([^,()]+), ([^()]*?)\): \S")


def documented_in(section_text, where):
    documented = {}
    for line in section_text.splitlines():
        if not line.startswith("- `"):
            continue
        m = line_rx.match(line)
        if not m:
            problems.append(f"{where}: parameter line not in the form '- `~name` (type, default): meaning': {line[:80]}")
            continue
        private, name, typ, default = m.groups()
        if name in documented:
            problems.append(f"{where} lists `{name}` twice")
        documented[name] = (private, typ.strip(), default.strip())
    return documented


def compare(read, documented, where):
    for name in sorted(read):
        if name not in documented:
            problems.append(f"the node reads ~{name}, which {where} does not list")
    for name in sorted(documented):
        if documented[name][0] == "~" and name not in read:
            problems.append(f"{where} lists ~{name}, which the node does not read")


readme = (root / "README.md").read_text()
ros_sources = sorted((root / "hand_ik/src/ros").glob("*.cpp"))
# hand_ik_node: README's "Parameters" section.
sec = re.search(r"^#{2,3} Parameters\n(.*?)(?=^#{2,3} )", readme, re.S | re.M)
if not sec:
    print("README.md has no 'Parameters' section")
    sys.exit(1)
read = params_read([f for f in ros_sources if not f.name.startswith("retarget")])
header = root / "hand_ik/include/hand_ik/hand/tracker_params.hpp"
user_facing = tracker_params(header)
internal = tracker_params(header, "forEachInternalParameter")
for path in sorted(user_facing & internal):
    problems.append(f"{header}: {path} is in both forEachParameter and forEachInternalParameter")
read |= user_facing
documented = documented_in(sec.group(1), "README's Parameters section")
compare(read, documented, "README's Parameters section")
for path in sorted(internal & set(documented)):
    problems.append(f"README's Parameters section lists ~{path}, an internal setting (forEachInternalParameter)")
# hand_ik_retarget: its parameter lines in README's retargeting section.
retarget_sources = [f for f in ros_sources if f.name.startswith("retarget")]
if retarget_sources:
    rsec = re.search(r"^## Retargeting[^\n]*\n(.*?)(?=^## )", readme, re.S | re.M)
    if not rsec:
        problems.append("README.md has no '## Retargeting' section for hand_ik_retarget's parameters")
    else:
        compare(params_read(retarget_sources), documented_in(rsec.group(1), "README's retargeting section"),
                "README's retargeting section")

# config/hand_ik.yaml, flattened to a/b/c keys.
def flatten(d, prefix=""):
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            yield from flatten(v, key + "/")
        else:
            yield key, v

config = dict(flatten(yaml.safe_load((root / "config/hand_ik.yaml").read_text()) or {}))
for key, value in sorted(config.items()):
    if key in internal:
        problems.append(f"config/hand_ik.yaml sets {key}, an internal setting (forEachInternalParameter) the node ignores")
    if key not in read:
        problems.append(f"config/hand_ik.yaml sets {key}, which the node does not read")
    if key not in documented:
        continue
    text = documented[key][2].strip("`")
    if text.startswith("default "):
        text = text[len("default "):].strip("`")
    try:
        readme_value = yaml.safe_load(text)
    except yaml.YAMLError:
        readme_value = text
    if isinstance(readme_value, str):
        try:  # YAML 1.1 reads "1e-5" (no dot) as a string
            readme_value = float(readme_value)
        except ValueError:
            pass
    same = readme_value == value
    if isinstance(value, (int, float)) and isinstance(readme_value, (int, float)):
        same = abs(float(readme_value) - float(value)) <= 1e-12 * max(1.0, abs(float(value)))
    if isinstance(value, list) and readme_value in ("[]", "", None):
        same = value == []
    if not same:
        problems.append(f"~{key}: README's default {documented[key][2]} differs from config/hand_ik.yaml's {value!r}")

for p in problems:
    print(p)
print(f"check_readme_params: {len(read)} parameters read by the node ({len(user_facing)} of the tracker; "
      f"{len(internal)} internal settings not), {len(documented)} in README, "
      f"{len(config)} in config/hand_ik.yaml, {len(problems)} problems")
sys.exit(1 if problems else 0)
