#!/usr/bin/env python3
"""Writes a scene of N magnets for the magnet-count benchmark (tools/bench_magnets.sh): the
paper actuator's four cuboids (scenes/paper_actuator.toml) repeated N/4 times in place, each
copy's polarization scaled by 4/N, so that every scene has the paper actuator's field (superposition)
and the same near/far mix per magnet: the cost per magnet-point is the same at every N, and
points/s x magnets must stay flat if the cost is linear in magnets.

    tools/replicated_scene.py N OUT.toml      (N a multiple of 4)
"""
import pathlib
import re
import sys

n = int(sys.argv[1])
out = pathlib.Path(sys.argv[2])
if n < 4 or n % 4:
    sys.exit("N must be a positive multiple of 4")
root = pathlib.Path(__file__).resolve().parent.parent
text = (root / "scenes" / "paper_actuator.toml").read_text()
blocks = re.findall(r"\[\[actuator\.magnet\]\]\n(?:[^\[\n][^\n]*\n|\n)*", text)
if len(blocks) != 4:
    sys.exit(f"expected 4 magnets in the default scene, found {len(blocks)}")
k = n // 4


def scaled(block: str) -> str:
    def pol(m):
        vals = [float(v) / k for v in m.group(1).split(",")]
        return "polarization = [" + ", ".join(repr(v) for v in vals) + "]"
    return re.sub(r"polarization = \[([^\]]*)\]", pol, block).rstrip() + "\n"


lines = [f'name = "replicated_{n}"',
         f'description = "the default actuator repeated {k} times in place, polarization / {k}"', ""]
for _ in range(k):
    for b in blocks:
        lines.append(scaled(b))
# The default's medium, robots, workspace and simulation (bench swarm needs them).
lines.append(text[text.index("[medium]"):])
out.write_text("\n".join(lines))
